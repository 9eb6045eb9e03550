"""Reward shaping shared by every task and both plants: the tracking kernel and the shared terms.

Every term is bounded and per world (N,); a task's reward is the sum of its own terms and the
shared ones, each reported in ``info["reward_<name>"]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aecom_gym.kernels import kernel

#: no UAV: the hover term at zero error
_BENCH_MOUNT = np.zeros((0, 3))


@kernel
def tracking_reward(error, coarse, fine):
    """``0.5 exp(-(e / coarse)^2) + 0.5 exp(-(e / fine)^2)``, in [0, 1], of errors (N,): a
    coarse kernel for a gradient from afar and a fine one for precision near the target."""
    out = np.empty(error.shape[0])
    k_coarse, k_fine = -1.0 / coarse**2, -1.0 / fine**2
    for n in range(error.shape[0]):
        e2 = error[n] * error[n]
        out[n] = 0.5 * (math.exp(e2 * k_coarse) + math.exp(e2 * k_fine))
    return out


@kernel
def _shared_terms(was_slack, change, position_error, slack_weight, rate_weight, hover_weight,
                  hover_tolerance, out):
    """``out`` (3, N): the slack, action-rate and hover terms (``SharedTerms``); an empty
    (0, 3) ``position_error`` means a bench mount (zero UAV error)."""
    k_hover = -((1.0 / hover_tolerance) ** 2)
    for n in range(was_slack.shape[0]):
        slack = 0
        for i in range(was_slack.shape[1]):
            slack += was_slack[n, i]
        rate = 0.0
        for i in range(change.shape[1]):
            rate += change[n, i] * change[n, i]
        err2 = 0.0
        if position_error.shape[0]:
            for i in range(3):
                err2 += position_error[n, i] * position_error[n, i]
        out[0, n] = (-slack_weight / 4) * slack
        out[1, n] = (-rate_weight / change.shape[1]) * rate
        out[2, n] = hover_weight * math.exp(err2 * k_hover)


@dataclass(frozen=True)
class SharedTerms:
    """The terms every task shares, with their weights (the env's constructor kwargs).

    ``slack = -slack_cost_weight x fraction of slack tendons`` (in [-w, 0]);
    ``action_rate = -action_rate_cost_weight x mean((a - a_prev)^2)`` (in [-4w, 0]);
    ``hover = hover_reward_weight x exp(-(|p - p_set| / hover_tolerance)^2)`` (in [0, w]).

    Attributes:
        slack_cost_weight: 0.5 by default: a slack tendon costs half a step of perfect
            tracking, so a policy never trades slack for accuracy.
        action_rate_cost_weight: 0.05: smooths the servo commands without freezing the arm.
        hover_reward_weight: 0.2: the UAV's share beside the task's tracking term (1).
        hover_tolerance: m, 0.1: the UAV error at which the hover term falls to 1/e.
    """

    slack_cost_weight: float = 0.5
    action_rate_cost_weight: float = 0.05
    hover_reward_weight: float = 0.2
    hover_tolerance: float = 0.1

    def __post_init__(self):
        for name in ("slack_cost_weight", "action_rate_cost_weight", "hover_reward_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        tol = self.hover_tolerance
        if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol > 0):
            raise ValueError(f"hover_tolerance must be a finite number > 0 m, got {tol!r}")

    def __call__(self, was_slack: np.ndarray, action_change: np.ndarray,
                 position_error: np.ndarray | None) -> dict[str, np.ndarray]:
        """The shared terms of N worlds.

        Args:
            was_slack: (N, 4) bool, the tendons slack this step.
            action_change: (N, dim), the action minus the previous one.
            position_error: (N, 3) m, UAV position minus its set point; None on a bench mount
                (the hover term is then the full weight's kernel at 0 error).
        """
        out = np.empty((3, len(was_slack)))
        _shared_terms(was_slack, action_change,
                      _BENCH_MOUNT if position_error is None else position_error,
                      self.slack_cost_weight, self.action_rate_cost_weight,
                      self.hover_reward_weight, self.hover_tolerance, out)
        return {"slack": out[0], "action_rate": out[1], "hover": out[2]}
