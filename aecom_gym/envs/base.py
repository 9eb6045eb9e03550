"""The thin base env: model, timing, actions, flight controller, sensors, episode end, render.

A task (one small file each) subclasses ``AecomEnv`` and supplies its reset, target, reward,
success and extra observation fields. See ``hover_bend.py`` for the smallest one.
"""

from __future__ import annotations

import inspect
import math
import os
from collections import deque
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from aecom_gym.control.flight import FlightParams, SlidingModeFlightController
from aecom_gym.envs.actions import ACTION_MODES, ActionMap
from aecom_gym.envs.config import (
    NO_RANDOMIZATION,
    NO_SENSOR_NOISE,
    DomainRandomization,
    SensorNoise,
    resolve,
)
from aecom_gym.envs.observation import ArmEstimate, ArmGeometry, ObservationBuilder, Readings
from aecom_gym.model import Robot, load_model, payload_inertia

TILT_LIMIT = np.deg2rad(60.0)  # rad: past this the UAV is lost
_COS_TILT_LIMIT = float(np.cos(TILT_LIMIT))
GROUND_CLEARANCE = 0.1  # m: UAV body below this height has crashed
MAX_SETPOINT_DISTANCE = 3.0  # m: further than this from the set point is a fly-away
# arm+setpoint: the set point's trajectory generator, per axis
SETPOINT_SPEED = 0.5  # m/s
SETPOINT_ACCEL = 2.0  # m/s^2
SETPOINT_GAIN = 4.0  # 1/s, speed command per m of remaining offset


class AecomEnv(gym.Env):
    """Base of the AeCoM envs (see the task classes for the spec sheets).

    Args:
        action_mode: one of ``"arm"``, ``"arm+setpoint"``, ``"rotors"``, ``"ctbr"``
            (see ``aecom_gym.envs.actions``).
        control_rate_hz: policy rate (Hz); ``dt = 1 / control_rate_hz``, a whole number of
            physics steps.
        flight_rate_hz: rate of the built-in flight controller and rate loop (Hz), a multiple
            of the control rate. At the default 50 Hz it holds the UAV as well as at 100 Hz
            (measured: same RMS hover error with the arm moving randomly) at half the cost.
        sensor_noise: ``True`` (defaults), ``False`` (exact sensors) or a ``SensorNoise``.
        domain_randomization: ``True``, ``False`` or a ``DomainRandomization``.
        tip_mass: payload at the tip (kg) or a ``(low, high)`` range sampled each episode.
        tendon_stiffness: override of the tendon stiffness (N/m), None = the model's.
        gimbal_stiffness: override of the gimbal spring stiffness (N m/rad), None = the model's.
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        render_size: (height, width) of ``rgb_array`` frames in pixels.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    #: the task's extra observation fields, ((name, size, bound), ...)
    task_fields: tuple[tuple[str, int, float], ...] = ()
    #: whether the task adds a gripper channel to the action
    has_gripper = False

    def __init__(
        self,
        action_mode: str = "arm",
        control_rate_hz: float = 50.0,
        flight_rate_hz: float = 50.0,
        sensor_noise: bool | SensorNoise = True,
        domain_randomization: bool | DomainRandomization = True,
        tip_mass: float | tuple[float, float] = 0.0,
        tendon_stiffness: float | None = None,
        gimbal_stiffness: float | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        **unknown: Any,
    ):
        if unknown:
            allowed = sorted({
                name for cls in type(self).__mro__ if issubclass(cls, AecomEnv)
                for name, par in inspect.signature(cls.__init__).parameters.items()
                if name != "self" and par.kind is not par.VAR_KEYWORD})
            raise ValueError(f"unknown argument(s) {sorted(unknown)} for {type(self).__name__}; "
                             f"allowed: {allowed}")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        self.noise = resolve(sensor_noise, SensorNoise, NO_SENSOR_NOISE)
        self.randomization = resolve(domain_randomization, DomainRandomization, NO_RANDOMIZATION)
        self.tip_mass_range = _mass_range(tip_mass)
        self._noise_scale = _noise_scale(self.noise, 1.0 / control_rate_hz)

        self.model = self._build_model()
        if tendon_stiffness is not None:
            self.model.tendon_stiffness[:] = _positive(tendon_stiffness, "tendon_stiffness")
        self.robot = Robot(self.model)
        ids = self.robot.ids
        if gimbal_stiffness is not None:
            qpos_to_jnt = {int(self.model.jnt_qposadr[j]): j for j in range(self.model.njnt)}
            for adr in ids.gimbal_qpos:
                self.model.jnt_stiffness[qpos_to_jnt[int(adr)]] = _positive(
                    gimbal_stiffness, "gimbal_stiffness")
        self.data = mujoco.MjData(self.model)
        self._nominal = {
            "uav_mass": float(self.model.body_mass[ids.uav_body]),
            "uav_inertia": self.model.body_inertia[ids.uav_body].copy(),
            "jnt_stiffness": self.model.jnt_stiffness.copy(),
            "tendon_stiffness": self.model.tendon_stiffness.copy(),
            "motor_lag": self.model.actuator_dynprm[ids.rotor_actuators, 0].copy(),
        }

        # timing: physics timestep < flight-controller tick < control step
        self.timestep = float(self.model.opt.timestep)
        self.frame_skip = _ratio(1.0 / control_rate_hz, self.timestep, "control period", "timestep")
        self.flight_ticks = _ratio(flight_rate_hz, control_rate_hz, "flight rate", "control rate")
        if self.frame_skip % self.flight_ticks:
            raise ValueError("flight_rate_hz must divide the physics rate into whole steps")
        self.substeps = self.frame_skip // self.flight_ticks
        self.dt = self.frame_skip * self.timestep
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        p = self.robot.params
        self.actions = ActionMap(
            mode=action_mode,
            spool_range=p.spool_range,
            max_thrust=p.max_rotor_thrust,
            gripper_range=p.gripper_range if self.has_gripper else None,
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.actions.dim,), np.float32)
        geometry = ArmGeometry(p.routing_radius, p.arm_length, p.spool_radius,
                               self.robot.mount_transform())
        self.observer = ObservationBuilder(geometry, self.task_fields, self.actions.dim)
        self.obs_layout = self.observer.layout
        high = self.observer.high
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)

        # the flight controller knows the nominal robot, not the randomised one
        self.flight = SlidingModeFlightController(FlightParams.from_model(self.model))
        self._hover_key = self.model.key("hover").id
        self._key_ctrl = self.model.key_ctrl[self._hover_key].copy()
        self.render_mode = render_mode
        self.render_size = render_size
        self._renderer = None
        self._viewer = None

    # ----------------------------------------------------------------- hooks for tasks
    def _build_model(self) -> mujoco.MjModel:
        """The compiled model for this task (override to add objects)."""
        return load_model()

    def _task_reset(self) -> None:
        """Sample the task's targets and set ``self.setpoint`` (called by ``reset``)."""

    def _task_update(self) -> None:
        """Advance moving targets / set points before each control step."""

    def _task_observation(self, est: ArmEstimate) -> np.ndarray:
        """The task's extra observation fields, concatenated (``task_fields`` order)."""
        return np.zeros(0)

    def _reward_terms(self, est: ArmEstimate) -> dict[str, float]:
        """Reward terms; the reward is their sum."""
        raise NotImplementedError

    def _task_info(self, est: ArmEstimate) -> dict[str, Any]:
        """Task metrics for ``info`` (``is_success`` where the task has success)."""
        return {}

    def _task_terminated(self) -> bool:
        return False

    def _render_markers(self) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """Targets to draw: ``(mjtGeom type, size (3,), pos (3,), rgba (4,))``."""
        return []

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        self._randomize(rng)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._hover_key)
        ids = self.robot.ids
        if ids.root_qpos is not None:
            d.qpos[0:3] += rng.uniform(-0.02, 0.02, 3)
            d.qvel[0:3] = rng.uniform(-0.05, 0.05, 3)
        self.setpoint = d.qpos[0:3].copy() if ids.root_qpos is not None else np.zeros(3)
        self.setpoint_velocity = np.zeros(3)
        self.setpoint_offset = np.zeros(3)
        self._offset_rate = np.zeros(3)
        self.time_in_episode = 0.0
        self._task_reset()
        mujoco.mj_forward(m, d)
        self.flight.reset()
        self._servo_goal = d.ctrl[ids.servo_actuators].copy()
        self._servo_queue = deque([self._servo_goal.copy()] * (self._servo_delay + 1),
                                  maxlen=self._servo_delay + 1)
        # the gyro's turn-on bias, then a random walk (zero when the walk is switched off)
        has_bias = self.noise.imu_gyro_bias_walk > 0
        self._gyro_bias = rng.normal(0.0, 2 * self.noise.imu_gyro_std, 3) * has_bias
        self.previous_action = np.zeros(self.actions.dim)
        self.previous_action[self.actions.tendon_slice] = self.actions.tendon_action(
            self._servo_goal)
        if self.has_gripper:
            lo, hi = self.actions.gripper_range
            self.previous_action[-1] = 2 * (d.ctrl[ids.gripper_actuator] - lo) / (hi - lo) - 1
        self._action_change = np.zeros(self.actions.dim)
        self._warnings0 = _warning_total(d)
        self.slack_time = np.zeros(4)
        self.slack_events = np.zeros(4, dtype=np.int64)
        self._tension = self.robot.tensions(d)
        self._was_slack = self._tension < self.robot.params.slack_threshold
        self._prev_tip_quat = None
        readings = self._read_sensors()
        est = self.observer.estimate(readings)
        obs = self._observation(readings, est)
        self._last_obs = obs
        info = self._info(est, {}, diverged=False)
        return obs.copy(), info

    def step(self, action):
        """Advance one control step.

        Out-of-range actions are clipped to [-1, 1]. A NaN/inf or wrongly shaped action raises
        ``ValueError``. If the physics diverges, the step returns the last good observation,
        reward 0, ``terminated=True`` and ``info["diverged"] = True``.
        """
        a = self.begin_step(action)
        for _ in range(self.flight_ticks):
            self.control_tick(a)
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        return self.end_step(a)

    # The step in three parts, so that the native vector env can run the physics of many
    # worlds on MuJoCo's threads between them (aecom_gym.vector); step() is their sequence.
    def begin_step(self, action) -> np.ndarray:
        """Validate the action and apply everything that is set once per control step."""
        a = self.actions.validate(action)
        d, ids = self.data, self.robot.ids
        self._task_update()
        self._servo_queue.append(self.actions.spool_goals(a))
        if self.has_gripper:
            d.ctrl[ids.gripper_actuator] = self.actions.gripper_opening(a)
        if self.actions.mode == "arm+setpoint":
            # like a flight stack's trajectory generator: the reference moves towards the
            # commanded offset with bounded speed and acceleration, and its velocity is fed
            # forward, so a policy flipping its command every step cannot demand flips of the
            # UAV (per axis: v_des = clip(gain * error, +-speed), |dv/dt| <= accel)
            error = self.actions.setpoint_offset(a) - self.setpoint_offset
            v_des = np.clip(SETPOINT_GAIN * error, -SETPOINT_SPEED, SETPOINT_SPEED)
            dv = np.clip(v_des - self._offset_rate, -SETPOINT_ACCEL * self.dt,
                         SETPOINT_ACCEL * self.dt)
            self._offset_rate = self._offset_rate + dv
            self.setpoint_offset = self.setpoint_offset + self._offset_rate * self.dt
        self._reference_velocity = self.setpoint_velocity + self._offset_rate
        return a

    def control_tick(self, a: np.ndarray) -> None:
        """Servo goals (rate-limited) and rotor thrusts for the next ``substeps`` physics steps."""
        d, ids = self.data, self.robot.ids
        tick = self.substeps * self.timestep
        servo_step = self.robot.params.servo_max_speed * self.robot.params.spool_radius * tick
        target = self._servo_queue[0]
        self._servo_goal += np.clip(target - self._servo_goal, -servo_step, servo_step)
        d.ctrl[ids.servo_actuators] = self._servo_goal
        d.ctrl[ids.rotor_actuators] = self._rotor_command(a, tick, self._reference_velocity)

    def end_step(self, a: np.ndarray):
        """After the physics: sensors, observation, reward, episode end, info."""
        self.time_in_episode += self.dt
        self._action_change = a - self.previous_action
        self.previous_action = a
        if self._diverged():
            info = self._info(None, {}, diverged=True)
            return self._last_obs.copy(), 0.0, True, False, info

        self._tension = self.robot.tensions(self.data)
        self._track_slack()
        readings = self._read_sensors()
        est = self.observer.estimate(readings)
        obs = self._observation(readings, est)
        self._last_obs = obs
        terms = self._reward_terms(est)
        reward = float(sum(terms.values()))
        terminated = self._crashed() or self._task_terminated()
        info = self._info(est, terms, diverged=False)
        if self.render_mode == "human":
            self.render()
        return obs.copy(), reward, terminated, False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode to make()")
            return None
        if self.render_mode == "human":
            return self._render_human()
        if self._renderer is None:
            h, w = self.render_size
            self._renderer = mujoco.Renderer(self.model, height=h, width=w)
        self._renderer.update_scene(self.data, camera="track")
        self._add_markers(self._renderer.scene)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_viewer"] = None
        return state

    # ----------------------------------------------------------------- internals
    def _randomize(self, rng: np.random.Generator) -> None:
        r, m, ids, nom = self.randomization, self.model, self.robot.ids, self._nominal
        mass = rng.uniform(*r.mass_scale)
        m.body_mass[ids.uav_body] = nom["uav_mass"] * mass
        m.body_inertia[ids.uav_body] = nom["uav_inertia"] * mass
        m.jnt_stiffness[:] = nom["jnt_stiffness"] * rng.uniform(*r.spring_stiffness_scale)
        m.tendon_stiffness[:] = nom["tendon_stiffness"] * rng.uniform(*r.tendon_stiffness_scale)
        m.actuator_dynprm[ids.rotor_actuators, 0] = nom["motor_lag"] * rng.uniform(
            *r.motor_lag_scale)
        lo, hi = r.servo_delay_steps
        self._servo_delay = int(rng.integers(lo, hi + 1))
        self.tip_mass = float(rng.uniform(*self.tip_mass_range))
        _set_payload(m, ids.payload_body, self.tip_mass)

    def _rotor_command(self, a: np.ndarray, tick: float, velocity_ref: np.ndarray) -> np.ndarray:
        d, mode = self.data, self.actions.mode
        if mode == "rotors":
            return self.actions.rotor_thrusts(a)
        quat, omega = d.qpos[3:7], d.qvel[3:6]
        if mode == "ctbr":
            collective, rates = self.actions.ctbr(a)
            return self.flight.rates_to_thrusts(collective, rates, omega)
        # the flight controller sees the motion-capture state, like on the real robot
        return self.flight(
            d.qpos[0:3], d.qvel[0:3], quat, omega,
            self.setpoint + self.setpoint_offset, velocity_ref, 0.0, 0.0, dt=tick,
        )

    def _read_sensors(self) -> Readings:
        d, rb, n = self.data, self.robot, self.noise
        # one standard-normal draw per step for every noise channel (layout: _noise_scale)
        z = self.np_random.standard_normal(_NOISE_DIM) * self._noise_scale
        if n.servo_quantisation:
            angles = rb.servo_steps(d) * (2 * np.pi / rb.params.steps_per_rev)
        else:
            angles = rb.servo_angles(d)
        self._gyro_bias = self._gyro_bias + z[25:28]
        sensors = d.sensordata
        s = rb.ids.sensor
        tip_quat = sensors[s["imu_tip_quat"]].copy()
        if self._prev_tip_quat is None:  # reset: no previous sample yet
            tip_rate = sensors[s["imu_tip_gyro"]].copy()
        else:
            # The MPU9250's digital low-pass filter, modelled as the mean rate over the control
            # period: an instantaneous sample would alias the arm's ringing between servo steps.
            tip_rate = np.empty(3)
            mujoco.mju_subQuat(tip_rate, tip_quat, self._prev_tip_quat)
            tip_rate /= self.dt
        self._prev_tip_quat = tip_quat
        return Readings(
            uav_position=d.qpos[0:3] + z[0:3],
            uav_velocity=d.qvel[0:3] + z[3:6],
            uav_quat=_rotate_quat(sensors[s["imu_body_quat"]], z[6:9]),
            uav_rates=sensors[s["imu_body_gyro"]] + z[9:12],
            servo_angles=angles,
            tensions=np.maximum(self._tension + z[12:16], 0.0),
            imu_quat=_rotate_quat(tip_quat, z[16:19]),
            imu_gyro=tip_rate + self._gyro_bias + z[19:22],
            imu_accel=sensors[s["imu_tip_accel"]] + z[22:25],
        )

    def _observation(self, readings: Readings, est: ArmEstimate) -> np.ndarray:
        task = self._task_observation(est)
        return self.observer.build(readings, est, self.setpoint + self.setpoint_offset, task,
                                   self.previous_action)

    def _common_terms(self) -> dict[str, float]:
        """Penalties every task shares, each bounded: slack, action rate, UAV hover error."""
        if self.robot.ids.root_qpos is None:
            pos_err2 = 0.0
        else:
            e = self.data.qpos[0:3] - self.setpoint - self.setpoint_offset
            pos_err2 = float(e @ e)
        change = self._action_change
        return {
            "slack": -0.5 * float(self._was_slack.sum()) / 4.0,
            "action_rate": -0.05 * float(change @ change) / change.size,
            "hover": 0.2 * math.exp(-pos_err2 / 0.01),
        }

    def _track_slack(self) -> None:
        slack = self._tension < self.robot.params.slack_threshold
        self.slack_time += slack * self.dt
        self.slack_events += slack & ~self._was_slack
        self._was_slack = slack

    def true_arm_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground truth (alpha, beta)-free tip pose relative to the arm base: (p (3,), R (3,3))."""
        pb, Rb = self.robot.arm_base_pose(self.data)
        pt, Rt = self.robot.tip_pose(self.data)
        return Rb.T @ (pt - pb), Rb.T @ Rt

    def _diverged(self) -> bool:
        # MuJoCo flags NaN/huge qpos, qvel and qacc itself (and then silently resets the
        # state): any new warning since reset means the physics is no longer trustworthy. The
        # velocity bound catches blow-ups that are still finite (NaN compares False too).
        d = self.data
        return _warning_total(d) > self._warnings0 or not np.abs(d.qvel).max() < 1e3

    def _crashed(self) -> bool:
        d, ids = self.data, self.robot.ids
        if self._tension.max() > self.robot.params.structural_load_limit:
            return True
        if ids.root_qpos is None:
            return False
        away = d.qpos[0:3] - self.setpoint
        return bool(d.qpos[2] < GROUND_CLEARANCE or d.xmat[ids.uav_body][8] < _COS_TILT_LIMIT
                    or away @ away > MAX_SETPOINT_DISTANCE**2)

    def _info(self, est: ArmEstimate | None, terms: dict[str, float], diverged: bool) -> dict:
        d, rb = self.data, self.robot
        info: dict[str, Any] = {f"reward_{k}": float(v) for k, v in terms.items()}
        info["diverged"] = diverged
        info["tension"] = self._tension.copy() if not diverged else np.zeros(4)
        info["slack"] = self._was_slack.copy() if not diverged else np.zeros(4, dtype=bool)
        info["slack_time"] = self.slack_time.copy()
        info["slack_events"] = self.slack_events.copy()
        info["tip_mass"] = self.tip_mass
        if est is not None:
            info["tip_pos_true"] = rb.tip_pose(d)[0]
            info["tip_pos_imu_pcc"] = est.tip_world_imu_pcc.copy()
            info["tip_pos_tendon_pcc"] = est.tip_world_tendon_pcc.copy()
            info["uav_position"] = d.qpos[0:3].copy()
            info["setpoint"] = self.setpoint + self.setpoint_offset
            info.update(self._task_info(est))
        return info

    def _add_markers(self, scene: mujoco.MjvScene) -> None:
        for geom_type, size, pos, rgba in self._render_markers():
            if scene.ngeom >= scene.maxgeom:
                return
            mujoco.mjv_initGeom(scene.geoms[scene.ngeom], geom_type, np.asarray(size, float),
                                np.asarray(pos, float), np.eye(3).ravel(),
                                np.asarray(rgba, np.float32))
            scene.ngeom += 1

    def _render_human(self):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set); "
                               "use render_mode='rgb_array' with MUJOCO_GL=egl for headless runs")
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        with self._viewer.lock():
            self._viewer.user_scn.ngeom = 0
            self._add_markers(self._viewer.user_scn)
        self._viewer.sync()
        return None


def _warning_total(d: mujoco.MjData) -> int:
    return int(d.warning.number.sum())


def _rotate_quat(q: np.ndarray, small_angle: np.ndarray) -> np.ndarray:
    """q composed with the small rotation ``small_angle`` (rad, body frame)."""
    dq = np.array([1.0, *(0.5 * small_angle)])
    out = np.empty(4)
    mujoco.mju_mulQuat(out, q, dq / math.sqrt(dq @ dq))
    return out


_NOISE_DIM = 28


def _noise_scale(n: SensorNoise, dt: float) -> np.ndarray:
    """Per-channel standard deviations, in the order ``_read_sensors`` uses them."""
    return np.concatenate([
        np.full(3, n.uav_position_std), np.full(3, n.uav_velocity_std),
        np.full(3, n.imu_attitude_std), np.full(3, n.imu_gyro_std),
        np.full(4, n.tension_std),
        np.full(3, n.imu_attitude_std), np.full(3, n.imu_gyro_std), np.full(3, n.imu_accel_std),
        np.full(3, n.imu_gyro_bias_walk * math.sqrt(dt)),
    ])


def _set_payload(m: mujoco.MjModel, body: int, mass: float) -> None:
    m.body_mass[body] = mass
    m.body_inertia[body] = payload_inertia(mass)


def _mass_range(tip_mass) -> tuple[float, float]:
    lo, hi = (tip_mass, tip_mass) if np.isscalar(tip_mass) else tuple(tip_mass)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
        raise ValueError(
            f"tip_mass must be a mass >= 0 kg or a (low, high) range, got {tip_mass!r}")
    return float(lo), float(hi)


def _positive(x: float, name: str) -> float:
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a finite positive number, got {x!r}")
    return float(x)


def _ratio(a: float, b: float, name_a: str, name_b: str) -> int:
    n = int(round(a / b))
    if n < 1 or abs(n * b - a) > 1e-9 * max(a, 1.0):
        raise ValueError(f"{name_a} ({a}) must be a whole multiple of the {name_b} ({b})")
    return n
