"""AeCoM/circle-trace-v0: the tip draws a circle in the world frame while the UAV flies."""

from __future__ import annotations

import mujoco
import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.envs.base import AecomEnv, tracking_reward

PLANES = ("horizontal", "vertical")


class CircleTraceEnv(AecomEnv):
    """The tip follows a point moving on a circle fixed in the world, while the UAV flies.

    The paper's dynamic-motion experiment (Sec. V-B, "drawing a circle"). The circle's centre
    sits below the start set point, at the depth the tip reaches when bent to the circle's
    radius; the reference point goes round once every ``period`` seconds. Meanwhile the
    UAV's set point sways along x by ``uav_amplitude`` m (period ``2 * period``), so the arm
    must also reject the UAV's motion.

    **Action** (float32, [-1, 1], clipped): mode channels then 4 tendon servo goals
    (default mode ``arm``).

    **Observation**: common layout, then

    ==================  ====  ====================================================
    target_error        3     reference point minus the IMU-PCC tip, world (m)
    phase               2     (sin, cos) of the circle phase
    ==================  ====  ====================================================

    then the previous action.

    **Reward** (terms in ``info``): ``tracking = 0.5 exp(-(e / 0.05 m)^2) +
    0.5 exp(-(e / 0.01 m)^2)`` with e the true tip distance to the reference; plus the shared
    ``slack``, ``action_rate``, ``hover`` terms.

    **Start state / episode end**: as hover-bend; 500 steps (10 s).

    **Info**: ``tip_error_mm`` (this step), ``tip_rms_mm`` (episode so far), ``target``.

    **Arguments**: ``radius`` (m, 0.04), ``period`` (s, 4.0), ``plane`` (``"horizontal"``
    or ``"vertical"``: the x-z plane; the arm cannot shorten, so there the UAV set point
    carries the circle's vertical component), ``uav_amplitude`` (m, 0.02: the arm cannot shorten,
    so a larger sway puts part of the reference out of its reach); all of ``AecomEnv``'s.

    **Version history**: v0: initial release.
    """

    task_fields = (("target_error", 3, 10.0), ("phase", 2, 1.0))
    task_state = ("_start_setpoint", "_phase0", "_sq_err_sum", "_n_err", "target")

    def __init__(self, radius: float = 0.04, period: float = 4.0, plane: str = "horizontal",
                 uav_amplitude: float = 0.02, num_worlds: int = 1, **kwargs):
        if not 0 < radius <= 0.12:
            raise ValueError(f"radius must be in (0, 0.12] m (the arm's reach), got {radius!r}")
        if not period > 0:
            raise ValueError(f"period must be > 0 s, got {period!r}")
        if plane not in PLANES:
            raise ValueError(f"plane must be one of {PLANES}, got {plane!r}")
        if not 0 <= uav_amplitude <= 0.5:
            raise ValueError(f"uav_amplitude must be in [0, 0.5] m, got {uav_amplitude!r}")
        self.radius, self.period, self.plane = float(radius), float(period), plane
        self.uav_amplitude = float(uav_amplitude)
        self._start_setpoint = np.zeros((num_worlds, 3))
        self._phase0 = np.zeros(num_worlds)
        self._sq_err_sum = np.zeros(num_worlds)
        self._n_err = np.zeros(num_worlds, dtype=np.int64)
        self.target = np.zeros((num_worlds, 3))
        super().__init__(num_worlds=num_worlds, **kwargs)
        self._centre_offset = self._circle_centre_offset()
        # the circle's plane: ring(phi) = cos(phi) first_axis + sin(phi) second_axis
        self._second_axis = 1 if plane == "horizontal" else 2

    def _circle_centre_offset(self) -> np.ndarray:
        """World offset of the circle centre from the UAV set point (arm hangs straight down)."""
        p = self.robot.params
        alphas = np.linspace(1e-3, 1.5, 3000)
        reach = kin.pcc_tip_position(alphas, 0.0, p.arm_length)
        alpha = alphas[np.argmin(np.abs(reach[:, 0] - self.radius))]
        depth = kin.pcc_tip_position(alpha, 0.0, p.arm_length)[2]
        base = self.observer.geometry.T_U_Sb[:3, 3]
        return base - np.array([0.0, 0.0, depth])

    def _task_reset(self, w, data, rng) -> None:
        self._start_setpoint[w] = self.setpoint[w]
        self._phase0[w] = rng.uniform(-np.pi, np.pi)
        self._sq_err_sum[w], self._n_err[w] = 0.0, 0
        self._task_update()

    def _phase(self) -> np.ndarray:
        return self._phase0 + 2 * np.pi * self.time_in_episode / self.period

    def _task_update(self) -> None:
        w = np.pi / self.period  # UAV sway at half the circle's angular rate
        t = self.time_in_episode
        phi = self._phase()
        sway = np.zeros((self.num_worlds, 3))
        sway_rate = np.zeros((self.num_worlds, 3))
        sway[:, 0] = self.uav_amplitude * np.sin(w * t)
        sway_rate[:, 0] = self.uav_amplitude * w * np.cos(w * t)
        if self.plane == "vertical":
            # the arm has 2 DOF and cannot shorten: the UAV carries the circle's vertical part
            sway[:, 2] = self.radius * np.sin(phi)
            sway_rate[:, 2] = self.radius * np.cos(phi) * 2 * np.pi / self.period
        self.setpoint = self._start_setpoint + sway
        self.setpoint_velocity = sway_rate
        self.target = self._start_setpoint + self._centre_offset
        self.target[:, 0] += self.radius * np.cos(phi)
        self.target[:, self._second_axis] += self.radius * np.sin(phi)

    def _task_observation(self, est) -> np.ndarray:
        phi = self._phase()
        return np.concatenate([self.target - est.tip_world_imu_pcc,
                               np.sin(phi)[:, None], np.cos(phi)[:, None]], axis=1)

    def _tip_error(self) -> np.ndarray:
        e = self._tip_positions() - self.target
        return np.sqrt((e * e).sum(axis=1))

    def _reward_terms(self, est) -> dict[str, np.ndarray]:
        e = self._tip_error()
        self._sq_err_sum += e * e
        self._n_err += 1
        tracking = tracking_reward(e, 0.05, 0.01)
        return {"tracking": tracking, **self._common_terms()}

    def _task_info(self, est) -> dict[str, np.ndarray]:
        e = self._tip_error()
        rms = np.sqrt(np.divide(self._sq_err_sum, self._n_err, out=e * e, where=self._n_err > 0))
        return {"tip_error_mm": 1e3 * e, "tip_rms_mm": 1e3 * rms, "target": self.target.copy()}

    def _render_markers(self):
        markers = [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.006, 0, 0], self.target[0],
                    [0.1, 0.9, 0.1, 1])]
        centre = self._start_setpoint[0] + self._centre_offset
        for phi in np.linspace(0, 2 * np.pi, 24, endpoint=False):
            ring = np.zeros(3)
            ring[0], ring[self._second_axis] = np.cos(phi), np.sin(phi)
            markers.append((mujoco.mjtGeom.mjGEOM_SPHERE, [0.002, 0, 0],
                            centre + self.radius * ring, [0.9, 0.9, 0.9, 0.6]))
        return markers
