"""AeCoM/varying-tip-load-v0: reach tip targets with an unknown payload at the tip."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.kernels import kernel
from aecom_gym.tasks.observation import target_and_error
from aecom_gym.tasks.rewards import tracking_reward
from aecom_gym.tasks.state import per_world
from aecom_gym.tasks.targets import BendState, BendTargetTask

#: the tracking kernel's coarse and fine scales (m): a gradient from 5 cm, precision within 1 cm
TRACKING_SCALES = (0.05, 0.01)


@dataclass
class TipTargetState(BendState):
    target: np.ndarray = per_world(3)  # m, the target tip position, arm base frame


class VaryingTipLoadTask(BendTargetTask):
    """Reach PCC-workspace tip targets; ``VaryingTipLoadEnv``'s spec sheet."""

    fields = (("target", 3, 1.0), ("target_error", 3, 2.0))
    terms = ("tracking",)
    State = TipTargetState

    def new_targets(self, due) -> None:
        st = self.state
        st.target[due] = kin.pcc_tip_position(st.alpha[due], st.beta[due], self.ctx.arm_length)

    def observation(self, view) -> np.ndarray:
        return target_and_error(self.state.target, view.estimate.tip_base_imu_pcc)

    def reward(self, view) -> dict[str, np.ndarray]:
        return {"tracking": tracking_reward(self._errors(view)[0], *TRACKING_SCALES)}

    def info(self, view) -> dict[str, np.ndarray]:
        e = 1e3 * self._errors(view)
        return {"tip_error_mm": e[0], "imu_pcc_error_mm": e[1], "tendon_pcc_error_mm": e[2]}

    def _errors(self, view) -> np.ndarray:
        """(3, N) m: the true tip's distance from the target, and each estimate's (IMU-PCC,
        tendon-PCC) from the true tip."""
        est = view.estimate
        out = np.empty((3, self.ctx.num_worlds))
        _errors(view.tip_in_base, self.state.target, view.tip_position, est.tip_world_imu_pcc,
                est.tip_world_tendon_pcc, out)
        return out

    def markers(self, view):
        target = view.arm_base_position[0] + view.arm_base_rotation[0] @ self.state.target[0]
        return [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.007, 0, 0], target, [0.1, 0.9, 0.1, 1])]


@kernel
def _errors(tip_in_base, target, tip, imu_estimate, tendon_estimate, out):
    """``out`` (3, N) m: the tip's distance from ``target`` (N, 3), both in the arm base frame,
    then the distances of the two estimates (N, 3, world) from the tip ``tip`` (N, 3, world)."""
    for n in range(tip.shape[0]):
        e2 = 0.0
        imu2 = 0.0
        tendon2 = 0.0
        for i in range(3):
            d = tip_in_base[n, i] - target[n, i]
            e2 += d * d
            d = imu_estimate[n, i] - tip[n, i]
            imu2 += d * d
            d = tendon_estimate[n, i] - tip[n, i]
            tendon2 += d * d
        out[0, n] = math.sqrt(e2)
        out[1, n] = math.sqrt(imu2)
        out[2, n] = math.sqrt(tendon2)
