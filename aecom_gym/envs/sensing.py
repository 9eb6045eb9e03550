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

#: one standard-normal draw per world and control step, in this channel order
NOISE_CHANNELS = (
    ("uav_position", 3), ("uav_velocity", 3), ("uav_attitude", 3), ("uav_rates", 3),
    ("tensions", 4), ("imu_attitude", 3), ("imu_gyro", 3), ("imu_accel", 3),
    ("gyro_bias_walk", 3),
)  # fmt: skip
NOISE = {}  # channel -> slice of the draw
_start = 0
for _name, _size in NOISE_CHANNELS:
    NOISE[_name] = slice(_start, _start + _size)
    _start += _size
NOISE_DIM = _start


def noise_scale(n: SensorNoise, dt: float) -> np.ndarray:
    """(NOISE_DIM,) standard deviations of the channels, in ``NOISE_CHANNELS`` order."""
    std = {
        "uav_position": n.uav_position_std, "uav_velocity": n.uav_velocity_std,
        "uav_attitude": n.imu_attitude_std, "uav_rates": n.imu_gyro_std,
        "tensions": n.tension_std, "imu_attitude": n.imu_attitude_std,
        "imu_gyro": n.imu_gyro_std, "imu_accel": n.imu_accel_std,
        "gyro_bias_walk": n.imu_gyro_bias_walk * math.sqrt(dt),
    }  # fmt: skip
    return np.concatenate([np.full(size, std[name]) for name, size in NOISE_CHANNELS])


def rotate_quat(q: np.ndarray, small_angle: np.ndarray) -> np.ndarray:
    """(N, 4) attitudes ``q`` composed with small body-frame rotations (N, 3) (rad)."""
    dq = np.concatenate([np.ones((len(q), 1)), 0.5 * small_angle], axis=1)
    dq /= np.sqrt((dq * dq).sum(axis=1, keepdims=True))
    return kin.quat_multiply(q, dq)


def mean_rate(q_now: np.ndarray, q_before: np.ndarray, dt: float) -> np.ndarray:
    """(N, 3) body-frame angular velocity that turns ``q_before`` into ``q_now`` in ``dt`` s.

    The rotation vector of ``q_before* (x) q_now`` over dt (MuJoCo's ``mju_subQuat``), taking
    the shorter way round.
    """
    dq = kin.quat_multiply(kin.quat_conjugate(q_before), q_now)
    axis = dq[:, 1:4]
    sin_half = np.sqrt((axis * axis).sum(axis=1))
    angle = 2.0 * np.arctan2(sin_half, dq[:, 0])
    angle = np.where(angle > np.pi, angle - 2.0 * np.pi, angle)
    per_axis = np.divide(angle, sin_half * dt, out=np.zeros_like(angle), where=sin_half > 0)
    return axis * per_axis[:, None]
