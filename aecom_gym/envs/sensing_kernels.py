"""The sensor model's per-step kernels (``aecom_gym.kernels``) and the channel layouts they
index: ``read_worlds`` (one control step's readings of every world) and ``flight_worlds``
(one flight-controller tick's inputs). ``aecom_gym.envs.sensing.SensorModel`` owns the state
and calls them; every array argument has the world axis first and every world's row runs the
same scalar code, so a world's readings do not depend on how many worlds are computed with it.

Quaternions are (w, x, y, z); ``work`` arguments are scratch rows (``imu.WORK`` floats),
allocated once per kernel call.
"""

from __future__ import annotations

import math

import numpy as np

from aecom_gym.envs.imu import WORK, mahony_update, raw_reading, sensor_attitude
from aecom_gym.envs.vibration import tip_vibration
from aecom_gym.kernels import kernel
from aecom_gym.kernels.links import push_row
from aecom_gym.kernels.quat import mat_t_vec, mat_vec, quat_conj_mul, quat_mul, quat_to_mat
from aecom_gym.tasks.observation import layout_of

#: one standard-normal draw per world and control step, in this channel order: first the
#: additive channels (``READING`` starts with them, in this order: one add for all of them),
#: then the two attitudes (tip, body) and the bias walks
NOISE_CHANNELS = (
    ("uav_position", 3), ("uav_velocity", 3), ("uav_rates", 3), ("tensions", 4),
    ("imu_gyro", 3), ("imu_accel", 3),
    ("imu_attitude", 3), ("uav_attitude", 3),
    ("gyro_bias_walk", 3), ("accel_bias_walk", 3), ("body_gyro_bias_walk", 3),
    ("tension_walk", 4),
)  # fmt: skip
NOISE = layout_of(NOISE_CHANNELS)  # channel -> slice of the draw
NOISE_DIM = NOISE["tension_walk"].stop
ADDITIVE = NOISE["imu_accel"].stop  # the additive channels come first
ATTITUDES = slice(ADDITIVE, NOISE["uav_attitude"].stop)  # (tip, body), 3 each
#: per flight-controller tick: the motion-capture pose and velocity and the body gyro it flies on
FLIGHT_CHANNELS = (("position", 3), ("velocity", 3), ("attitude", 3), ("rates", 3))
FLIGHT = layout_of(FLIGHT_CHANNELS)
FLIGHT_DIM = FLIGHT["rates"].stop
#: a motion-capture sample in the latency buffers
MOCAP = layout_of((("position", 3), ("velocity", 3), ("quat", 4)))
#: the load cells' per-world row (``SensorState.tension``): the lagged reading, the offset
TENSION = layout_of((("filtered", 4), ("offset", 4)))
#: a frame's per-episode error, one row per world: the rotation it is composed with, then the
#: offset of its origin (m, in the frame): the motion-capture calibration
#: (``SensorState.calibration``) and the believed arm mount's (``SensorState.mount_error``)
FRAME_ERROR = layout_of((("quat", 4), ("offset", 3)))
MOCAP_DIM = MOCAP["quat"].stop
#: one world's row of ``read_worlds``' output: the ``Readings`` fields, the additive ones first
READING = layout_of(NOISE_CHANNELS[:6] + (("imu_quat", 4), ("uav_quat", 4),
                                          ("servo_angles", 4)))
READING_DIM = READING["servo_angles"].stop
#: one world's row of ``flight_worlds``' output: position, velocity, attitude, body rates
FLIGHT_OUT = layout_of((("position", 3), ("velocity", 3), ("quat", 4), ("rates", 3)))
FLIGHT_OUT_DIM = FLIGHT_OUT["rates"].stop
assert all(READING[name] == NOISE[name] for name, _ in NOISE_CHANNELS[:6])  # one add for all

# the offsets as plain ints: numba compiles module-level ints in as constants
_POS, _VEL = READING["uav_position"].start, READING["uav_velocity"].start
_RATES, _TENSIONS = READING["uav_rates"].start, READING["tensions"].start
_GYRO, _ACCEL = READING["imu_gyro"].start, READING["imu_accel"].start
_IMU_QUAT, _UAV_QUAT = READING["imu_quat"].start, READING["uav_quat"].start
_SERVO = READING["servo_angles"].start
_TIP_ATT, _BODY_ATT = NOISE["imu_attitude"].start, NOISE["uav_attitude"].start
_GYRO_WALK, _ACCEL_WALK = NOISE["gyro_bias_walk"].start, NOISE["accel_bias_walk"].start
_BODY_WALK = NOISE["body_gyro_bias_walk"].start
_TENSION_WALK = NOISE["tension_walk"].start
_F_VEL, _F_ATT, _F_RATES = FLIGHT["velocity"].start, FLIGHT["attitude"].start, FLIGHT["rates"].start
_M_VEL, _M_QUAT = MOCAP["velocity"].start, MOCAP["quat"].start
_O_VEL, _O_QUAT, _O_RATES = (FLIGHT_OUT["velocity"].start, FLIGHT_OUT["quat"].start,
                             FLIGHT_OUT["rates"].start)


@kernel
def rotate_quat(q, a0, a1, a2, work, out):
    """``out`` (4,) = the attitude ``q`` (4,) composed with the small body-frame rotation
    ``(a0, a1, a2)`` rad, as ``(1, a/2)`` normalised (``out`` may not alias ``q``)."""
    dq = work[0:4]
    dq[0], dq[1], dq[2], dq[3] = 1.0, 0.5 * a0, 0.5 * a1, 0.5 * a2
    norm = math.sqrt(dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2] + dq[3] * dq[3])
    for i in range(4):
        dq[i] = dq[i] / norm
    quat_mul(q, dq, out)


@kernel
def mean_rate(q_now, q_before, dt, work, out):
    """``out`` (3,) rad/s: the body-frame angular velocity that turns ``q_before`` (4,) into
    ``q_now`` (4,) in ``dt`` s.

    The rotation vector of ``dq = q_before* (x) q_now`` over dt (MuJoCo's ``mju_subQuat``), the
    shorter way round: ``v sign(w) 2 atan2(|v|, |w|) / (|v| dt)`` for ``dq = (w, v)``.
    """
    dq = work[0:4]
    quat_conj_mul(q_before, q_now, dq)
    sin_half = math.sqrt(dq[1] * dq[1] + dq[2] * dq[2] + dq[3] * dq[3])
    floor = sin_half
    if floor < 1e-300:  # at sin_half = 0 the angle is 0 too: the floor only avoids 0 / 0
        floor = 1e-300
    scale = math.copysign(2.0 / dt, dq[0]) * math.atan2(sin_half, abs(dq[0])) / floor
    for i in range(3):
        out[i] = dq[1 + i] * scale


@kernel
def mean_specific_force(positions, position, quat_middle, dt, gravity, work, out):
    """``out`` (3,) m/s^2: the tip IMU's specific force over the last two steps, in its frame
    at ``quat_middle`` (4,), the attitude between them, from its ``positions`` (2, 3) (world,
    oldest first) and ``position`` (3,) now; ``gravity`` m/s^2 down. Moves ``positions`` on.

    The accelerometer's low-pass: one sample per step would alias the arm's ringing, and in
    phase with the 50 Hz servo and flight updates it would not even average out.
    """
    R, accel = work[0:9], work[9:12]
    inv_dt2 = 1.0 / (dt * dt)
    for i in range(3):
        accel[i] = (position[i] - 2.0 * positions[1, i] + positions[0, i]) * inv_dt2
    accel[2] += gravity  # the specific force: the acceleration plus gravity's reaction
    quat_to_mat(quat_middle, R)
    mat_t_vec(R, accel, out)
    for i in range(3):
        positions[0, i] = positions[1, i]
        positions[1, i] = position[i]


#: ``read_worlds``' scalar parameters, in one float row (``SensorModel`` fills it)
PARAMS = ("dt", "gravity", "spool_to_angle", "steps_per_rad", "quantise", "fusion", "kp", "ki",
          "gate", "mocap_lag", "tension_alpha", "vibration", "hover_thrust", "samples")
PARAM = {name: i for i, name in enumerate(PARAMS)}
_DT, _GRAVITY, _SPOOL = PARAM["dt"], PARAM["gravity"], PARAM["spool_to_angle"]
_STEPS = PARAM["steps_per_rad"]
_QUANTISE, _FUSION, _KP, _KI = PARAM["quantise"], PARAM["fusion"], PARAM["kp"], PARAM["ki"]
_GATE, _LAG, _ALPHA = PARAM["gate"], PARAM["mocap_lag"], PARAM["tension_alpha"]
_VIB, _HOVER, _SAMPLES = PARAM["vibration"], PARAM["hover_thrust"], PARAM["samples"]
_C_QUAT, _C_OFFSET = FRAME_ERROR["quat"].start, FRAME_ERROR["offset"].start
_T_OFFSET = TENSION["offset"].start


@kernel
def mocap_sample(position, velocity, quat, calibration, work, row):
    """``row`` (``MOCAP_DIM``,) = what motion capture measures of the body at ``position``,
    ``velocity`` (3,) world and ``quat`` (4,): the rigid body's pose, off the body's by the
    per-episode ``calibration`` (``FRAME_ERROR``: the marker-to-body rotation and the origin's
    offset in the body frame)."""
    R, off = work[0:9], work[9:12]
    quat_to_mat(quat, R)
    mat_vec(R, calibration[_C_OFFSET:_C_OFFSET + 3], off)
    for k in range(3):
        row[k] = position[k] + off[k]
        row[_M_VEL + k] = velocity[k]
    quat_mul(quat, calibration[_C_QUAT:_C_QUAT + 4], row[_M_QUAT:_M_QUAT + 4])


@kernel
def delayed_sample(buf, lag, out):
    """``out`` (``MOCAP_DIM``,) = the sample ``lag`` slots before the newest in ``buf``,
    linear between slots (the attitude normalised, the shorter way round): motion capture
    runs far faster than the buffer's slots, so the pose a fractional lag ago is there."""
    last = buf.shape[0] - 1
    i = int(math.floor(lag))
    frac = lag - i
    a = buf[last - i]
    if frac <= 0.0:
        for k in range(MOCAP_DIM):
            out[k] = a[k]
        return
    b = buf[last - i - 1]
    dot = 0.0
    for k in range(4):
        dot += a[_M_QUAT + k] * b[_M_QUAT + k]
    sign = -1.0 if dot < 0.0 else 1.0
    for k in range(_M_QUAT):
        out[k] = (1.0 - frac) * a[k] + frac * b[k]
    norm = 0.0
    for k in range(_M_QUAT, MOCAP_DIM):
        out[k] = (1.0 - frac) * a[k] + frac * sign * b[k]
        norm += out[k] * out[k]
    norm = math.sqrt(norm)
    for k in range(_M_QUAT, MOCAP_DIM):
        out[k] = out[k] / norm


@kernel
def tension_readings(tension, state, walk, alpha, out):
    """The load cells' readings (4,) into ``out`` before white noise: the first-order lagged
    tension (``alpha`` = 1 - exp(-dt / tau), 1: no lag) plus the per-episode offset, which
    then walks by ``walk`` (4,) N. ``state`` (``TENSION``) is updated in place."""
    for k in range(4):
        state[k] += alpha * (tension[k] - state[k])
        out[k] = state[k] + state[_T_OFFSET + k]
        state[_T_OFFSET + k] += walk[k]


@kernel
def tip_imu_readings(w, tip_quat, imu_position, rotor_thrust, prev_tip_quat, imu_positions,
                     shaft, vib_phase, gain_g, bias_g, gain_a, bias_a, p, work, rate, force,
                     o):
    """World ``w``'s tip gyro and accelerometer readings into ``o`` (a ``READING`` row), before
    white noise: the step means through the chip's errors, the rotors' vibration added."""
    dt = p[_DT]
    # The MPU9250's digital low-pass filter, modelled as the mean rate over the control
    # period: an instantaneous sample would alias the arm's ringing between servo steps.
    mean_rate(tip_quat[w], prev_tip_quat[w], dt, work, rate)
    mean_specific_force(imu_positions[w], imu_position[w], prev_tip_quat[w], dt, p[_GRAVITY],
                        work, force)
    for k in range(4):
        prev_tip_quat[w, k] = tip_quat[w, k]
    raw_reading(gain_g[w], rate, bias_g[w], o[_GYRO:_GYRO + 3])
    raw_reading(gain_a[w], force, bias_a[w], o[_ACCEL:_ACCEL + 3])
    tip_vibration(shaft[w], rotor_thrust[w], vib_phase[w], p[_VIB], p[_HOVER], dt,
                  int(p[_SAMPLES]), o[_ACCEL:_ACCEL + 3])


@kernel
def read_worlds(draw, scale, tip_quat, body_quat, body_gyro, uav_position, uav_velocity, spool,
                tension, imu_position, rotor_thrust, prev_tip_quat, imu_positions,
                flight_noise, obs_mocap, tension_state, calibration, shaft, vib_phase,
                tip_gyro_gain, tip_gyro_bias, tip_accel_gain, tip_accel_bias, tip_mount,
                tip_attitude, tip_integral, body_gyro_gain, body_gyro_bias, p, out):
    """One control step's readings of every world into ``out`` (N, ``READING_DIM``).

    Inputs (N, ...), as ``sensing.TrueSignals``: ``tip_quat``, ``body_quat`` (4) world;
    ``body_gyro`` (3) rad/s body; ``uav_position``, ``uav_velocity`` (3) m, m/s world;
    ``spool`` (4) m of take-up; ``tension`` (4) N; ``imu_position`` (3) m world;
    ``rotor_thrust`` (4) N. ``draw`` (N, ``NOISE_DIM`` + flight ticks x ``FLIGHT_DIM``) this
    step's standard normals, ``scale`` (``NOISE_DIM``,) their standard deviations.

    State, updated in place (``SensorState``'s and the two ``ImuState``'s fields):
    ``prev_tip_quat`` (4), ``imu_positions`` (2, 3), ``flight_noise`` (the draw's tail, for
    ``flight_worlds``), ``obs_mocap`` (slots, ``MOCAP_DIM``) the observation's motion-capture
    samples, ``tension_state`` (``TENSION``), ``calibration`` (``FRAME_ERROR``), the rotors'
    ``shaft`` angles (4) and vibration phases, the tip IMU's gains (3, 3), biases (3),
    ``tip_mount``, ``tip_attitude`` (4), ``tip_integral`` (3), the body gyro's gain and bias.

    ``p`` (``PARAMS``): ``dt`` s, the gyro's averaging window and the walks' step;
    ``gravity`` m/s^2; ``spool_to_angle`` rad/m; ``steps_per_rad`` encoder steps, used when
    ``quantise``; ``fusion``: the Mahony filter (gains ``kp``, ``ki``, accelerometer gate
    ``gate``) rather than the exact attitude; ``mocap_lag`` control steps of motion-capture
    latency; ``tension_alpha`` the load cells' lag; the vibration's amplitude per component
    (m/s^2) at ``hover_thrust`` N, over ``samples`` chip samples per step.
    """
    work = np.empty(WORK)
    z = np.empty(NOISE_DIM)
    vec = np.empty(10 + MOCAP_DIM * 2)
    rate, force, est = vec[0:3], vec[3:6], vec[6:10]
    row, seen = vec[10:10 + MOCAP_DIM], vec[10 + MOCAP_DIM:]
    for w in range(draw.shape[0]):
        o = out[w]
        for k in range(NOISE_DIM):
            z[k] = draw[w, k] * scale[k]
        for k in range(flight_noise.shape[1]):
            flight_noise[w, k] = draw[w, NOISE_DIM + k]
        for k in range(4):
            angle = spool[w, k] * p[_SPOOL]
            if p[_QUANTISE] > 0.0:  # the encoder's steps
                angle = np.rint(angle * p[_STEPS]) * (1.0 / p[_STEPS])
            o[_SERVO + k] = angle
        tip_imu_readings(w, tip_quat, imu_position, rotor_thrust, prev_tip_quat, imu_positions,
                         shaft, vib_phase, tip_gyro_gain, tip_gyro_bias, tip_accel_gain,
                         tip_accel_bias, p, work, rate, force, o)
        mocap_sample(uav_position[w], uav_velocity[w], body_quat[w], calibration[w], work, row)
        push_row(obs_mocap[w], row)
        delayed_sample(obs_mocap[w], p[_LAG], seen)
        for k in range(3):
            o[_POS + k] = seen[k]
            o[_VEL + k] = seen[_M_VEL + k]
        tension_readings(tension[w], tension_state[w], z[_TENSION_WALK:_TENSION_WALK + 4],
                         p[_ALPHA], o[_TENSIONS:_TENSIONS + 4])
        raw_reading(body_gyro_gain[w], body_gyro[w], body_gyro_bias[w], o[_RATES:_RATES + 3])
        for k in range(ADDITIVE):  # the white noise of every additive channel
            o[k] += z[k]
        for k in range(4):
            if o[_TENSIONS + k] < 0.0:  # a load cell reads no push (NaN stays NaN)
                o[_TENSIONS + k] = 0.0
        if p[_FUSION] > 0.0:
            mahony_update(tip_attitude[w], tip_integral[w], o[_GYRO:_GYRO + 3],
                          o[_ACCEL:_ACCEL + 3], p[_DT], p[_KP], p[_KI], p[_GATE],
                          p[_GRAVITY], work)
            for k in range(4):
                est[k] = tip_attitude[w, k]
        else:
            sensor_attitude(tip_quat[w], tip_mount[w], est)
        for k in range(3):  # the walks after this step's readings
            tip_gyro_bias[w, k] += z[_GYRO_WALK + k]
            tip_accel_bias[w, k] += z[_ACCEL_WALK + k]
            body_gyro_bias[w, k] += z[_BODY_WALK + k]
        rotate_quat(est, z[_TIP_ATT], z[_TIP_ATT + 1], z[_TIP_ATT + 2], work,
                    o[_IMU_QUAT:_IMU_QUAT + 4])
        rotate_quat(seen[_M_QUAT:_M_QUAT + 4], z[_BODY_ATT], z[_BODY_ATT + 1],
                    z[_BODY_ATT + 2], work, o[_UAV_QUAT:_UAV_QUAT + 4])


@kernel
def flight_worlds(position, velocity, quat, omega, tick, mocap, flight_noise, scale, gyro_gain,
                  gyro_bias, out):
    """One flight tick's inputs of every world into ``out`` (N, ``FLIGHT_OUT_DIM``): the
    motion-capture position (3) m, velocity (3) m/s and attitude (4), world, from the oldest
    sample in ``mocap`` (N, slots, ``MOCAP_DIM``), with their noise, and the body gyro (3)
    rad/s through ``gyro_gain`` (N, 3, 3) and ``gyro_bias`` (N, 3).

    The true ``position``, ``velocity`` (N, 3), ``quat`` (N, 4) enter ``mocap`` first (one
    slot: no latency); ``omega`` (N, 3) rad/s body frame. The noise is ``flight_noise``'s
    (N, ticks x ``FLIGHT_DIM``) columns of tick ``tick``, times ``scale`` (``FLIGHT_DIM``,):
    the flight tick's. The marker calibration is the observation's alone: a flight stack's
    tilt comes from its own IMU's estimator, motion capture giving it position and heading.
    """
    work = np.empty(WORK)
    z = np.empty(FLIGHT_DIM)
    row = np.empty(MOCAP_DIM)
    base = tick * FLIGHT_DIM
    for w in range(position.shape[0]):
        buf, o = mocap[w], out[w]
        for k in range(3):
            row[k] = position[w, k]
            row[_M_VEL + k] = velocity[w, k]
        for k in range(4):
            row[_M_QUAT + k] = quat[w, k]
        push_row(buf, row)
        for k in range(FLIGHT_DIM):
            z[k] = flight_noise[w, base + k] * scale[k]
        for k in range(3):
            o[k] = buf[0, k] + z[k]
            o[_O_VEL + k] = buf[0, _M_VEL + k] + z[_F_VEL + k]
        rotate_quat(buf[0, _M_QUAT:_M_QUAT + 4], z[_F_ATT], z[_F_ATT + 1], z[_F_ATT + 2], work,
                    o[_O_QUAT:_O_QUAT + 4])
        raw_reading(gyro_gain[w], omega[w], gyro_bias[w], o[_O_RATES:_O_RATES + 3])
        for k in range(3):
            o[_O_RATES + k] += z[_F_RATES + k]


@kernel
def mocap_samples(position, velocity, quat, calibration, out):
    """``out`` (N, ``MOCAP_DIM``): ``mocap_sample`` of every world (a reset's, to fill the
    latency buffers)."""
    work = np.empty(WORK)
    for w in range(position.shape[0]):
        mocap_sample(position[w], velocity[w], quat[w], calibration[w], work, out[w])
