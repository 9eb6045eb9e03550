"""``SimPlant``: N worlds of the simulated robot, the MuJoCo side of every sim env.

A plant supplies readings and takes commands; it knows no task reward, no episode and no
Gymnasium. It owns:

* the model (one copy per world: domain randomisation edits each at its reset), the physics
  (single world or ``mujoco.batch``) with the capstan friction of the disk holes;
* the physics cadence: control step > flight-controller tick > physics step
  (``frame_skip = flight_ticks x substeps``), and what happens each tick: the servos slew
  toward their goals (after the bus delay), the built-in flight controller flies on motion
  capture and the body gyro, the wind's drag is held;
* the sensor model, the crash and divergence checks, and the plant's per-world state
  (``WorldState``: servos, bus delay, this episode's drawn robot, wind).

``AecomEnv`` composes a plant with a task's episode; the simulated robot of
``aecom_gym.hardware.sim`` drives one plant world with the goals its simulated servo bus
receives, so both run this one cadence.
"""

from __future__ import annotations

import mujoco
import numpy as np

from aecom_gym.control.flight import FlightParams, SlidingModeFlightController
from aecom_gym.control.kernels import FLIGHT_INPUTS, columns
from aecom_gym.envs import health
from aecom_gym.envs.config import (
    NO_RANDOMIZATION,
    NO_SENSOR_NOISE,
    DomainRandomization,
    SensorNoise,
    SimConfig,
    resolve,
)
from aecom_gym.envs.contact_gate import floor_gate
from aecom_gym.envs.drag import FIELDS as DRAG_FIELDS
from aecom_gym.envs.drag import WindField
from aecom_gym.envs.physics import BatchedWorlds, SingleWorld
from aecom_gym.envs.randomize import Randomizer
from aecom_gym.envs.sensing import SensorModel, TrueSignals
from aecom_gym.envs.sensing_kernels import FLIGHT_OUT
from aecom_gym.envs.servos import loop_saturation, push_goals, servo_tick
from aecom_gym.envs.state import WorldState
from aecom_gym.envs.threads import default_threads
from aecom_gym.envs.view import SceneIds, adjacent_columns
from aecom_gym.friction import COEFFICIENT, with_hole_friction
from aecom_gym.kernels import kernel
from aecom_gym.model import Robot, route_mujoco_warnings
from aecom_gym.model_params import apply_model_params, load_model_params, shift_servo_delay
from aecom_gym.tasks.base import Task
from aecom_gym.tasks.checks import integer, mass_or_range, number
from aecom_gym.tasks.observation import layout_of
from aecom_gym.tendons import rope_tensions
from aecom_gym.wind import Wind, wind_config

_FLIGHT = columns(FLIGHT_INPUTS)
# the sensor model writes its flight readings into the controller's inputs: the same columns
assert list(FLIGHT_OUT.values()) == [_FLIGHT[k] for k in ("position", "velocity", "quaternion",
                                                           "angular_velocity")]
# the references follow the readings, position, velocity, then acceleration and yaw (held 0)
_REFERENCES = _FLIGHT["position_ref"].start
assert [_FLIGHT[k] for k in ("position_ref", "velocity_ref", "acceleration_ref", "yaw_ref")] \
    == [slice(_REFERENCES + a, _REFERENCES + b) for a, b in ((0, 3), (3, 6), (6, 9), (9, 10))]
#: the sensors the sensor model reads, by name (gathered with one index per step)
SIGNAL_SENSORS = ("imu_tip_quat", "imu_body_quat", "imu_body_gyro", "imu_tip_accel")
TILT_LIMIT = np.deg2rad(60.0)  # rad: past this the UAV is lost
_COS_TILT_LIMIT = float(np.cos(TILT_LIMIT))
GROUND_CLEARANCE = 0.1  # m: UAV body below this height has crashed
MAX_SETPOINT_DISTANCE = 3.0  # m: further than this from the set point is a fly-away


class SimPlant:
    """N worlds of the simulated robot (module docstring).

    Args:
        task: the task whose scene the model holds (``Task.build_model``, ``Task.place``).
        control_rate_hz: the control rate (Hz); one control step is ``frame_skip`` physics
            steps.
        config: the sim settings (``SimConfig``; each field is the ``AecomEnv`` kwarg of the
            same name). ``render_mode``, ``render_size`` and ``episode_seconds`` are the env's.
    """

    def __init__(self, task: Task, control_rate_hz: float = 50.0,
                 config: SimConfig = SimConfig()):  # noqa: B008 - frozen, so sharing is safe
        c = config
        self.num_worlds = n = integer("num_worlds", c.num_worlds, ge=1)
        self._all_worlds = np.arange(n)
        self._all_worlds.flags.writeable = False
        num_threads = (default_threads(n) if c.num_threads is None
                       else integer("num_threads", c.num_threads, ge=1))
        route_mujoco_warnings()
        self.noise = resolve(c.sensor_noise, SensorNoise, NO_SENSOR_NOISE, "sensor_noise")
        self.randomization = resolve(c.domain_randomization, DomainRandomization,
                                     NO_RANDOMIZATION, "domain_randomization")
        self.model_params = load_model_params(c.model_params)
        self.randomization = shift_servo_delay(self.randomization, self.model_params)
        self.reset_noise = (
            number("reset_position_noise", c.reset_position_noise, ge=0, unit="m"),
            number("reset_velocity_noise", c.reset_velocity_noise, ge=0, unit="m/s"))
        self.scene_task = task
        self._build_models(n, num_threads, mass_or_range("tip_mass", c.tip_mass), c)
        self._build_timing(control_rate_hz, c.flight_rate_hz)
        self._build_wind(wind_config(c.wind))
        self._build_controllers(n)

    # ----------------------------------------------------------------- construction
    def _build_models(self, n: int, num_threads: int, tip_mass, c: SimConfig) -> None:
        self.models = [self.scene_task.build_model() for _ in range(n)]
        self.model = self.models[0]
        self.robot = Robot(self.model)
        ids = self.robot.ids
        k = (None if c.tendon_stiffness is None
             else number("tendon_stiffness", c.tendon_stiffness, gt=0, unit="N/m"))
        gimbal = (None if c.gimbal_stiffness is None
                  else number("gimbal_stiffness", c.gimbal_stiffness, gt=0, unit="N m/rad"))
        mu = None if c.hole_friction is None else number("hole_friction", c.hole_friction, ge=0)
        for m in self.models:
            if k is not None:  # the four ropes, not the finger linkage or the springless
                m.tendon_stiffness[ids.tendons] = k  # hole-friction tendons
            if gimbal is not None:
                qpos_to_jnt = {int(m.jnt_qposadr[j]): j for j in range(m.njnt)}
                for adr in ids.gimbal_qpos:
                    m.jnt_stiffness[qpos_to_jnt[int(adr)]] = gimbal
            if mu is not None:
                m.numeric(COEFFICIENT).data[0] = mu
            apply_model_params(m, self.model_params)
        self.datas = [mujoco.MjData(m) for m in self.models]
        self.data = self.datas[0]
        self.physics = with_hole_friction(SingleWorld(self.model, self.data) if n == 1
                                          else BatchedWorlds(self.models, num_threads),
                                          self.models)
        self.randomizer = Randomizer(self.model, ids, self.randomization, tip_mass)
        self.scene = SceneIds(self.model, ids)
        self._hover_key = self.model.key("hover").id
        s = ids.sensor
        self._sensor_cols = np.concatenate([np.arange(s[k].start, s[k].stop)
                                            for k in SIGNAL_SENSORS])
        self._sensor_layout = layout_of(tuple((k, s[k].stop - s[k].start)
                                              for k in SIGNAL_SENSORS))
        position = ids.root_position
        self._position_cols = np.r_[position.start:position.stop, ids.spool_qpos]  # UAV, spools
        self._bind_signals()

    def _build_timing(self, control_rate_hz: float, flight_rate_hz: float) -> None:
        # physics timestep < flight-controller tick < control step
        ids, p = self.robot.ids, self.robot.params
        control_rate_hz = number("control_rate_hz", control_rate_hz, gt=0, unit="Hz")
        flight_rate_hz = number("flight_rate_hz", flight_rate_hz, gt=0, unit="Hz")
        self.timestep = float(self.model.opt.timestep)
        self.frame_skip = _ratio(1.0 / control_rate_hz, self.timestep,
                                 "control_rate_hz: the control period", "timestep")
        self.flight_ticks = _ratio(flight_rate_hz, control_rate_hz, "flight_rate_hz",
                                   "control rate")
        if self.frame_skip % self.flight_ticks:
            raise ValueError("flight_rate_hz must divide the physics rate into whole steps")
        self.substeps = self.frame_skip // self.flight_ticks
        self.dt = self.frame_skip * self.timestep
        # collision detection is skipped where the robot cannot reach the floor this tick
        self.floor_gate = None if ids.root_qpos is None else floor_gate(
            self.model, ids.uav_body, self.substeps * self.timestep,
            uav_mass=float(self.model.body_mass[ids.uav_body])
            * self.randomization.mass_scale[0],
            max_thrust=p.max_rotor_thrust, tension_limit=p.structural_load_limit,
            n_tendons=len(ids.tendons))

    def _build_wind(self, wind: Wind | None) -> None:
        speeds = self.randomization.wind_speed
        if wind is None and speeds is not None:  # a randomised speed blows the default wind
            wind = Wind()
        self.wind_config, self.wind = wind, None
        if wind is not None:
            self.wind = WindField(wind, speeds, self.substeps * self.timestep, self.model)
            for name in DRAG_FIELDS:  # bound before the first reset fills them
                self.physics.field(name)

    def _build_controllers(self, n: int) -> None:
        p = self.robot.params
        # the flight controller knows the nominal robot, not the randomised one
        self.flight = SlidingModeFlightController(FlightParams.from_model(self.model))
        self.flight.reset(np.full(n, self.flight.initial_mass))
        self.sensors = SensorModel(self.noise, self.dt, p.spool_radius, p.steps_per_rev, n,
                                   flight_ticks=self.flight_ticks,
                                   gravity=-float(self.model.opt.gravity[2]),
                                   hover_thrust=self.robot.hover_thrust())
        self._rngs = self.sensors.rngs  # per world: the plant's generator (noise included)
        self._wind_rngs: list[np.random.Generator | None] = [None] * n  # and the wind's
        self._max_delay = int(self.randomization.servo_delay_steps[1])
        self._no_delay = np.zeros(n, dtype=np.int64)
        # m per flight tick at the servos' speed limit (the model's)
        self._servo_step = np.full((n, 4), p.servo_max_speed * p.spool_radius
                                   * self.substeps * self.timestep)
        self._servo_saturation = loop_saturation(self.model, self.robot.ids.servo_actuators[0])
        self._rotor_cols = adjacent_columns(self.robot.ids.rotor_actuators)  # of ctrl
        self._tick = 0
        self.state = WorldState.zeros(n, delay_slots=self._max_delay + 1)

    # ----------------------------------------------------------------- reset
    def draw_world(self, w: int, rng: np.random.Generator) -> np.ndarray | None:
        """Start resetting world ``w`` from its plant generator ``rng``: draw its robot, put
        it at the hover keyframe with the start noise. Returns the UAV's start position (3,)
        m (None on a bench mount); ``place_world`` and ``start_world`` follow."""
        m, d, ids, st = self.models[w], self.datas[w], self.robot.ids, self.state
        st.servo_delay[w], st.tip_mass[w] = self.randomizer.draw(m, rng)
        st.servo_lash[w], st.servo_dead_zone[w] = self.randomizer.draw_servos(rng)
        st.tendon_k[w] = m.tendon_stiffness[ids.tendons]
        mujoco.mj_resetDataKeyframe(m, d, self._hover_key)
        if ids.root_qpos is None:
            return None
        position_noise, velocity_noise = self.reset_noise
        d.qpos[ids.root_position] += rng.uniform(-position_noise, position_noise, 3)
        d.qvel[ids.root_velocity] = rng.uniform(-velocity_noise, velocity_noise, 3)
        return d.qpos[ids.root_position]

    def place_world(self, w: int, time: np.ndarray) -> None:
        """World ``w``'s wind (its episode's draw; ``time`` (N,) s in each world's episode)
        and the task's scene where its reset drew it."""
        if self.wind is not None:
            self.wind.reset(w, self.state, time, self._wind_rngs[w])
        self.scene_task.place(w, self.models[w], self.datas[w])

    def start_world(self, w: int, rng: np.random.Generator) -> None:
        """Finish resetting world ``w``: kinematics, the flight controller, the servos holding
        the keyframe's goals, the sensors' turn-on errors (from ``rng``)."""
        m, d, ids, st = self.models[w], self.datas[w], self.robot.ids, self.state
        mujoco.mj_forward(m, d)
        self.flight.reset(worlds=[w])
        st.servo_goal[w] = d.ctrl[ids.servo_actuators]
        st.servo_queue[w] = st.servo_goal[w]
        st.servo_play[w] = 0.0  # the keyframe's pretension holds each spool on its winding flank
        self.sensors.turn_on(w, rng)

    def load_worlds(self, worlds: np.ndarray) -> None:
        """Hand the reset worlds' data to the physics and note their MuJoCo warnings."""
        ph = self.physics
        ph.set_models(self.models)
        for w in worlds:
            ph.load(int(w), self.datas[w])
            self.state.warnings0[w] = ph.warning_counts()[w]

    # ----------------------------------------------------------------- commands
    def use_generators(self, w: int, rng: np.random.Generator,
                       wind_rng: np.random.Generator) -> None:
        """World ``w``'s plant generator (randomisation, start state, sensor noise) and its
        wind's."""
        self._rngs[w], self._wind_rngs[w] = rng, wind_rng

    def generators(self, w: int) -> tuple:
        """World ``w``'s (plant generator, wind generator); None before the first seeding."""
        return self._rngs[w], self._wind_rngs[w]

    def begin_control_step(self) -> None:
        """A control step starts: its flight-controller ticks count from here (the wind's
        clock within the step)."""
        self._tick = 0

    def queue_servo_goals(self, goals: np.ndarray) -> None:
        """This control step's servo goals (N, 4) m of take-up onto the simulated bus: each
        world's servos receive them after its bus delay."""
        push_goals(self.state.servo_queue, goals)
        self.begin_control_step()

    def set_gripper(self, opening: np.ndarray) -> None:
        """The finger opening (N,) m the gripper servo holds."""
        self.physics.ctrl[:, self.robot.ids.gripper_actuator] = opening

    def control_tick(self, setpoint: np.ndarray, reference_velocity: np.ndarray,
                     thrusts: np.ndarray | None = None,
                     body_rates: tuple[np.ndarray, np.ndarray] | None = None,
                     servo_goals: np.ndarray | None = None,
                     servo_speed: np.ndarray | None = None,
                     passive: np.ndarray | None = None) -> None:
        """One flight-controller tick: the servos slew toward their goals and run their
        position loops (``aecom_gym.envs.servos``: dead zone, gear play), the rotors get their
        thrusts, for the next ``substeps`` physics steps.

        Args:
            setpoint, reference_velocity: (N, 3) m, m/s: where the flight controller holds
                the UAV.
            thrusts: (N, 4) N, rotor thrusts that bypass the flight controller (``rotors``).
            body_rates: (collective N (N,), rate command rad/s (N, 3)) for the rate loop
                alone (``ctbr``).
            servo_goals: (N, 4) m, goals that replace the delayed queue (a simulated bus's).
            servo_speed: (N, 4) m/s, the servos' speed limits (default: the model's).
            passive: (N, 4) bool, servos with torque off: their controller is off, so the
                goal they slew from follows the spool.
        """
        st, ids = self.state, self.robot.ids
        if passive is not None:
            st.servo_goal[:] = np.where(passive, self.physics.qpos[:, ids.spool_qpos],
                                        st.servo_goal)
        tick = self.substeps * self.timestep
        ph = self.physics
        ctrl = ph.ctrl
        max_step = self._servo_step if servo_speed is None else servo_speed * tick
        loop = (ph.qpos, ids.spool_qpos, ph.ten_length, ids.tendons,
                self.robot.params.rest_length, st.servo_play, st.servo_lash,
                st.servo_dead_zone, self._servo_saturation)
        if servo_goals is None:  # each world's command from its own bus delay ago
            servo_tick(st.servo_goal, st.servo_queue, self._max_delay, st.servo_delay,
                       max_step, ctrl, ids.servo_actuators, *loop)
        else:
            servo_tick(st.servo_goal, servo_goals[:, None], 0, self._no_delay, max_step, ctrl,
                       ids.servo_actuators, *loop)
        ctrl[:, self._rotor_cols] = self._rotor_command(setpoint, reference_velocity, thrusts,
                                                        body_rates, tick)
        self._tick += 1

    def step_physics(self, time: np.ndarray, worlds: np.ndarray | None = None) -> None:
        """``substeps`` physics steps of the listed worlds (default: all); ``time`` (N,) s in
        each world's episode at the control step's start (the wind's clock)."""
        ph, gate, ids = self.physics, self.floor_gate, self.robot.ids
        if self.wind is not None:  # this tick's drag, held over its substeps
            self.wind.blow(ph, self.state, time, self._wind_rngs, self._tick - 1)
        height, climb = ids.root_position.start + 2, ids.root_velocity.start + 2
        clear = None if gate is None else gate.clear(ph.qpos[:, height], ph.qvel[:, climb])
        ph.step(self._all_worlds if worlds is None else worlds, self.substeps, clear)

    def _rotor_command(self, setpoint, reference_velocity, thrusts, body_rates, tick):
        if thrusts is not None:
            return thrusts
        ph, ids, flight = self.physics, self.robot.ids, self.flight
        # the flight stack flies on what the robot measures: motion capture and the body gyro,
        # which the sensor model writes into the controller's inputs (FLIGHT_INPUTS starts
        # with FLIGHT_OUT's columns)
        buf = None if body_rates is not None else flight.input_buffer(self.num_worlds)
        _, _, _, rates = self.sensors.flight_inputs(
            ph.qpos[:, ids.root_position], ph.qvel[:, ids.root_velocity],
            ph.qpos[:, ids.root_quat], ph.qvel[:, ids.root_rates], self._tick, out=buf)
        if body_rates is not None:
            return flight.rates_to_thrusts(*body_rates, rates)
        _references(buf, _REFERENCES, setpoint, reference_velocity)
        return flight.tick_filled(tick)

    # ----------------------------------------------------------------- readings
    def tensions(self) -> np.ndarray:
        """(N, 4) rope tensions: the force MuJoCo applies (as ``Robot.tensions``)."""
        out = np.empty((self.num_worlds, 4))
        rope_tensions(self.physics.ten_length, self.robot.ids.tendons,
                      self.robot.params.rest_length, self.state.tendon_k, out)
        return out

    def uav_position(self) -> np.ndarray | None:
        """(N, 3) m, the UAV positions (ground truth); None on the bench mount."""
        ids = self.robot.ids
        return None if ids.root_qpos is None else self.physics.qpos[:, ids.root_position]

    def true_signals(self, tension: np.ndarray, sanitize: bool = False) -> TrueSignals:
        """What the sensors measure, exact, with the load cells' ``tension`` (N, 4) N.

        Its arrays are the plant's own buffers and views of the physics, rewritten by the next
        call and by the next physics step: copy what outlives the control step. With
        ``sanitize`` (some world diverged) the gathered ones are fresh copies, their numbers
        finite."""
        ph, ids, sig = self.physics, self.robot.ids, self._signals
        _gather(ph.sensordata, self._sensor_cols, ph.qpos, self._position_cols, ph.ctrl,
                ids.rotor_actuators, self._signal_blocks[0], self._signal_blocks[1],
                sig.rotor_thrust)
        sig.tension = tension
        if not sanitize:
            return sig
        # a diverged world: keep its numbers finite (its outputs are discarded)
        sensors, position, velocity = (np.nan_to_num(x, posinf=0, neginf=0)
                                       for x in (*self._signal_blocks, sig.uav_velocity))
        for name in ("imu_tip_quat", "imu_body_quat"):  # zero quaternions: the identity
            q = self._sensor_layout[name]
            sensors[:, q.start] += ~np.abs(sensors[:, q]).any(axis=1)
        return self._signals_of(sensors, position, velocity, sig.rotor_thrust.copy(), tension)

    def _bind_signals(self) -> None:
        """``true_signals``' buffers, filled by one gather kernel per call (C-ordered, so the
        kernels that read them take one path, whatever N), and their ``TrueSignals``."""
        n, ids = self.num_worlds, self.robot.ids
        self._signal_blocks = (np.empty((n, len(self._sensor_cols))),
                               np.empty((n, len(self._position_cols))))  # [UAV position, spools]
        self._signals = self._signals_of(*self._signal_blocks,
                                         self.physics.qvel[:, ids.root_velocity],
                                         np.empty((n, len(ids.rotor_actuators))),
                                         np.zeros((n, 4)))

    def _signals_of(self, sensors, position, velocity, thrust, tension) -> TrueSignals:
        layout = self._sensor_layout
        return TrueSignals(
            tip_quat=sensors[:, layout["imu_tip_quat"]],
            body_quat=sensors[:, layout["imu_body_quat"]],
            body_gyro=sensors[:, layout["imu_body_gyro"]],
            tip_accel=sensors[:, layout["imu_tip_accel"]],
            uav_position=position[:, 0:3], uav_velocity=velocity, spool=position[:, 3:7],
            tension=tension, imu_position=self.physics.site_xpos[:, self.robot.ids.imu_tip_site],
            # the rotors' commanded thrusts: their speeds (the 40 ms motor lag aside)
            rotor_thrust=thrust)

    def diverged(self) -> tuple[np.ndarray, bool]:
        """(N,) whether each world's physics diverged since its reset, and whether any did."""
        # MuJoCo flags NaN/huge qpos, qvel and qacc itself (and then silently resets the
        # state): any new warning since reset means the physics is no longer trustworthy. The
        # velocity bound and the joint ranges catch blow-ups that are still finite (NaN
        # compares False too).
        ph, scene = self.physics, self.scene
        out = np.empty(self.num_worlds, dtype=bool)
        count = health.runaway(ph.qpos, ph.qvel, scene.limited_qpos, scene.limited_lo,
                               scene.limited_hi, ph.warnings, self.state.warnings0, out)
        return out, count > 0

    def crashed(self, tension: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
        """(N,) a tendon above the structural limit, or the UAV below the ground clearance,
        tilted past 60 deg or further than 3 m from its ``setpoint`` (N, 3) m."""
        ids, ph = self.robot.ids, self.physics
        root = -1 if ids.root_qpos is None else ids.root_position.start
        out = np.empty(self.num_worlds, dtype=bool)
        health.crashed(tension, self.robot.params.structural_load_limit, ph.qpos, root,
                       ph.xmat[:, ids.uav_body, 8], setpoint, GROUND_CLEARANCE,
                       _COS_TILT_LIMIT, MAX_SETPOINT_DISTANCE, out)
        return out

    def __getstate__(self):
        if self.num_worlds > 1:
            raise TypeError("a plant of several worlds holds a mujoco.batch and cannot be "
                            "pickled")
        return self.__dict__.copy()

    def __setstate__(self, state):
        self.__dict__.update(state)
        # views of the unpickled MjData
        self.physics = with_hole_friction(SingleWorld(self.model, self.data), self.models)
        self._bind_signals()

    # ----------------------------------------------------------------- per-world state
    def plant_states(self) -> dict:
        """The plant's per-world state dataclasses, by owner."""
        return {"plant": self.state,
                **{f"sensors.{k}": s for k, s in self.sensors.states().items()}}

    def save_plant(self, worlds: np.ndarray) -> dict:
        """The listed worlds' plant state beyond ``plant_states``: the flight controller's
        mass estimate, the controls, the wind's applied forces."""
        return {
            "mass": np.atleast_1d(self.flight.mass_estimate)[worlds].copy(),
            "ctrl": self.physics.ctrl[worlds].copy(),
            "xfrc": (None if self.wind is None
                     else self.physics.field("xfrc_applied")[worlds].copy()),
        }

    def restore_plant(self, worlds: np.ndarray, saved: dict) -> None:
        mass = np.atleast_1d(self.flight.mass_estimate).copy()
        mass[worlds] = saved["mass"]
        self.flight.reset(mass, worlds=worlds)
        self.physics.ctrl[worlds] = saved["ctrl"]
        if saved["xfrc"] is not None:
            self.physics.field("xfrc_applied")[worlds] = saved["xfrc"]


@kernel
def _gather(sensordata, sensor_cols, qpos, position_cols, ctrl, rotor_cols, sensors, position,
            thrust):
    """Each world's ``sensordata``, ``qpos`` and ``ctrl`` at the listed columns into
    ``sensors``, ``position`` and ``thrust`` (N, k each)."""
    for n in range(sensors.shape[0]):
        for c in range(sensor_cols.shape[0]):
            sensors[n, c] = sensordata[n, sensor_cols[c]]
        for c in range(position_cols.shape[0]):
            position[n, c] = qpos[n, position_cols[c]]
        for c in range(rotor_cols.shape[0]):
            thrust[n, c] = ctrl[n, rotor_cols[c]]


def _ratio(a: float, b: float, name_a: str, name_b: str) -> int:
    n = int(round(a / b))
    if n < 1 or abs(n * b - a) > 1e-9 * max(a, 1.0):
        raise ValueError(f"{name_a} ({a}) must be a whole multiple of the {name_b} ({b})")
    return n


@kernel
def _references(buf, start, setpoint, velocity):
    """The flight controller's references into ``buf`` (N, >= start + 10) from column
    ``start``: the ``setpoint`` (N, 3) m, the reference ``velocity`` (N, 3) m/s, then zero
    acceleration and yaw."""
    for n in range(buf.shape[0]):
        for i in range(3):
            buf[n, start + i] = setpoint[n, i]
            buf[n, start + 3 + i] = velocity[n, i]
        for i in range(6, 10):
            buf[n, start + i] = 0.0
