"""The sensor model of the AeCoM envs (``SensorModel``), on a leading axis of worlds: what a
policy and the built-in flight controller read, from the true signals, by channel name.

The per-step computation is two kernels (``aecom_gym.envs.sensing_kernels``: ``read_worlds``
per control step, ``flight_worlds`` per flight tick) that run every world's row through the
same scalar code, so a world's readings do not depend on how many worlds are computed with it.
This module owns the state, the generators and the magnitudes, and re-exports the channel
layouts the kernels index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aecom_gym.envs import imu, vibration
from aecom_gym.envs.config import REFERENCE_DT, SensorNoise
from aecom_gym.envs.sensing_kernels import (
    ADDITIVE,
    ATTITUDES,
    FLIGHT,
    FLIGHT_CHANNELS,
    FLIGHT_DIM,
    FLIGHT_OUT,
    FLIGHT_OUT_DIM,
    FRAME_ERROR,
    MOCAP,
    MOCAP_DIM,
    NOISE,
    NOISE_CHANNELS,
    NOISE_DIM,
    PARAMS,
    READING,
    READING_DIM,
    TENSION,
    flight_worlds,
    mocap_samples,
    read_worlds,
)
from aecom_gym.kernels.quat import small_rotation
from aecom_gym.tasks.observation import Readings
from aecom_gym.tasks.state import WorldBatch, per_world

__all__ = [
    "ADDITIVE", "ATTITUDES", "FLIGHT", "FLIGHT_CHANNELS", "FLIGHT_DIM", "MOCAP", "MOCAP_DIM",
    "NOISE", "NOISE_CHANNELS", "NOISE_DIM", "READING", "READING_DIM", "SensorModel",
    "SensorState", "TrueSignals", "flight_scale", "noise_scale",
]  # fmt: skip

TENSION_DIM, FRAME_ERROR_DIM = TENSION["offset"].stop, FRAME_ERROR["offset"].stop
_QUAT, _OFFSET = FRAME_ERROR["quat"], FRAME_ERROR["offset"]
#: standard normals per world at power-up beyond the IMUs': tension offsets, the
#: motion-capture calibration (rotation, offset), the arm mount's error (rotation, offset)
EXTRA_DRAWS = 4 + 6 + 6
# the columns of flight_worlds' outputs
_F_POS, _F_VEL, _F_QUAT, _F_RATES = (FLIGHT_OUT[k] for k in ("position", "velocity", "quat",
                                                             "rates"))


def mean_std(std: float, dt: float) -> float:
    """The white-noise std of a mean over ``dt`` s, from ``std`` at ``REFERENCE_DT``: a density
    ``D`` gives ``D / sqrt(2 dt)``, so ``std sqrt(REFERENCE_DT / dt)``."""
    return std * math.sqrt(REFERENCE_DT / dt)


def noise_scale(n: SensorNoise, dt: float) -> np.ndarray:
    """(NOISE_DIM,) standard deviations of the channels, in ``NOISE_CHANNELS`` order, for a
    control step of ``dt`` s."""
    root_dt = math.sqrt(dt)
    std = {
        "uav_position": n.uav_position_std, "uav_velocity": n.uav_velocity_std,
        "uav_rates": mean_std(n.imu_gyro_std, dt), "tensions": n.tension_std,
        "imu_gyro": mean_std(n.imu_gyro_std, dt), "imu_accel": mean_std(n.imu_accel_std, dt),
        "imu_attitude": n.imu_attitude_std, "uav_attitude": n.uav_attitude_std,
        "gyro_bias_walk": n.imu_gyro_bias_walk * root_dt,
        "accel_bias_walk": n.imu_accel_bias_walk * root_dt,
        "body_gyro_bias_walk": n.imu_gyro_bias_walk * root_dt,
        "tension_walk": n.tension_drift_walk * root_dt,
    }  # fmt: skip
    return np.concatenate([np.full(size, std[name]) for name, size in NOISE_CHANNELS])


def flight_scale(n: SensorNoise, tick_dt: float = REFERENCE_DT) -> np.ndarray:
    """(FLIGHT_DIM,) standard deviations of one flight tick's channels, the tick ``tick_dt``
    s long: the body gyro's mean over the tick."""
    std = {"position": n.uav_position_std, "velocity": n.uav_velocity_std,
           "attitude": n.uav_attitude_std, "rates": mean_std(n.imu_gyro_std, tick_dt)}
    return np.concatenate([np.full(size, std[name]) for name, size in FLIGHT_CHANNELS])


@dataclass
class TrueSignals:
    """What the sensors measure, exact, for N worlds (leading axis), from the plant.

    ``tip_quat`` / ``body_quat`` are (N, 4) attitudes in the world; ``body_gyro`` (N, 3) rad/s
    body frame; ``tip_accel`` (N, 3) m/s^2 IMU frame; ``spool`` (N, 4) spool take-up (m);
    ``tension`` (N, 4) N; ``uav_position`` / ``uav_velocity`` (N, 3) world; ``imu_position``
    (N, 3) the tip IMU's position (world), from which its mean acceleration over a step comes;
    ``rotor_thrust`` (N, 4) N, the rotors' thrusts, from which their speeds and the vibration
    come.
    """

    tip_quat: np.ndarray
    body_quat: np.ndarray
    body_gyro: np.ndarray
    tip_accel: np.ndarray
    uav_position: np.ndarray
    uav_velocity: np.ndarray
    spool: np.ndarray
    tension: np.ndarray
    imu_position: np.ndarray
    rotor_thrust: np.ndarray


@dataclass
class SensorState(WorldBatch):
    """The sensors' per-world memory beyond the two IMUs'."""

    prev_tip_quat: np.ndarray = per_world(4)  # the tip gyro's previous attitude
    imu_positions: np.ndarray = per_world(2, 3)  # the tip IMU's last two positions (world)
    flight_noise: np.ndarray = per_world("flight_draws")  # this step's flight-tick draws
    mocap: np.ndarray = per_world("latency_slots", MOCAP_DIM)  # MOCAP samples in flight
    obs_mocap: np.ndarray = per_world("obs_slots", MOCAP_DIM)  # the observation's, per step
    tension: np.ndarray = per_world(TENSION_DIM)  # the load cells' lagged reading, offset
    calibration: np.ndarray = per_world(FRAME_ERROR_DIM)  # motion capture's marker-to-body
    shaft: np.ndarray = per_world(4)  # rad, the rotors' shaft angles
    vibration_phase: np.ndarray = per_world(vibration.PHASES)  # rad, drawn at power-up
    mount_error: np.ndarray = per_world(FRAME_ERROR_DIM)  # the believed arm mount's error


class SensorModel:
    """The robot's sensors: what a policy and the flight controller read, with their errors.

    Owns the magnitudes (``SensorNoise``), the per-world generators, the two MPU9250s' errors
    and filters (``tip``, ``body``: ``aecom_gym.envs.imu``) and the other sensors' memory
    (``state``). Per control step (``read``), every world draws one standard normal per
    channel, ``NOISE_CHANNELS`` then ``FLIGHT_CHANNELS`` for each flight tick:

    ============= ========================================= ===================================
    reading       from                                      errors
    ============= ========================================= ===================================
    uav_position  motion capture (m)                        latency, marker calibration, white
    uav_velocity  its velocity (m/s)                        latency, white
    uav_quat      motion capture attitude                   latency, marker calibration, white
    uav_rates     body IMU gyro (rad/s)                     MPU9250 raw: gain, bias, white
    tensions      load cells (N)                            lag, offset that walks, white,
                                                            clipped at 0
    servo_angles  encoders                                  4096 steps/rev quantisation
    imu_gyro      tip gyro, mean over the step (DLPF)       MPU9250 raw: gain, bias, white
    imu_accel     tip accelerometer (m/s^2), mean over the  MPU9250 raw: gain, bias, white,
                  last two steps (DLPF)                     rotor vibration (``vibration``)
    imu_quat      the Mahony filter on the tip's raw gyro   the filter's (persistent, grows
                  and accelerometer (or the exact sensor    under acceleration; heading from
                  frame when ``imu_fusion`` is off)         the power-up alignment), then a
                                                            small white rotation
    ============= ========================================= ===================================

    The readings also carry the per-episode error of the arm mount the estimators believe
    (``Readings.mount_error_quat``, ``mount_error_offset``). The built-in flight controller
    (``flight_inputs``) flies on the motion-capture pose and velocity ``mocap_latency_steps``
    flight ticks old, with their noise, and on the body gyro. The observation's motion
    capture is as old (interpolated between control steps where the latency is not a whole
    number of them) and carries the marker calibration's error, which the flight
    controller's does not. ``NO_SENSOR_NOISE`` gives exact readings (the filter off, no
    latency).

    ``read`` and ``flight_inputs`` are one kernel call each over every world
    (``sensing_kernels.read_worlds``, ``flight_worlds``), their results views of one fresh
    array; ``start`` settles the tip filter with ``imu.settle``.

    Args:
        noise: the magnitudes.
        dt: control period (s): the gyro's averaging window and the walks' step.
        spool_radius: m.
        steps_per_rev: encoder steps per turn.
        num_worlds: N.
        flight_ticks: flight-controller ticks per control step.
        gravity: m/s^2, the model's.
        hover_thrust: N per rotor at which ``imu_vibration_accel`` holds (the vibration
            scales with thrust); 0: that amplitude at any thrust.
    """

    def __init__(self, noise: SensorNoise, dt: float, spool_radius: float, steps_per_rev: int,
                 num_worlds: int, flight_ticks: int = 1, gravity: float = 9.81,
                 hover_thrust: float = 0.0):
        self.noise = noise
        self.dt = float(dt)
        self._gravity = float(gravity)  # m/s^2: the specific force of rest is (0, 0, g) world
        self.scale = noise_scale(noise, dt)
        self.flight_scale = flight_scale(noise, self.dt / flight_ticks)
        latency = int(noise.mocap_latency_steps)
        lag = latency / flight_ticks  # control steps
        self.state = SensorState.zeros(num_worlds, flight_draws=flight_ticks * FLIGHT_DIM,
                                       latency_slots=latency + 1,
                                       obs_slots=int(math.floor(lag)) + 2)
        self.tip, self.body = imu.ImuState.zeros(num_worlds), imu.ImuState.zeros(num_worlds)
        self.rngs: list[np.random.Generator | None] = [None] * num_worlds
        self._flight_ticks = int(flight_ticks)
        tau = float(noise.tension_time_constant)
        p = {"dt": self.dt, "gravity": self._gravity, "spool_to_angle": 1.0 / spool_radius,
             "steps_per_rad": steps_per_rev / (2 * np.pi),
             "quantise": float(bool(noise.servo_quantisation)),
             "fusion": float(bool(noise.imu_fusion)), "kp": float(noise.fusion_kp),
             "ki": float(noise.fusion_ki), "gate": float(noise.fusion_accel_gate),
             "mocap_lag": lag, "tension_alpha": 1.0 - math.exp(-self.dt / tau) if tau else 1.0,
             "vibration": vibration.component_amplitude(noise.imu_vibration_accel),
             "hover_thrust": float(hover_thrust),
             "samples": float(vibration.samples_per_step(self.dt))}
        assert p.keys() == set(PARAMS), sorted(p.keys() ^ set(PARAMS))  # the kernel's row
        self._params = np.array([p[name] for name in PARAMS])
        self._draw = np.zeros((num_worlds, NOISE_DIM + flight_ticks * FLIGHT_DIM))

    def states(self) -> dict[str, WorldBatch]:
        """Every per-world state of the sensors, by name (for save / restore)."""
        return {"sensors": self.state, "tip_imu": self.tip, "body_imu": self.body}

    def turn_on(self, w: int, rng: np.random.Generator) -> None:
        """World ``w``'s power-up: both IMUs' turn-on errors, the load cells' offsets, the
        motion-capture calibration, the arm mount's error and the rotors' vibration phases,
        drawn from ``rng``."""
        n, st = self.noise, self.state
        z = rng.standard_normal(2 * imu.TURN_ON_DRAWS + EXTRA_DRAWS)
        imu.draw_errors(self.tip, w, z[: imu.TURN_ON_DRAWS], n)
        imu.draw_errors(self.body, w, z[imu.TURN_ON_DRAWS: 2 * imu.TURN_ON_DRAWS], n)
        self.body.heading[w] = 0.0  # the body IMU runs no filter
        e = z[2 * imu.TURN_ON_DRAWS:]
        st.tension[w, TENSION["offset"]] = n.tension_offset_std * e[0:4]
        small_rotation(*(n.mocap_attitude_calibration_std * e[4:7]), st.calibration[w, _QUAT])
        st.calibration[w, _OFFSET] = n.mocap_position_calibration_std * e[7:10]
        small_rotation(*(n.arm_mount_attitude_std * e[10:13]), st.mount_error[w, _QUAT])
        st.mount_error[w, _OFFSET] = n.arm_mount_position_std * e[13:16]
        phases = rng.uniform(0.0, 2.0 * np.pi, vibration.PHASES + 4)
        st.vibration_phase[w] = phases[: vibration.PHASES]
        st.shaft[w] = phases[vibration.PHASES:]

    def start(self, worlds: np.ndarray, s: TrueSignals) -> None:
        """The robot at rest before the first reading of ``worlds`` (indices or a mask): the
        gyro's previous attitude is now, the tip filter has settled, the load cells read
        the tension now and the motion-capture links are full."""
        worlds = np.atleast_1d(np.arange(len(self._draw))[worlds])
        st = self.state
        st.prev_tip_quat[worlds] = s.tip_quat[worlds]
        st.imu_positions[worlds] = s.imu_position[worlds, None, :]
        # at rest the specific force is gravity's reaction alone (MuJoCo's accelerometer at a
        # reset also sees the keyframe's first, unbalanced instant)
        imu.settle(self.tip, worlds, s.tip_quat, self._gravity)
        st.tension[worlds, TENSION["filtered"]] = s.tension[worlds]
        sample = np.concatenate([s.uav_position, s.uav_velocity, s.body_quat], axis=1)
        st.mocap[worlds] = sample[worlds, None, :]
        mocap_samples(s.uav_position, s.uav_velocity, s.body_quat, st.calibration, sample)
        st.obs_mocap[worlds] = sample[worlds, None, :]

    def read(self, s: TrueSignals) -> Readings:
        """One control step's readings of every world (draws from each world's generator):
        ``sensing_kernels.read_worlds`` into fresh arrays."""
        draw = self._draw
        for w, rng in enumerate(self.rngs):  # one draw per world, from its own stream
            rng.standard_normal(out=draw[w])
        st, tip, body = self.state, self.tip, self.body
        out = np.empty((len(draw), READING_DIM))
        read_worlds(draw, self.scale, s.tip_quat, s.body_quat, s.body_gyro, s.uav_position,
                    s.uav_velocity, s.spool, s.tension, s.imu_position, s.rotor_thrust,
                    st.prev_tip_quat, st.imu_positions, st.flight_noise, st.obs_mocap,
                    st.tension, st.calibration, st.shaft, st.vibration_phase, tip.gyro_gain,
                    tip.gyro_bias, tip.accel_gain, tip.accel_bias, tip.mount, tip.attitude,
                    tip.integral, body.gyro_gain, body.gyro_bias, self._params, out)
        c = READING  # the fields' columns
        return Readings(
            uav_position=out[:, c["uav_position"]], uav_velocity=out[:, c["uav_velocity"]],
            uav_quat=out[:, c["uav_quat"]], uav_rates=out[:, c["uav_rates"]],
            servo_angles=out[:, c["servo_angles"]], tensions=out[:, c["tensions"]],
            imu_quat=out[:, c["imu_quat"]], imu_gyro=out[:, c["imu_gyro"]],
            imu_accel=out[:, c["imu_accel"]], mount_error_quat=st.mount_error[:, _QUAT].copy(),
            mount_error_offset=st.mount_error[:, _OFFSET].copy())

    def flight_inputs(self, position, velocity, quat, omega, tick: int,
                      out: np.ndarray | None = None):
        """What the flight controller reads at flight tick ``tick`` of this control step:
        (position, velocity, attitude, body rates), the pose and velocity from motion capture
        ``mocap_latency_steps`` ticks old. Inputs are the true (N, 3), (N, 3), (N, 4), (N, 3);
        the outputs are views of one array (``sensing_kernels.flight_worlds``): fresh, or the
        first ``FLIGHT_OUT_DIM`` columns of ``out`` (N, >= ``FLIGHT_OUT_DIM``) float64."""
        if not 0 <= tick < self._flight_ticks:  # the kernel does not check its indices
            raise IndexError(f"flight tick {tick} of {self._flight_ticks}")
        body = self.body
        if out is None:
            out = np.empty((len(position), FLIGHT_OUT_DIM))
        elif out.shape[0] != len(position) or out.shape[1] < FLIGHT_OUT_DIM:
            raise ValueError(f"out must be ({len(position)}, >= {FLIGHT_OUT_DIM}), "
                             f"got {out.shape}")
        flight_worlds(position, velocity, quat, omega, tick, self.state.mocap,
                      self.state.flight_noise, self.flight_scale, body.gyro_gain,
                      body.gyro_bias, out)
        return out[:, _F_POS], out[:, _F_VEL], out[:, _F_QUAT], out[:, _F_RATES]
