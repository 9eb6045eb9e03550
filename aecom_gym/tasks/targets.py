"""Bending targets redrawn on a fixed period, shared by the bending and reaching tasks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aecom_gym.kernels import kernel
from aecom_gym.tasks.base import Task
from aecom_gym.tasks.checks import number
from aecom_gym.tasks.state import WorldBatch, per_world


@dataclass
class BendState(WorldBatch):
    """Each world's current bend target and when the next one is due."""

    alpha: np.ndarray = per_world()  # rad
    beta: np.ndarray = per_world()  # rad
    next_time: np.ndarray = per_world()  # s
    count: np.ndarray = per_world(dtype=np.int64)  # targets drawn this episode


class BendTargetTask(Task):
    """A task whose targets are bends ``(alpha, beta)`` drawn at reset and then every
    ``target_period`` seconds; a subclass derives what it needs from the new bends in
    ``new_targets(due)``. Its ``State`` must extend ``BendState``.

    Random by default: ``alpha = max_alpha * sqrt(u)``, u ~ U(0.05, 1), which spreads targets
    evenly over the disk of tip directions, and ``beta ~ U(-pi, pi)``. With ``sequence`` the
    targets cycle through the given bends instead (the paper's predefined orientations).

    Args (the env's kwargs of the same names):
        target_period: s between targets, > 0.
        max_target_alpha: rad, largest random bend, in (0, 1.6].
        target_sequence: optional ``[(alpha, beta), ...]`` (rad) to cycle through.
    """

    State = BendState

    def __init__(self, target_period: float = 2.5, max_target_alpha: float = 1.0,
                 target_sequence=None):
        self.period = number("target_period", target_period, gt=0, unit="s")
        self.max_alpha = number("max_target_alpha", max_target_alpha, gt=0, le=1.6, unit="rad")
        sequence = target_sequence
        self.sequence = None if sequence is None else [(float(a), float(b)) for a, b in sequence]
        if self.sequence is not None and not self.sequence:
            raise ValueError("target_sequence must not be empty")

    def reset(self, w, setpoint, rng) -> None:
        self.state.next_time[w], self.state.count[w] = 0.0, 0

    def update(self, time, rngs, only=None):
        """Draw the next target of every world due at ``time`` (of world ``only``, if given:
        a reset, where the other worlds draw at their own steps)."""
        st = self.state
        due = np.empty(len(time), dtype=bool)
        if not _due(time, st.next_time, -1 if only is None else only, due):
            return None
        for w in np.flatnonzero(due):  # one draw from each due world's own generator
            if self.sequence is None:
                st.alpha[w] = self.max_alpha * np.sqrt(rngs[w].uniform(0.05, 1.0))
                st.beta[w] = rngs[w].uniform(-np.pi, np.pi)
            else:
                st.alpha[w], st.beta[w] = self.sequence[st.count[w] % len(self.sequence)]
        st.count += due
        st.next_time += due * self.period
        self.new_targets(due)
        return None

    def new_targets(self, due: np.ndarray) -> None:
        """Update the task's target state of the (N,) ``due`` worlds from their new bends."""
        raise NotImplementedError


@kernel
def _due(time, next_time, only, out) -> bool:
    """``out`` (N,): the worlds whose next target is due at ``time`` (N,) s (only world
    ``only`` if it is >= 0); whether any is."""
    any_due = False
    for n in range(time.shape[0]):
        out[n] = time[n] + 1e-9 >= next_time[n] and (only < 0 or n == only)
        any_due |= out[n]
    return any_due
