"""AeCoM/hover-bend-v0: hover while the tip bends to commanded pitch/roll orientations."""

from __future__ import annotations

import mujoco
import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.envs.base import AecomEnv, tracking_reward
from aecom_gym.envs.targets import BendTargets, BendTargetTask


class HoverBendEnv(BendTargetTask, AecomEnv):
    """Hover at a set point while the arm tip follows commanded bending orientations.

    The paper's aerial bending experiment (Sec. V-B): the UAV hovers; the tip must bend to
    targets given as a bending angle ``alpha`` and plane ``beta`` relative to the arm base (the
    tip IMU's pitch and roll). A new target is drawn every ``target_period`` seconds.

    **Action** (float32, [-1, 1], clipped): the action mode's leading channels (see
    ``aecom_gym.envs.actions``) then 4 tendon servo goals. Default mode ``arm``: 4 channels.

    **Observation**: the common layout (``aecom_gym.envs.observation``), then

    ============  ====  ===========================================================
    target        2     target (alpha cos beta, alpha sin beta) (rad)
    target_error  2     target minus the IMU-PCC estimate, same units (rad)
    ============  ====  ===========================================================

    then the previous action. ``env.unwrapped.obs_layout`` maps each field to its slice.

    **Reward** (terms in ``info["reward_<name>"]``, reward = their sum, in [-0.55, 1.2]):
    ``tracking = 0.5 exp(-(e / 0.5 rad)^2) + 0.5 exp(-(e / 0.1 rad)^2)`` with e the true tip
    orientation error (a coarse kernel for a gradient from afar, a fine one for precision);
    ``slack = -0.5 x fraction of slack tendons``; ``action_rate = -0.05 mean(da^2)``;
    ``hover = 0.2 exp(-(|p - p_set| / 0.1 m)^2)``.

    **Flight controller**: in ``arm`` mode the built-in sliding-mode controller holds the UAV
    within 1 cm RMS of its set point over a 10 s episode of random arm actions (measured
    0.2 cm; ``tests/test_envs.py::test_flight_controller_holds_uav_while_arm_moves_randomly``).

    **Start state**: keyframe ``hover`` at 1 m, +-2 cm position and +-5 cm/s velocity noise,
    arm straight with 4.7 N pretension per tendon.

    **Episode end**: terminated on crash (UAV below 0.1 m, tilt > 60 deg, > 3 m from the set
    point), a tendon above the structural limit (80 N), or divergence; truncated at 500 steps
    (10 s) by ``TimeLimit``.

    **Info**: ``tip_orientation_error_deg`` (true), ``target_alpha``, ``target_beta``, plus the
    common keys (``tension``, ``slack``, ``slack_time``, ``tip_pos_*``, ``diverged``).

    **Arguments**: ``target_period`` (s, 2.5), ``max_target_alpha`` (rad, 1.0),
    ``target_sequence`` (None: random targets; or ``[(alpha, beta), ...]`` rad to cycle, the
    paper's predefined orientations); all of ``AecomEnv``'s.

    **Version history**: v0: initial release.
    """

    task_fields = (("target", 2, np.pi), ("target_error", 2, 2 * np.pi))
    task_state = ("targets.alpha", "targets.beta", "targets._next", "targets._count",
                  "target_features", "_target_axis", "_error")

    def __init__(self, target_period: float = 2.5, max_target_alpha: float = 1.0,
                 target_sequence=None, num_worlds: int = 1, **kwargs):
        self.targets = BendTargets(target_period, max_target_alpha, target_sequence, num_worlds)
        self.target_features = np.zeros((num_worlds, 2))
        self._target_axis = np.zeros((num_worlds, 3))
        self._error = np.zeros(num_worlds)
        super().__init__(num_worlds=num_worlds, **kwargs)

    @property
    def target_alpha(self) -> np.ndarray:
        """(N,) rad, each world's target bend."""
        return self.targets.alpha

    @property
    def target_beta(self) -> np.ndarray:
        """(N,) rad, each world's target bending plane."""
        return self.targets.beta

    def _new_targets(self, due) -> None:
        a, b = self.targets.alpha[due], self.targets.beta[due]
        self.target_features[due] = kin.pcc_features(a, b)
        self._target_axis[due] = kin.pcc_tip_rotation(a, b)[:, :, 2]

    def _task_observation(self, est) -> np.ndarray:
        return np.concatenate([self.target_features, self.target_features - est.pcc_imu], axis=1)

    def _orientation_error(self) -> np.ndarray:
        """(N,) angle (rad) between the true tip axis and the target's, in the arm base frame."""
        ph, ids = self.physics, self.robot.ids
        base = ph.site_xmat[:, ids.arm_base_site].reshape(-1, 3, 3)
        tip_axis = ph.site_xmat[:, ids.tip_site].reshape(-1, 3, 3)[:, :, 2]
        cos = np.einsum("ni,nij,nj->n", tip_axis, base, self._target_axis)
        return np.arccos(np.clip(cos, -1.0, 1.0))

    def _reward_terms(self, est) -> dict[str, np.ndarray]:
        self._error = self._orientation_error()
        e = self._error
        tracking = tracking_reward(e, 0.5, 0.1)
        return {"tracking": tracking, **self._common_terms()}

    def _task_info(self, est) -> dict[str, np.ndarray]:
        fresh = self.time_in_episode == 0.0  # reset: no step has measured it yet
        if fresh.any():
            self._error = np.where(fresh, self._orientation_error(), self._error)
        return {
            "tip_orientation_error_deg": np.degrees(self._error),
            "target_alpha": self.targets.alpha.copy(),
            "target_beta": self.targets.beta.copy(),
        }

    def _render_markers(self):
        pb, Rb = self.robot.arm_base_pose(self.data)
        axis = Rb @ self._target_axis[0]
        tip = self.robot.tip_pose(self.data)[0]
        return [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.006, 0, 0], tip + 0.05 * axis,
                 [0.1, 0.9, 0.1, 1])]
