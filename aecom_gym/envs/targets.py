"""Bending targets redrawn on a fixed period, shared by the bending and reaching tasks."""

from __future__ import annotations

import numpy as np


class BendTargets:
    """Per world, a bend ``(alpha, beta)`` drawn at reset and then every ``period`` seconds.

    Random by default: ``alpha = max_alpha * sqrt(u)``, u ~ U(0.05, 1), which spreads targets
    evenly over the disk of tip directions, and ``beta ~ U(-pi, pi)``. With ``sequence`` the
    targets cycle through the given bends instead (the paper's predefined orientations).

    Args:
        period: s between targets, > 0.
        max_alpha: rad, largest random bend, in (0, 1.6].
        sequence: optional ``[(alpha, beta), ...]`` (rad) to cycle through.
        num_worlds: worlds, each with its own targets (``alpha``, ``beta`` are (N,)).
    """

    #: the per-world state (see ``AecomEnv.save_worlds``)
    state = ("alpha", "beta", "_next", "_count")

    def __init__(self, period: float, max_alpha: float, sequence=None, num_worlds: int = 1):
        if not period > 0:
            raise ValueError(f"target_period must be > 0 s, got {period!r}")
        if not 0 < max_alpha <= 1.6:
            raise ValueError(f"max_target_alpha must be in (0, 1.6] rad, got {max_alpha!r}")
        self.period, self.max_alpha = float(period), float(max_alpha)
        self.sequence = None if sequence is None else [(float(a), float(b)) for a, b in sequence]
        if self.sequence is not None and not self.sequence:
            raise ValueError("target_sequence must not be empty")
        self.alpha, self.beta = np.zeros(num_worlds), np.zeros(num_worlds)
        self._next = np.zeros(num_worlds)
        self._count = np.zeros(num_worlds, dtype=np.int64)

    def reset(self, w: int) -> None:
        self._next[w], self._count[w] = 0.0, 0

    def update(self, time_s: np.ndarray, rngs: list[np.random.Generator],
               only: int | None = None) -> np.ndarray:
        """Draw the next target of every world that is due at ``time_s`` (N,) (of world
        ``only``, if given); returns the (N,) mask of the worlds that drew one."""
        due = time_s + 1e-9 >= self._next
        if only is not None:  # a reset: the other worlds draw at their own steps
            due &= np.arange(len(due)) == only
        if not due.any():
            return due
        for w in np.flatnonzero(due):  # one draw from each due world's own generator
            if self.sequence is None:
                self.alpha[w] = self.max_alpha * np.sqrt(rngs[w].uniform(0.05, 1.0))
                self.beta[w] = rngs[w].uniform(-np.pi, np.pi)
            else:
                self.alpha[w], self.beta[w] = self.sequence[self._count[w] % len(self.sequence)]
        self._count += due
        self._next += due * self.period
        return due


class BendTargetTask:
    """The task hooks of an ``AecomEnv`` whose targets are ``self.targets`` (``BendTargets``):
    a reset restarts the world's targets and draws its first one, each step draws those that
    are due, and ``_new_targets(due)`` derives what the task needs from the new bends."""

    def _task_reset(self, w, data, rng) -> None:
        self.targets.reset(w)
        self._task_update(only=w)

    def _task_update(self, only: int | None = None) -> None:
        due = self.targets.update(self.time_in_episode, self._rngs, only)
        if due.any():
            self._new_targets(due)

    def _new_targets(self, due: np.ndarray) -> None:
        """Update the task's target state of the (N,) ``due`` worlds from their new bends."""
        raise NotImplementedError
