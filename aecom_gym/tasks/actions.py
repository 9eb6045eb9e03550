"""Action modes: how a float32 vector in [-1, 1] maps to servo, rotor and set-point commands.

Every mode ends with the 4 tendon channels, then the gripper channel where the task has one:

============  ==============================================  =================================
mode          leading channels                                 maps to
============  ==============================================  =================================
arm           (none)                                           the flight controller holds the
                                                               task's set point
arm+setpoint  3: set-point offset x, y, z                      +-``setpoint_range`` m (world)
rotors        4: rotor thrusts 1..4                            [0, max thrust] N each
ctbr          4: collective thrust, body rates p, q, r         [0, 4 max thrust] N, +-rate limit
============  ==============================================  =================================

Tendon channel i maps linearly to the servo goal of spool i: -1 -> the spool range's low end
(paid out), +1 -> its high end (pulled in); 0 is the calibration zero (tendon just taut with the
arm straight). Gripper: -1 closed, +1 fully open.

Every map takes one action ``(dim,)`` or a batch of worlds' actions ``(N, dim)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from aecom_gym.kernels import kernel

ACTION_MODES = ("arm", "arm+setpoint", "rotors", "ctbr")
LEADING = {"arm": 0, "arm+setpoint": 3, "rotors": 4, "ctbr": 4}


@dataclass(frozen=True)
class ActionMap:
    """Affine maps from normalised channels to physical commands (ranges from the model).

    Attributes:
        mode: one of ``ACTION_MODES``.
        spool_range: (2,) servo goal range as take-up length (m).
        max_thrust: N per rotor.
        setpoint_range: m, set-point offset at |a| = 1 (arm+setpoint).
        rate_limit: (3,) rad/s, body-rate command at |a| = 1 (ctbr).
        gripper_range: (2,) m finger opening, or None when the task has no gripper channel.
    """

    mode: str
    spool_range: np.ndarray
    max_thrust: float
    setpoint_range: float = 0.5
    rate_limit: tuple[float, float, float] = (4.0, 4.0, 2.0)
    gripper_range: np.ndarray | None = None

    # the derived constants are cached (each step reads them; the map is frozen)
    @cached_property
    def leading(self) -> int:
        return LEADING[self.mode]

    @cached_property
    def dim(self) -> int:
        return self.leading + 4 + (0 if self.gripper_range is None else 1)

    @cached_property
    def _spool_affine(self) -> tuple[float, float]:
        """(low end, half span) m of the spool range, as floats."""
        lo, hi = self.spool_range
        return float(lo), float(0.5 * (hi - lo))

    @cached_property
    def _gripper_affine(self) -> tuple[float, float]:
        """(closed, half span) m of the finger opening, as floats."""
        lo, hi = self.gripper_range
        return float(lo), float(0.5 * (hi - lo))

    @property
    def tendon_slice(self) -> slice:
        return slice(self.leading, self.leading + 4)

    def spool_goals(self, a: np.ndarray) -> np.ndarray:
        """Tendon channels of actions (N, dim) -> servo goals (N, 4) as take-up length (m), a
        fresh array."""
        out = np.empty((a.shape[0], 4))
        _affine(a, self.leading, *self._spool_affine, out)
        return out

    def tendon_action(self, take_up: np.ndarray) -> np.ndarray:
        """Inverse of ``spool_goals``: take-up lengths (m) -> tendon channels (clipped)."""
        lo, hi = self.spool_range
        return np.clip(2.0 * (np.asarray(take_up) - lo) / (hi - lo) - 1.0, -1.0, 1.0)

    def gripper_opening(self, a: np.ndarray) -> np.ndarray:
        """Gripper channel of actions (N, dim) -> finger openings (N,) m, a fresh array."""
        out = np.empty((a.shape[0], 1))
        # (a + 1) 0.5 (hi - lo) rounds as (a + 1) (0.5 (hi - lo)): halving is exact
        _affine(a, a.shape[1] - 1, *self._gripper_affine, out)
        return out[:, 0]

    def gripper_channel(self, opening) -> np.ndarray:
        """Inverse of ``gripper_opening``: finger opening (m) -> gripper channel."""
        lo, hi = self.gripper_range
        return 2 * (np.asarray(opening) - lo) / (hi - lo) - 1

    def rotor_thrusts(self, a: np.ndarray) -> np.ndarray:
        return (a[..., :4] + 1.0) * (0.5 * self.max_thrust)

    def ctbr(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(collective thrust N, body-rate command rad/s (..., 3))."""
        collective = (a[..., 0] + 1.0) * (2.0 * self.max_thrust)
        return collective, a[..., 1:4] * np.asarray(self.rate_limit)

    def validate(self, action, num_worlds: int | None = None) -> np.ndarray:
        """Check shape and finiteness, then clip to [-1, 1] (out-of-range values are clipped).

        Args:
            action: ``(dim,)``, or ``(num_worlds, dim)`` when ``num_worlds`` is given.

        Raises:
            ValueError: wrong shape, or NaN/inf entries (naming the world in a batch).
        """
        a = np.array(action, dtype=np.float64)
        shape = (self.dim,) if num_worlds is None else (num_worlds, self.dim)
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape} in mode {self.mode!r}, "
                             f"got {a.shape}")
        if not clip_finite(a.reshape(-1)):  # in place: a is a fresh copy
            a = np.array(action, dtype=np.float64)  # the message quotes it unclipped
            finite = np.isfinite(a)
            if num_worlds is None:
                raise ValueError(f"action must be finite (no NaN or inf), got {a.tolist()}")
            bad = int(np.flatnonzero(~finite.all(axis=1))[0])
            raise ValueError(f"action of world {bad} must be finite (no NaN or inf), "
                             f"got {a[bad].tolist()}")
        return a


@kernel
def _affine(a, start, lo, half_span, out):
    """``out`` (N, k) = ``lo + (a[:, start:start + k] + 1) half_span``: channels in [-1, 1] to
    [lo, lo + 2 half_span]."""
    for n in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[n, i] = lo + (a[n, start + i] + 1.0) * half_span


@kernel
def clip_finite(a) -> bool:
    """Clip the flat array ``a`` to [-1, 1] in place; whether every entry is finite (a NaN is
    left as it is)."""
    finite = True
    for i in range(a.shape[0]):
        x = a[i]
        if not abs(x) < np.inf:
            finite = False
        elif x > 1.0:
            a[i] = 1.0
        elif x < -1.0:
            a[i] = -1.0
    return finite


def gripper_closure(opening, gripper_range) -> np.ndarray:
    """Finger opening (m) -> the gripper servo's closure (0 open .. 1 closed), which its PWM
    follows linearly (the robot's board takes closures)."""
    lo, hi = gripper_range
    return np.clip((hi - np.asarray(opening, dtype=float)) / (hi - lo), 0.0, 1.0)


def gripper_opening_of(closure, gripper_range) -> np.ndarray:
    """Inverse of ``gripper_closure``: closure (0 .. 1, clipped) -> finger opening (m)."""
    lo, hi = gripper_range
    return hi - np.clip(closure, 0.0, 1.0) * (hi - lo)
