"""Quadrotor mixer: rotor thrusts for a collective thrust and a body torque, with saturation.

``[T, tau_x, tau_y, tau_z] = A f`` with ``A`` the allocation matrix (rotor positions about the
centre of mass and yaw coefficients); ``f = A^-1 [T; tau]`` is precomputed. A world whose ``f``
stays in ``[f_min, f_max]`` gets it exactly. Otherwise priority goes roll/pitch, then collective,
then yaw, with the collective free to move down but only boundedly up:

1. roll/pitch torque is scaled down by one factor (its direction is kept), just enough that its
   thrust spread fits the rotor range and that no rotor has to go below its minimum with the
   collective at the ceiling ``max(T_cmd + max_collective_boost, T_floor)``;
2. the collective moves to the nearest value that fits the scaled spread;
3. the yaw torque is clipped to the headroom left.

``T_floor`` is ``collective_floor`` or, if more, the least collective that keeps every rotor at
its minimum. The applied collective never exceeds ``max(T_cmd + max_collective_boost, T_floor)``;
with ``T_floor`` below the weight, saturation can slow a descent but never cause a climb
(``docs/design/flight-controller.md`` gives the measured reasons).

Inputs are rows: collective (N,) in N, torque (N, 3) in N m, body frame (FLU); output (N, 4)
rotor thrusts in N. The arithmetic is the kernel :func:`aecom_gym.control.kernels.mix_row`
(one world's scalar code, looped over the rows), so a world's thrusts do not depend on the
others; this class holds its table.
"""

from __future__ import annotations

import numpy as np

from aecom_gym.control.kernels import MIXER_ROWS, mix_rows

__all__ = ["Mixer"]


class Mixer:
    """Saturating mixer of one quadrotor (module docstring).

    Args:
        allocation: (4, 4) ``A``, ``[T, tau_x, tau_y, tau_z] = A f`` for rotor thrusts f (N).
        min_thrust, max_thrust: (4,) N, the rotor command range.
        max_collective_boost: N, how far the collective may rise above the command to make room
            for roll/pitch torque (0: never, PX4 with airmode off; ``inf``: unbounded airmode).
        collective_floor: N, a collective the mixer may always raise to for roll/pitch room.

    Attributes:
        table: (9, 4) float64, the kernels' mixer table (rows ``kernels.MIXER_ROWS``).

    Raises:
        ValueError: if a rotor carries no part of the collective (centre of mass outside the
            rotor polygon) or the rotor ranges cannot share a collective.
    """

    def __init__(self, allocation: np.ndarray, min_thrust: np.ndarray, max_thrust: np.ndarray,
                 *, max_collective_boost: float, collective_floor: float):
        mix = np.linalg.inv(allocation)  # rotor thrusts per unit [T, tau_x, tau_y, tau_z]
        mix_c = mix[:, 0]
        if np.any(mix_c <= 0):
            raise ValueError(
                "every rotor must carry part of the collective (centre of mass "
                "inside the rotor polygon)"
            )
        f_lo = np.asarray(min_thrust, dtype=float)
        f_hi = np.asarray(max_thrust, dtype=float)
        lo_c, hi_c = f_lo / mix_c, f_hi / mix_c
        # The widest roll/pitch spread (in collective units) that fits every rotor's range at once.
        span_c = float(hi_c.min() - lo_c.max())
        if span_c <= 0:
            raise ValueError("rotor thrust ranges too narrow to share a collective")
        # Terms of the roll/pitch limit: -room = -(ceiling - max lo_c), the ceiling being
        # max(T_cmd + boost, T_floor) with T_floor = max(collective_floor, max lo_c).
        lo_c_max = float(lo_c.max())
        limits = [1.0 / span_c, lo_c_max - max_collective_boost,
                  min(lo_c_max - max(lo_c_max, collective_floor), -1e-12), 0.0]
        rows = {"collective": mix_c, "roll": mix[:, 1], "pitch": mix[:, 2], "yaw": mix[:, 3],
                "f_min": f_lo, "f_max": f_hi, "lo_c": lo_c, "hi_c": hi_c, "limits": limits}
        self.table = np.ascontiguousarray([rows[name] for name in MIXER_ROWS], dtype=float)

    def __call__(self, collective: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Rotor thrusts (N, 4) for collectives (N,) and torques (N, 3); unchecked."""
        collective = np.ascontiguousarray(collective, dtype=float)
        torque = np.ascontiguousarray(torque, dtype=float)
        if collective.ndim != 1 or torque.shape != (len(collective), 3):
            raise ValueError(f"collective (N,) and torque (N, 3) expected, got shapes "
                             f"{collective.shape} and {torque.shape}")
        out = np.empty((len(collective), 4))
        mix_rows(collective, torque, self.table, out)
        return out
