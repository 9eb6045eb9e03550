"""AeCoM/varying-tip-load-v0: reach tip targets with an unknown payload at the tip."""

from __future__ import annotations

import mujoco
import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.envs.base import AecomEnv, tracking_reward
from aecom_gym.envs.targets import BendTargets, BendTargetTask


class VaryingTipLoadEnv(BendTargetTask, AecomEnv):
    """Reach tip position targets while carrying a random, unobserved tip payload.

    Each episode draws a payload mass uniformly from ``tip_mass`` (default 0-50 g) and fixes it
    at the gripper. Targets are tip positions in the arm base frame on the PCC workspace
    surface (a bend ``alpha`` up to ``max_target_alpha`` in any plane), redrawn every
    ``target_period`` s. This is where the paper's IMU-assisted kinematics matters: the load
    bends the arm away from what the spools say, so ``info`` also reports each estimator's
    error against the ground truth.

    **Action** (float32, [-1, 1], clipped): mode channels then 4 tendon servo goals.

    **Observation**: common layout, then

    ==============  ====  ============================================================
    target          3     target tip position, arm base frame (m)
    target_error    3     target minus the IMU-PCC tip estimate, arm base frame (m)
    ==============  ====  ============================================================

    then the previous action. The payload mass is not observed.

    **Reward**: ``tracking = 0.5 exp(-(e / 0.05 m)^2) + 0.5 exp(-(e / 0.01 m)^2)`` with e the
    true tip distance to the target; plus the shared ``slack``, ``action_rate``, ``hover`` terms.

    **Start state / episode end**: as hover-bend; 500 steps (10 s).

    **Info**: ``tip_error_mm`` (true tip to target), ``imu_pcc_error_mm`` and
    ``tendon_pcc_error_mm`` (each estimator against the true tip), ``tip_mass`` (kg).

    **Arguments**: ``tip_mass`` ((low, high) kg, (0, 0.05)), ``target_period`` (s, 2.5),
    ``max_target_alpha`` (rad, 1.0); all of ``AecomEnv``'s.

    **Version history**: v0: initial release.
    """

    task_fields = (("target", 3, 1.0), ("target_error", 3, 2.0))
    task_state = ("targets.alpha", "targets.beta", "targets._next", "targets._count", "target")

    def __init__(self, tip_mass=(0.0, 0.05), target_period: float = 2.5,
                 max_target_alpha: float = 1.0, num_worlds: int = 1, **kwargs):
        self.targets = BendTargets(target_period, max_target_alpha, num_worlds=num_worlds)
        self.target = np.zeros((num_worlds, 3))
        super().__init__(tip_mass=tip_mass, num_worlds=num_worlds, **kwargs)

    def _new_targets(self, due) -> None:
        self.target[due] = kin.pcc_tip_position(self.targets.alpha[due], self.targets.beta[due],
                                                self.robot.params.arm_length)

    def _task_observation(self, est) -> np.ndarray:
        return np.concatenate([self.target, self.target - est.tip_base_imu_pcc], axis=1)

    def _tip_error(self) -> np.ndarray:
        return _norm(self._tip_in_base() - self.target)

    def _reward_terms(self, est) -> dict[str, np.ndarray]:
        e = self._tip_error()
        tracking = tracking_reward(e, 0.05, 0.01)
        return {"tracking": tracking, **self._common_terms()}

    def _task_info(self, est) -> dict[str, np.ndarray]:
        true = self._tip_positions()
        return {
            "tip_error_mm": 1e3 * self._tip_error(),
            "imu_pcc_error_mm": 1e3 * _norm(est.tip_world_imu_pcc - true),
            "tendon_pcc_error_mm": 1e3 * _norm(est.tip_world_tendon_pcc - true),
        }

    def _render_markers(self):
        pb, Rb = self.robot.arm_base_pose(self.data)
        return [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.007, 0, 0], pb + Rb @ self.target[0],
                 [0.1, 0.9, 0.1, 1])]


def _norm(v: np.ndarray) -> np.ndarray:
    """(N,) Euclidean norms of the rows of v (row by row: no BLAS)."""
    return np.sqrt((v * v).sum(axis=1))
