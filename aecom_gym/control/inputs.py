"""The controller's input buffer: a call's arguments copied into one float64 (N, width) array.

One copy converts every argument (array-likes of any float-convertible dtype, references
broadcast over the N worlds) and gives the kernel a single C-ordered array; the kernel checks
finiteness, and on a rejection :meth:`InputBuffer.raise_rejected` names the argument.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aecom_gym.control.kernels import NOT_FINITE, columns

__all__ = ["InputBuffer"]


class InputBuffer:
    """A reusable (N, width) float64 buffer of named columns.

    Args:
        fields: (name, width) of each input, in column order; a width-1 input takes a scalar
            or (N,), a wider one (width,) or (N, width).
    """

    def __init__(self, fields: Sequence[tuple[str, int]]):
        self.fields = tuple(fields)
        self.columns = columns(self.fields)
        self._width = self.columns[self.fields[-1][0]].stop
        self._resize(1)

    def _resize(self, n: int) -> None:
        self.buf = np.empty((n, self._width))
        # one view per input, made once: assigning into a view costs less than indexing the
        # buffer on every call; width-1 columns as (N,), so that a scalar or an (N,) fills them
        self._views = tuple(self.buf[:, c.start] if w == 1 else self.buf[:, c]
                            for (_, w), c in zip(self.fields, self.columns.values(),
                                                 strict=True))

    def __getstate__(self):
        # the views alias the buffer, which a pickle (or deepcopy) would not keep: rebuild them
        return {"fields": self.fields, "rows": self.buf.shape[0]}

    def __setstate__(self, state):
        self.__init__(state["fields"])
        self._resize(state["rows"])

    def rows(self, n: int) -> np.ndarray:
        """The buffer with ``n`` rows (its contents kept where the row count is unchanged)."""
        if self.buf.shape[0] != n:
            self._resize(n)
        return self.buf

    def fill(self, n: int, values: Sequence) -> np.ndarray:
        """The (n, width) buffer holding ``values`` (one per field, in field order).

        Raises:
            ValueError: naming the first input whose shape fits neither one world nor n.
        """
        self.rows(n)
        try:
            for view, value in zip(self._views, values, strict=True):
                view[...] = value
        except (ValueError, TypeError):
            self._raise_shape(n, values)
            raise
        return self.buf

    def _raise_shape(self, n: int, values: Sequence) -> None:
        """Name the first input that cannot fill its columns (a ValueError)."""
        for view, value, (name, width) in zip(self._views, values, self.fields, strict=True):
            try:
                view[...] = value
            except (ValueError, TypeError) as err:
                shape = f"({width},) or ({n}, {width})" if width > 1 else f"() or ({n},)"
                raise ValueError(f"{name} must have shape {shape}, got {np.shape(value)}"
                                 ) from err

    def raise_rejected(self, status: int, names: Sequence[str], what: str) -> None:
        """Raise the ValueError of a kernel's rejection ``status`` of the buffer, naming the
        first of ``names`` (checked in this order) that is not finite; ``what`` says what the
        inputs are, for the overflow message."""
        if status == NOT_FINITE:
            for name in names:
                if not np.isfinite(self.buf[:, self.columns[name]]).all():
                    raise ValueError(f"{name} contains NaN or inf")
        raise ValueError(f"{what} too large to be physical (their sum overflows)")
