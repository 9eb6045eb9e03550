"""``AecomEnv``: a task composed with the MuJoCo plant of the robot.

The plant (``aecom_gym.envs.plant.SimPlant``) owns the model, the physics cadence, the
servos' slew and bus delay, the built-in flight controller, the sensor model and the crash
checks; the episode core (``aecom_gym.tasks.episode.EpisodeCore``) owns the time, the set
point, the previous action, the slack counters, the shared reward terms and the common info;
the task (``aecom_gym.tasks``) owns its targets, reward terms, success, termination and extra
observation fields, and reads the plant only through a ``SimView``. Each ID's env class
(``hover_bend.py`` and the others) is its spec sheet and kwargs.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from aecom_gym.envs import render
from aecom_gym.envs.config import DomainRandomization, SensorNoise, SimConfig
from aecom_gym.envs.episode import episode_steps
from aecom_gym.envs.plant import SIGNAL_SENSORS, SimPlant
from aecom_gym.envs.worlds import WorldSteps
from aecom_gym.model import Robot
from aecom_gym.tasks.base import Task, TaskContext
from aecom_gym.tasks.checks import frame_size, number
from aecom_gym.tasks.episode import EpisodeCore, world_row
from aecom_gym.tasks.interface import task_interface
from aecom_gym.tasks.rewards import SharedTerms, tracking_reward
from aecom_gym.wind import Wind

__all__ = ["SIGNAL_SENSORS", "AecomEnv", "tracking_reward"]

#: what the env reads of its plant under the plant's own names (``env.model``, ``env.physics``,
#: ...): the plant's model and data, its readers, physics, sensors, flight controller, state
#: and timing
PLANT_ATTRIBUTES = ("models", "model", "datas", "data", "robot", "physics", "randomizer",
                    "scene", "sensors", "flight", "state", "wind", "wind_config", "noise",
                    "randomization", "model_params", "reset_noise", "num_worlds", "timestep",
                    "frame_skip", "flight_ticks", "substeps", "dt")


def _plant_attribute(name: str) -> property:
    return property(lambda self: getattr(self.plant, name),
                    lambda self, value: setattr(self.plant, name, value),
                    doc=f"The plant's ``{name}`` (``aecom_gym.envs.plant.SimPlant``).")


def _state_alias(name: str, doc: str, owner: str = "episode") -> property:
    """A property reading and writing ``<owner>.state.<name>`` (the public per-world arrays:
    the episode core's, or the plant's ``self.state``)."""
    def state(self):
        return self.episode.state if owner == "episode" else self.state

    return property(lambda self: getattr(state(self), name),
                    lambda self, value: setattr(state(self), name, value), doc=doc)


class AecomEnv(WorldSteps, gym.Env):
    """A task on the simulated robot (see each task's env class for its spec sheet).

    An env simulates ``num_worlds`` worlds at once. ``gym.make`` builds one, and ``reset`` /
    ``step`` are the one-world Gymnasium API; the native vector env (``aecom_gym.vector``)
    builds N and drives the world-batched methods ``reset_worlds``, ``begin_step``,
    ``control_tick``, ``step_physics`` and ``end_step`` directly. Per-world state lives in
    dataclasses with the world axis first (``self.state``, ``task.state``, ``sensors.states()``),
    and the per-step code is numpy across worlds, never a loop over them (the loops left are
    one random draw per world from its own generator, which keeps each world's stream that of
    a single env).

    Args:
        task: the task (``HoverBendEnv`` and the other task envs pass their own).
        action_mode: one of ``"arm"``, ``"arm+setpoint"``, ``"rotors"``, ``"ctbr"``
            (see ``aecom_gym.tasks.actions``); None: the task's default.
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
        hole_friction: override of the tendon friction coefficient in the disk holes (capstan
            model, ``aecom_gym.friction``), None = the model's (0.15); 0 turns friction off.
        wind: None (still air, the paper's indoor setting), an ``aecom_gym.Wind`` (mean wind,
            Dryden turbulence, gusts; drag on the UAV body and each arm segment,
            ``aecom_gym.envs.drag``) or its dict form.
        model_params: identified parameters (``aecom_gym.model_params``): a ``params.json``
            path (``python -m aecom_gym.hardware.identify``'s) or a dict ``{name: value}``;
            their scales multiply the model's values (after the three overrides above) and
            domain randomisation draws around the result; None: the MJCF's.
        slack_cost_weight, action_rate_cost_weight, hover_reward_weight, hover_tolerance: the
            shared reward terms' weights (``aecom_gym.tasks.rewards.SharedTerms``).
        reset_position_noise: m, half-width of the uniform start-position noise (0.02).
        reset_velocity_noise: m/s, half-width of the uniform start-velocity noise (0.05).
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        render_size: (height, width) of ``rgb_array`` frames in pixels.
        num_worlds: worlds simulated together (the vector env's; ``gym.make`` gives 1).
        num_threads: physics threads for several worlds (default: one a world, at most the
            CPUs this process may use: ``OMP_NUM_THREADS``, else its CPU affinity).
        episode_seconds: s, the episode's duration at any control rate: the env (and the
            native vector env) truncates after ``max_episode_steps = episode_seconds / dt``
            steps. Each ID registers its task's (10 s, aerial grasp 15 s); None (direct
            construction's default): no limit. The IDs register no
            ``TimeLimit``; ``gym.make(..., max_episode_steps=n)`` adds one, which can end
            episodes sooner, not later: for longer episodes pass this
            (``aecom_gym.envs.episode``).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    setpoint = _state_alias("setpoint", "(N, 3) m, the task's UAV set points (world).")
    setpoint_velocity = _state_alias("setpoint_velocity", "(N, 3) m/s, their velocities.")
    setpoint_offset = _state_alias("setpoint_offset", "(N, 3) m, arm+setpoint's offsets.")
    time_in_episode = _state_alias("time_in_episode", "(N,) s since each world's reset.")
    previous_action = _state_alias("previous_action", "(N, dim) the last actions.")
    slack_time = _state_alias("slack_time", "(N, 4) s each tendon spent slack.")
    slack_events = _state_alias("slack_events", "(N, 4) taut-to-slack transitions.")
    tip_mass = _state_alias("tip_mass", "(N,) kg, each world's payload this episode.", "plant")

    def __init__(
        self,
        task: Task,
        action_mode: str | None = None,
        control_rate_hz: float = 50.0,
        flight_rate_hz: float = 50.0,
        sensor_noise: bool | SensorNoise = True,
        domain_randomization: bool | DomainRandomization = True,
        tip_mass: float | tuple[float, float] = 0.0,
        tendon_stiffness: float | None = None,
        gimbal_stiffness: float | None = None,
        hole_friction: float | None = None,
        wind: Wind | dict | None = None,
        model_params: str | dict | None = None,
        slack_cost_weight: float = 0.5,
        action_rate_cost_weight: float = 0.05,
        hover_reward_weight: float = 0.2,
        hover_tolerance: float = 0.1,
        reset_position_noise: float = 0.02,
        reset_velocity_noise: float = 0.05,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        num_worlds: int = 1,
        num_threads: int | None = None,
        episode_seconds: float | None = None,
        **unknown: Any,
    ):
        if unknown:
            self._reject(unknown)
        self.config = SimConfig(
            flight_rate_hz=flight_rate_hz, sensor_noise=sensor_noise,
            domain_randomization=domain_randomization, tip_mass=tip_mass,
            tendon_stiffness=tendon_stiffness, gimbal_stiffness=gimbal_stiffness,
            hole_friction=hole_friction, wind=wind, model_params=model_params,
            reset_position_noise=reset_position_noise, reset_velocity_noise=reset_velocity_noise,
            render_mode=render_mode, render_size=render_size, num_worlds=num_worlds,
            num_threads=num_threads, episode_seconds=episode_seconds)
        action_mode = task.default_action_mode if action_mode is None else action_mode
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        self.task = task
        self.shared_terms = SharedTerms(
            number("slack_cost_weight", slack_cost_weight, ge=0),
            number("action_rate_cost_weight", action_rate_cost_weight, ge=0),
            number("hover_reward_weight", hover_reward_weight, ge=0),
            number("hover_tolerance", hover_tolerance, gt=0, unit="m"))
        self.plant = SimPlant(task, control_rate_hz, self.config)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.episode_seconds = (None if episode_seconds is None else
                                number("episode_seconds", episode_seconds, gt=0, unit="s"))
        self.max_episode_steps = episode_steps(self.episode_seconds, self.dt)
        self._build_interface(action_mode, self.num_worlds)
        self.render_mode = render_mode
        framebuffer = self.model.vis.global_
        self.render_size = frame_size("render_size", render_size,
                                      (framebuffer.offheight, framebuffer.offwidth))
        self._renderer = None
        self._needs_reset = "step() before the first reset(): call reset() first"
        self._elapsed_steps = 0
        self._viewer = None

    def _reject(self, unknown: dict) -> None:
        allowed = sorted({
            name for cls in type(self).__mro__ if issubclass(cls, AecomEnv)
            for name, par in inspect.signature(cls.__init__).parameters.items()
            if name not in ("self", "task") and par.kind is not par.VAR_KEYWORD})
        name = sorted(unknown)[0]
        raise TypeError(f"{type(self).__name__}.__init__() got an unexpected keyword argument "
                        f"{name!r}; allowed: {allowed}")

    def _build_interface(self, action_mode: str, n: int) -> None:
        p, task = self.robot.params, self.task
        self.has_gripper = task.has_gripper
        interface = task_interface(task, self.robot, action_mode)
        self.actions, self.observer = interface.actions, interface.observer
        self.action_space = interface.action_space
        self.observation_space = interface.observation_space
        self.obs_layout = self.observer.layout
        self._task_rngs: list[np.random.Generator | None] = [None] * n  # each world's task's
        task.bind(TaskContext(dt=self.dt, arm_length=p.arm_length,
                              T_U_Sb=self.observer.geometry.T_U_Sb, num_worlds=n))
        self.episode = EpisodeCore(task, interface, self.shared_terms, p.slack_threshold,
                                   self.dt, n, truth=True)

    # ----------------------------------------------------------------- gym API (one world)
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._one_world()
        self._use_generator(0, self.np_random)
        obs, info = self.reset_worlds(np.array([0]))
        self._needs_reset = None
        self._elapsed_steps = 0
        return obs[0], world_row(info, 0)

    def step(self, action):
        """Advance one control step.

        Out-of-range actions are clipped to [-1, 1]. A NaN/inf or wrongly shaped action raises
        ``ValueError``; a step before the first ``reset`` or after ``terminated`` raises
        ``gymnasium.error.ResetNeeded``. If the physics diverges, the step returns the last
        good observation, reward 0, ``terminated=True`` and ``info["diverged"] = True``.
        ``truncated`` after ``episode_seconds``.
        """
        self._one_world()
        if self._needs_reset:
            raise gym.error.ResetNeeded(self._needs_reset)
        a = self.begin_step(self.actions.validate(action)[None])
        for _ in range(self.plant.flight_ticks):
            self.control_tick(a)
            self.step_physics()
        obs, reward, terminated, info = self.end_step(a)
        self._elapsed_steps += 1
        limit = self.max_episode_steps
        truncated = limit is not None and self._elapsed_steps >= limit
        if terminated[0]:  # the robot crashed (or the task ended): nothing left to simulate
            self._needs_reset = ("step() after the episode terminated: call reset() to start "
                                 "a new one")
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), bool(terminated[0]), truncated, world_row(info, 0)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode to make()")
            return None
        data = self.physics.sync(0, self.data)
        markers = self.task.markers(self._view(None))
        if self.render_mode == "human":
            self._viewer = render.human(self.model, data, markers, self._viewer)
            return None
        if self._renderer is None:
            h, w = self.render_size
            self._renderer = mujoco.Renderer(self.model, height=h, width=w)
        return render.frame(self._renderer, data, markers)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self):
        if self.num_worlds > 1:
            raise TypeError("an env of several worlds holds a mujoco.batch and cannot be pickled")
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_viewer"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    @property
    def robot_model(self) -> Robot:
        """The model's ``Robot`` (ids, parameters, readers), under the name the hardware env
        gives the same object: what a controller may know of either plant."""
        return self.robot

    def true_arm_pose(self, world: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth tip pose relative to the arm base: (p (3,), R (3, 3)) of one world."""
        v = self._view(None)
        Rb = v.arm_base_rotation[world]
        return v.tip_in_base[world], Rb.T @ v.tip_rotation[world]


for _name in PLANT_ATTRIBUTES:
    setattr(AecomEnv, _name, _plant_attribute(_name))
