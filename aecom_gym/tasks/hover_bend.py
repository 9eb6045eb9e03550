"""AeCoM/hover-bend-v0: hover while the tip bends to commanded pitch/roll orientations."""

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

#: the tracking kernel's coarse and fine scales (rad): a gradient from a 30 deg error, and
#: precision within 6 deg
TRACKING_SCALES = (0.5, 0.1)


@kernel
def axis_angle(tip_rotation, base_rotation, target_axis):
    """(N,) rad: the angle between each tip's z axis (``tip_rotation`` (N, 3, 3), world) and
    its target axis (N, 3) given in the arm base frame (``base_rotation`` (N, 3, 3))."""
    out = np.empty(tip_rotation.shape[0])
    for n in range(tip_rotation.shape[0]):
        cos = 0.0
        for i in range(3):
            target_world = 0.0
            for j in range(3):
                target_world += base_rotation[n, i, j] * target_axis[n, j]
            cos += tip_rotation[n, i, 2] * target_world
        out[n] = math.acos(min(max(cos, -1.0), 1.0))
    return out


@kernel
def _tracking(tip_rotation, base_rotation, target_axis):
    """(error (N,) rad, ``axis_angle``; its tracking reward (N,), ``TRACKING_SCALES``)."""
    error = axis_angle(tip_rotation, base_rotation, target_axis)
    return error, tracking_reward(error, TRACKING_SCALES[0], TRACKING_SCALES[1])


@dataclass
class HoverBendState(BendState):
    target_features: np.ndarray = per_world(2)  # (alpha cos beta, alpha sin beta)
    target_axis: np.ndarray = per_world(3)  # the target tip axis, arm base frame
    error: np.ndarray = per_world()  # rad, the true tip axis against the target's


class HoverBendTask(BendTargetTask):
    """The tip follows bend targets (alpha, beta); the spec sheet is ``HoverBendEnv``'s."""

    fields = (("target", 2, np.pi), ("target_error", 2, 2 * np.pi))
    terms = ("tracking",)
    State = HoverBendState

    def new_targets(self, due) -> None:
        st = self.state
        a, b = st.alpha[due], st.beta[due]
        st.target_features[due] = kin.pcc_features(a, b)
        st.target_axis[due] = kin.pcc_tip_rotation(a, b)[:, :, 2]

    def observation(self, view) -> np.ndarray:
        return target_and_error(self.state.target_features, view.estimate.pcc_imu)

    def _orientation_error(self, view) -> np.ndarray:
        """(N,) angle (rad) between the true tip axis and the target's, in the arm base frame."""
        return axis_angle(view.tip_rotation, view.arm_base_rotation, self.state.target_axis)

    def reward(self, view) -> dict[str, np.ndarray]:
        self.state.error, tracking = _tracking(view.tip_rotation, view.arm_base_rotation,
                                               self.state.target_axis)
        return {"tracking": tracking}

    def info(self, view) -> dict[str, np.ndarray]:
        st = self.state
        # a world at time 0 has just reset: no step has measured its error yet (counting
        # nonzeros, as ndarray.any costs more than the rest of this method)
        if np.count_nonzero(view.time) < len(view.time):
            st.error = np.where(view.time == 0.0, self._orientation_error(view), st.error)
        return {
            "tip_orientation_error_deg": np.degrees(st.error),
            "target_alpha": st.alpha.copy(),
            "target_beta": st.beta.copy(),
        }

    def markers(self, view):
        axis = view.arm_base_rotation[0] @ self.state.target_axis[0]
        return [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.006, 0, 0],
                 view.tip_position[0] + 0.05 * axis, [0.1, 0.9, 0.1, 1])]
