"""AeCoM/circle-trace-v0: the tip draws a circle in the world frame while the UAV flies."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.kernels import kernel
from aecom_gym.tasks.base import Task
from aecom_gym.tasks.checks import number
from aecom_gym.tasks.rewards import tracking_reward
from aecom_gym.tasks.state import WorldBatch, per_world

PLANES = ("horizontal", "vertical")
#: the tracking kernel's coarse and fine scales (m): a gradient from 5 cm, precision within 1 cm
TRACKING_SCALES = (0.05, 0.01)


@dataclass
class CircleState(WorldBatch):
    start_setpoint: np.ndarray = per_world(3)  # m, the UAV set point at reset
    phase0: np.ndarray = per_world()  # rad, the reference's phase at reset
    sq_err_sum: np.ndarray = per_world()  # m^2, the tip error's running sum of squares
    n_err: np.ndarray = per_world(dtype=np.int64)
    target: np.ndarray = per_world(3)  # m, the reference point (world)


class CircleTraceTask(Task):
    """The tip follows a point on a circle fixed in the world; ``CircleTraceEnv``'s spec sheet.

    Args:
        radius: m, in (0, 0.12] (the arm's reach).
        period: s per revolution, > 0.
        plane: ``"horizontal"`` or ``"vertical"`` (x-z).
        uav_amplitude: m, the UAV set point's sway along x, in [0, 0.5].
    """

    fields = (("target_error", 3, 10.0), ("phase", 2, 1.0))
    terms = ("tracking",)
    State = CircleState

    def __init__(self, radius: float = 0.04, period: float = 4.0, plane: str = "horizontal",
                 uav_amplitude: float = 0.02):
        self.radius = number("radius", radius, gt=0, le=0.12, unit="m (the arm's reach)")
        self.period = number("period", period, gt=0, unit="s")
        if plane not in PLANES:
            raise ValueError(f"plane must be one of {PLANES}, got {plane!r}")
        self.plane = plane
        self.uav_amplitude = number("uav_amplitude", uav_amplitude, ge=0, le=0.5, unit="m")
        # the circle's plane: ring(phi) = cos(phi) first_axis + sin(phi) second_axis
        self._second_axis = 1 if plane == "horizontal" else 2

    def bind(self, ctx) -> None:
        super().bind(ctx)
        self._centre_offset = self._circle_centre_offset()

    def _circle_centre_offset(self) -> np.ndarray:
        """World offset of the circle centre from the UAV set point (arm hangs straight down)."""
        length = self.ctx.arm_length
        alphas = np.linspace(1e-3, 1.5, 3000)
        reach = kin.pcc_tip_position(alphas, 0.0, length)
        alpha = alphas[np.argmin(np.abs(reach[:, 0] - self.radius))]
        depth = kin.pcc_tip_position(alpha, 0.0, length)[2]
        return self.ctx.T_U_Sb[:3, 3] - np.array([0.0, 0.0, depth])

    def reset(self, w, setpoint, rng) -> None:
        st = self.state
        st.start_setpoint[w] = setpoint
        st.phase0[w] = rng.uniform(-np.pi, np.pi)
        st.sq_err_sum[w], st.n_err[w] = 0.0, 0

    def update(self, time, rngs, only=None):
        st, n = self.state, self.ctx.num_worlds
        setpoint, setpoint_rate = np.empty((n, 3)), np.empty((n, 3))
        _reference(time, st.phase0, st.start_setpoint, self._centre_offset, self.radius,
                   self.period, self.uav_amplitude, self.plane == "vertical",
                   self._second_axis, st.target, setpoint, setpoint_rate)
        return setpoint, setpoint_rate

    def observation(self, view) -> np.ndarray:
        out = np.empty((self.ctx.num_worlds, 5))
        _observation(view.time, self.state.phase0, self.period, self.state.target,
                     view.estimate.tip_world_imu_pcc, out)
        return out

    def reward(self, view) -> dict[str, np.ndarray]:
        return {"tracking": tracking_reward(self._tip_error(view, True)[0], *TRACKING_SCALES)}

    def info(self, view) -> dict[str, np.ndarray]:
        e, rms = self._tip_error(view, False)
        return {"tip_error_mm": 1e3 * e, "tip_rms_mm": 1e3 * rms,
                "target": self.state.target.copy()}

    def _tip_error(self, view, accumulate: bool) -> np.ndarray:
        """(2, N) m: the tip's distance from the reference point, and its RMS over the
        episode's reward steps (``accumulate``: this is one)."""
        st = self.state
        out = np.empty((2, self.ctx.num_worlds))
        _tip_error(view.tip_position, st.target, st.sq_err_sum, st.n_err, accumulate, out)
        return out

    def markers(self, view):
        st = self.state
        markers = [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.006, 0, 0], st.target[0],
                    [0.1, 0.9, 0.1, 1])]
        centre = st.start_setpoint[0] + self._centre_offset
        for phi in np.linspace(0, 2 * np.pi, 24, endpoint=False):
            ring = np.zeros(3)
            ring[0], ring[self._second_axis] = np.cos(phi), np.sin(phi)
            markers.append((mujoco.mjtGeom.mjGEOM_SPHERE, [0.002, 0, 0],
                            centre + self.radius * ring, [0.9, 0.9, 0.9, 0.6]))
        return markers


@kernel
def _reference(time, phase0, start, centre_offset, radius, period, amplitude, vertical,
               second_axis, target, setpoint, setpoint_rate):
    """Each world's reference point ``target`` (N, 3) m at ``time`` (N,) s, and the UAV set
    point (N, 3) m and its rate (m/s): the start set point swaying along x at half the circle's
    angular rate (and, in the vertical plane, carrying the circle's vertical part, which the
    2-DOF arm cannot reach by shortening)."""
    w = math.pi / period
    for n in range(time.shape[0]):
        phi = phase0[n] + 2 * math.pi * time[n] / period
        for i in range(3):
            target[n, i] = start[n, i] + centre_offset[i]
            setpoint[n, i] = start[n, i]
            setpoint_rate[n, i] = 0.0
        setpoint[n, 0] += amplitude * math.sin(w * time[n])
        setpoint_rate[n, 0] = amplitude * w * math.cos(w * time[n])
        if vertical:
            setpoint[n, 2] += radius * math.sin(phi)
            setpoint_rate[n, 2] = radius * math.cos(phi) * 2 * math.pi / period
        target[n, 0] += radius * math.cos(phi)
        target[n, second_axis] += radius * math.sin(phi)


@kernel
def _observation(time, phase0, period, target, tip_estimate, out):
    """``out`` (N, 5): the target less the IMU-PCC tip estimate (m, world), then the sine and
    cosine of the reference's phase at ``time``."""
    for n in range(time.shape[0]):
        phi = phase0[n] + 2 * math.pi * time[n] / period
        for i in range(3):
            out[n, i] = target[n, i] - tip_estimate[n, i]
        out[n, 3] = math.sin(phi)
        out[n, 4] = math.cos(phi)


@kernel
def _tip_error(tip, target, sq_err_sum, n_err, accumulate, out):
    """``out[0]`` (N,) m: the true tip's distance from the reference point, ``out[1]`` its RMS
    over the episode's reward steps so far (the distance itself before the first); with
    ``accumulate`` (a reward step) the distance joins the running sum of squares first."""
    for n in range(tip.shape[0]):
        e0, e1, e2 = tip[n, 0] - target[n, 0], tip[n, 1] - target[n, 1], tip[n, 2] - target[n, 2]
        e = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if accumulate:
            sq_err_sum[n] += e * e
            n_err[n] += 1
        out[0, n] = e
        # before the first reward step, the RMS of the distance alone: sqrt(e^2), rounded as
        # the running RMS would be, not e itself
        out[1, n] = math.sqrt(sq_err_sum[n] / n_err[n]) if n_err[n] > 0 else math.sqrt(e * e)
