"""Sensor models of the AeCoM envs, on a leading axis of worlds: noise layout, noisy attitudes,
the tip gyro's step-mean rate.

Every function works row by row (elementwise, or reductions within a row), so a world's
readings do not depend on how many worlds are computed with it.
"""

from __future__ import annotations

import math

import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.envs.config import SensorNoise
from aecom_gym.envs.observation import layout_of

#: one standard-normal draw per world and control step, in this channel order: first the
#: additive channels, in the order of ``AecomEnv._read_sensors``'s packed readings (one add for
#: all of them), then the two attitudes (tip, body) and the gyro bias walk
NOISE_CHANNELS = (
    ("uav_position", 3), ("uav_velocity", 3), ("uav_rates", 3), ("tensions", 4),
    ("imu_gyro", 3), ("imu_accel", 3),
    ("imu_attitude", 3), ("uav_attitude", 3), ("gyro_bias_walk", 3),
)  # fmt: skip
NOISE = layout_of(NOISE_CHANNELS)  # channel -> slice of the draw
NOISE_DIM = NOISE["gyro_bias_walk"].stop
ADDITIVE = NOISE["imu_accel"].stop  # the additive channels come first
ATTITUDES = slice(ADDITIVE, NOISE["uav_attitude"].stop)  # (tip, body), 3 each


def noise_scale(n: SensorNoise, dt: float) -> np.ndarray:
    """(NOISE_DIM,) standard deviations of the channels, in ``NOISE_CHANNELS`` order."""
    std = {
        "uav_position": n.uav_position_std, "uav_velocity": n.uav_velocity_std,
        "uav_rates": n.imu_gyro_std, "tensions": n.tension_std, "imu_gyro": n.imu_gyro_std,
        "imu_accel": n.imu_accel_std, "imu_attitude": n.imu_attitude_std,
        "uav_attitude": n.imu_attitude_std,
        "gyro_bias_walk": n.imu_gyro_bias_walk * math.sqrt(dt),
    }  # fmt: skip
    return np.concatenate([np.full(size, std[name]) for name, size in NOISE_CHANNELS])


def rotate_quat(q: np.ndarray, small_angle: np.ndarray) -> np.ndarray:
    """(..., 4) attitudes ``q`` composed with small body-frame rotations (..., 3) (rad)."""
    dq = np.empty(small_angle.shape[:-1] + (4,))
    dq[..., 0] = 1.0
    dq[..., 1:] = 0.5 * small_angle
    dq /= np.sqrt(np.einsum("...i,...i->...", dq, dq))[..., None]
    return kin.quat_multiply_unchecked(q, dq)


def mean_rate(q_now: np.ndarray, q_before: np.ndarray, dt: float) -> np.ndarray:
    """(N, 3) body-frame angular velocity that turns ``q_before`` into ``q_now`` in ``dt`` s.

    The rotation vector of ``dq = q_before* (x) q_now`` over dt (MuJoCo's ``mju_subQuat``), the
    shorter way round: ``v sign(w) 2 atan2(|v|, |w|) / (|v| dt)`` for ``dq = (w, v)``.
    """
    dq = kin.quat_conj_multiply_unchecked(q_before, q_now)
    v, w = dq[:, 1:4], dq[:, 0]
    sin_half = np.sqrt(np.einsum("ni,ni->n", v, v))
    # at sin_half = 0 the angle is 0 too: the tiny floor only avoids 0 / 0
    scale = np.copysign(2.0 / dt, w) * np.arctan2(sin_half, np.abs(w)) / np.maximum(
        sin_half, 1e-300)
    return v * scale[:, None]
