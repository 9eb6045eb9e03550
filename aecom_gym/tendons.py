"""The tendon maths every plant shares: the rope law, the servo slew limit, the slack count.

One implementation each, used by the sim env, the simulated robot and the hardware env. Every
function works on a leading axis of worlds (or on one world's row) elementwise, so a world's
result does not depend on how many are computed with it.
"""

from __future__ import annotations

import numpy as np

from aecom_gym.kernels import kernel


@kernel
def rope_tension(length: float, rest_length: float, stiffness: float) -> float:
    """One rope's tension (N), ``k (L - L0)`` when stretched and 0 when slack: the one rope law.

    The force MuJoCo applies for a tendon spring with the dead band ``springlength="0 L0"``,
    so computed from the model's fields it is exact, not an estimate. A NaN length gives a NaN
    tension (a diverged world shows as one), as numpy's ``maximum`` would.

    Args:
        length: the tendon's length L (m).
        rest_length: L0 (m).
        stiffness: k (N/m).
    """
    stretch = length - rest_length
    return stiffness * (stretch if stretch > 0.0 or stretch != stretch else 0.0)


@kernel
def rope_tensions(ten_length, ropes, rest_length, stiffness, out):
    """``rope_tension`` of N worlds' ropes at once, into ``out`` (N, 4) N.

    Args:
        ten_length: (N, ntendon) m, every tendon's length.
        ropes: (4,) the ropes' tendon ids (their columns of ``ten_length``).
        rest_length: (4,) m, L0.
        stiffness: (N, 4) N/m, k of each world's ropes.
    """
    for n in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[n, i] = rope_tension(ten_length[n, ropes[i]], rest_length[i], stiffness[n, i])


@kernel
def slew(current: float, target: float, max_step: float) -> float:
    """``current`` moved toward ``target`` by at most ``max_step`` (a servo's speed limit over
    one tick): the one slew law, of every servo model."""
    return current + max(min(target - current, max_step), -max_step)


@kernel
def _slew_flat(current, target, max_step, out):
    for i in range(current.shape[0]):
        out[i] = slew(current[i], target[i], max_step[i])


def slew_toward(current: np.ndarray, target: np.ndarray, max_step) -> np.ndarray:
    """``slew`` elementwise over arrays of one shape (``max_step`` broadcast to it); returns a
    new array."""
    current = np.asarray(current, dtype=float)
    out = np.empty(current.shape)
    _slew_flat(current.ravel(), np.broadcast_to(np.asarray(target, float), current.shape).ravel(),
               np.broadcast_to(np.asarray(max_step, float), current.shape).ravel(),
               out.reshape(-1))
    return out


@kernel
def count_slack(tension: np.ndarray, was_slack: np.ndarray, slack_time: np.ndarray,
                slack_events: np.ndarray, threshold: float, dt: float,
                slack: np.ndarray) -> None:
    """Advance the slack statistics of (N, 4) tendons by one control step of ``dt`` s, in
    place.

    A tendon is slack while its tension is below ``threshold`` (N). ``slack_time`` (s) adds
    ``dt`` per slack tendon and ``slack_events`` counts taut-to-slack transitions against
    ``was_slack``, the previous step's flags; ``slack`` (N, 4) bool gets the new flags (the
    next call's ``was_slack``).
    """
    for n in range(tension.shape[0]):
        for i in range(tension.shape[1]):
            s = tension[n, i] < threshold
            slack[n, i] = s
            if s:
                slack_time[n, i] += dt
                if not was_slack[n, i]:
                    slack_events[n, i] += 1
