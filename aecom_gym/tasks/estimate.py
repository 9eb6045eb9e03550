"""Both kinematics estimates of every world, in one kernel: tendon-PCC and IMU-PCC.

``ObservationBuilder.estimate`` calls ``arm_estimates`` once per control step (on both
plants), each world through the arm mount it believes; the formulas are
``aecom_gym.kinematics.estimators``' (``imu_pcc_tip_pose``, ``tendon_pcc_tip_pose``), in scalar
form.
"""

from __future__ import annotations

import math

import numpy as np

from aecom_gym.kernels import kernel
from aecom_gym.kernels.quat import canonical, mat_vec, quat_conj_mul, quat_mul, quat_to_mat
from aecom_gym.kinematics.kernels import pcc_from_axis, pcc_from_tendons, pcc_tip_position


@kernel
def arm_estimates(uav_quat, uav_position, imu_quat, servo_angles, q_U_Sb, p_Sb_U,
                  mount_error_quat, mount_error_offset, spool_radius, routing_radius,
                  arm_length, pcc_tendon, pcc_imu, tip_quat, tip_base_imu, tip_world_imu,
                  tip_world_tendon):
    """Fill the estimate arrays of N worlds from their readings.

    Args:
        uav_quat, uav_position: (N, 4), (N, 3) m: the UAV pose (motion capture).
        imu_quat: (N, 4) the tip IMU's attitude in the world.
        servo_angles: (N, 4) rad, the encoders (take-up shortens a tendon by r_spool angle).
        q_U_Sb, p_Sb_U: (4,), (3,) m: the arm mount (``kinematics.ArmMount``).
        mount_error_quat, mount_error_offset: (N, 4), (N, 3) m: each world's error of the
            mount it believes, ``q_U_Sb (x) mount_error_quat[n]`` and ``p_Sb_U +
            mount_error_offset[n]`` (the identity and zeros: the mount as given).
        spool_radius, routing_radius, arm_length: m.
        pcc_tendon, pcc_imu: (N, 2) out: (alpha cos beta, alpha sin beta) rad.
        tip_quat: (N, 4) out: the IMU attitude in the arm base frame, w >= 0.
        tip_base_imu: (N, 3) out, m: the IMU-PCC tip in the arm base frame.
        tip_world_imu, tip_world_tendon: (N, 3) out, m: both tips in the world.
    """
    q_mount, p_mount, q_W_Sb = np.empty(4), np.empty(3), np.empty(4)
    R, dl, tip = np.empty(9), np.empty(4), np.empty(3)  # tip: tendon-PCC's, not reported
    for n in range(uav_quat.shape[0]):
        quat_mul(q_U_Sb, mount_error_quat[n], q_mount)
        for i in range(3):
            p_mount[i] = p_Sb_U[i] + mount_error_offset[n, i]
        quat_mul(uav_quat[n], q_mount, q_W_Sb)
        quat_to_mat(q_W_Sb, R)
        # IMU-PCC: the tip axis of q_Sb_imu = canonical(q_W_Sb* (x) q_W_imu)
        q = tip_quat[n]
        quat_conj_mul(q_W_Sb, imu_quat[n], q)
        canonical(q, q)
        w, x, y, z = q[0], q[1], q[2], q[3]
        a_imu, b_imu = pcc_from_axis(2.0 * (x * z + w * y), 2.0 * (y * z - w * x),
                                     w * w - x * x - y * y + z * z)
        for i in range(4):
            dl[i] = -spool_radius * servo_angles[n, i]
        a_ten, b_ten = pcc_from_tendons(dl, routing_radius)
        _tip(a_imu, b_imu, arm_length, R, p_mount, uav_position[n], pcc_imu[n],
             tip_base_imu[n], tip_world_imu[n])
        _tip(a_ten, b_ten, arm_length, R, p_mount, uav_position[n], pcc_tendon[n], tip,
             tip_world_tendon[n])


@kernel
def _tip(alpha, beta, length, R_W_Sb, p_Sb_U, p_W_U, features, tip_base, tip_world):
    """One estimate's features (2,), tip in the base (3,) and in the world (3,)."""
    cb, sb = math.cos(beta), math.sin(beta)
    features[0] = alpha * cb
    features[1] = alpha * sb
    pcc_tip_position(alpha, cb, sb, length, tip_base)
    offset = np.empty(3)
    for i in range(3):
        offset[i] = tip_base[i] + p_Sb_U[i]
    mat_vec(R_W_Sb, offset, tip_world)
    for i in range(3):
        tip_world[i] += p_W_U[i]
