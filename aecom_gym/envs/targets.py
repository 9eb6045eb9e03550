"""Bending targets redrawn on a fixed period, shared by the bending and reaching tasks."""

from __future__ import annotations

import numpy as np


class BendTargets:
    """A bend ``(alpha, beta)`` drawn at reset and then every ``period`` seconds.

    Random by default: ``alpha = max_alpha * sqrt(u)``, u ~ U(0.05, 1), which spreads targets
    evenly over the disk of tip directions, and ``beta ~ U(-pi, pi)``. With ``sequence`` the
    targets cycle through the given bends instead (the paper's predefined orientations).

    Args:
        period: s between targets, > 0.
        max_alpha: rad, largest random bend, in (0, 1.6].
        sequence: optional ``[(alpha, beta), ...]`` (rad) to cycle through.
    """

    def __init__(self, period: float, max_alpha: float, sequence=None):
        if not period > 0:
            raise ValueError(f"target_period must be > 0 s, got {period!r}")
        if not 0 < max_alpha <= 1.6:
            raise ValueError(f"max_target_alpha must be in (0, 1.6] rad, got {max_alpha!r}")
        self.period, self.max_alpha = float(period), float(max_alpha)
        self.sequence = None if sequence is None else [(float(a), float(b)) for a, b in sequence]
        if self.sequence is not None and not self.sequence:
            raise ValueError("target_sequence must not be empty")
        self.alpha = self.beta = 0.0
        self._next, self._count = 0.0, 0

    def reset(self) -> None:
        self._next, self._count = 0.0, 0

    def update(self, time_s: float, rng: np.random.Generator) -> bool:
        """Draw the next target if one is due at ``time_s``; True when it did."""
        if time_s + 1e-9 < self._next:
            return False
        if self.sequence is None:
            self.alpha = float(self.max_alpha * np.sqrt(rng.uniform(0.05, 1.0)))
            self.beta = float(rng.uniform(-np.pi, np.pi))
        else:
            self.alpha, self.beta = self.sequence[self._count % len(self.sequence)]
        self._count += 1
        self._next += self.period
        return True
