"""The observation a policy sees, as a pure function of sensor readings.

The simulated env and the hardware env (``aecom_gym.hardware``) both build their observation
with ``ObservationBuilder``, so the features match by construction.

Layout (all float32, SI units), followed by the task's fields and the previous action:

====================  ====  =================================================================
field                 size  meaning
====================  ====  =================================================================
uav_position_error       3  UAV position minus its set point, world frame (m)
uav_velocity             3  UAV linear velocity, world frame (m/s)
uav_attitude             4  UAV attitude quaternion (w, x, y, z), w >= 0
uav_body_rates           3  UAV angular velocity, body frame (rad/s)
servo_angles             4  tendon servo shaft angles from the encoders, 0 = just taut (rad)
tendon_tensions          4  tendon tensions from the load cells (N)
tip_attitude             4  tip IMU attitude relative to the arm base, quaternion, w >= 0
tip_gyro                 3  tip IMU angular velocity, IMU frame, mean over the step (rad/s)
tip_accel                3  tip IMU specific force, IMU frame (m/s^2)
pcc_tendon               2  tendon-PCC estimate (alpha cos beta, alpha sin beta) (rad)
pcc_imu                  2  IMU-PCC estimate (alpha cos beta, alpha sin beta) (rad)
tip_position_imu_pcc     3  IMU-PCC tip position in the arm base frame (m)
====================  ====  =================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from aecom_gym import kinematics as kin

#: (name, size, bound): the observation space is [-bound, bound] per entry, and readings beyond
#: it (sensor saturation) are clipped to it
COMMON_FIELDS: tuple[tuple[str, int, float], ...] = (
    ("uav_position_error", 3, 10.0),
    ("uav_velocity", 3, 20.0),
    ("uav_attitude", 4, 1.0),
    ("uav_body_rates", 3, 35.0),  # 2000 deg/s, the MPU9250's range
    ("servo_angles", 4, 2 * np.pi),
    ("tendon_tensions", 4, 100.0),
    ("tip_attitude", 4, 1.0),
    ("tip_gyro", 3, 35.0),
    ("tip_accel", 3, 160.0),  # 16 g
    ("pcc_tendon", 2, np.pi),
    ("pcc_imu", 2, np.pi),
    ("tip_position_imu_pcc", 3, 1.0),
)


@dataclass
class Readings:
    """One tick of (possibly noisy) sensor readings, as the real robot delivers them."""

    uav_position: np.ndarray  # (3,) m, world (motion capture)
    uav_velocity: np.ndarray  # (3,) m/s, world
    uav_quat: np.ndarray  # (4,) w, x, y, z, body in world
    uav_rates: np.ndarray  # (3,) rad/s, body frame
    servo_angles: np.ndarray  # (4,) rad, 0 = tendon just taut with the arm straight
    tensions: np.ndarray  # (4,) N
    imu_quat: np.ndarray  # (4,) tip IMU attitude in the world
    imu_gyro: np.ndarray  # (3,) rad/s
    imu_accel: np.ndarray  # (3,) m/s^2


@dataclass(frozen=True)
class ArmGeometry:
    """What the estimators need to know about the arm (read from the model or calibration)."""

    routing_radius: float  # m
    arm_length: float  # m
    spool_radius: float  # m
    T_U_Sb: np.ndarray  # (4, 4) arm base in the UAV body frame


@dataclass
class ArmEstimate:
    """Both kinematics estimates of one tick."""

    pcc_tendon: np.ndarray  # (2,) alpha cos beta, alpha sin beta
    pcc_imu: np.ndarray  # (2,)
    R_Sb_tip: np.ndarray  # (3, 3) tip IMU attitude relative to the arm base
    tip_base_imu_pcc: np.ndarray  # (3,) m, arm base frame
    tip_world_imu_pcc: np.ndarray  # (3,) m, world
    tip_world_tendon_pcc: np.ndarray  # (3,) m, world


def layout_of(fields: tuple[tuple[str, int, float], ...]) -> dict[str, slice]:
    """Field name -> slice of the flat vector, in order, tiling it without gaps."""
    out, start = {}, 0
    for name, size, _ in fields:
        out[name] = slice(start, start + size)
        start += size
    return out


def _canonical(q: np.ndarray) -> np.ndarray:
    return -q if q[0] < 0 else q


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    # MuJoCo's C routine: ~1 us, against tens for the vectorised numpy one on a single matrix
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


class ObservationBuilder:
    """Builds the flat observation from readings.

    Args:
        geometry: arm geometry (model or calibration).
        task_fields: the task's extra fields, ``((name, size, bound), ...)``.
        action_dim: size of the previous-action field.
    """

    def __init__(self, geometry: ArmGeometry, task_fields: tuple[tuple[str, int, float], ...],
                 action_dim: int):
        self.geometry = geometry
        self.fields = COMMON_FIELDS + tuple(task_fields) + (("previous_action", action_dim, 1.0),)
        self.layout = layout_of(self.fields)
        self.size = sum(size for _, size, _ in self.fields)
        self.high = np.concatenate([np.full(size, bound) for _, size, bound in self.fields])
        self.high = self.high.astype(np.float32)
        self._R_U_Sb = np.ascontiguousarray(geometry.T_U_Sb[:3, :3])
        self._p_U_Sb = geometry.T_U_Sb[:3, 3].copy()

    def estimate(self, r: Readings) -> ArmEstimate:
        """Tendon-PCC and IMU-PCC estimates from the readings (kinematics.py equations).

        Runs every control step on single values, so it uses MuJoCo's C quaternion routine and
        the scalar fast paths of ``kinematics`` (tested equal to the vectorised functions).
        """
        g = self.geometry
        R_W_U = _quat_to_mat(r.uav_quat)
        R_W_Sb = R_W_U @ self._R_U_Sb
        p_W_Sb = R_W_U @ self._p_U_Sb + r.uav_position
        R_Sb_tip = R_W_Sb.T @ _quat_to_mat(r.imu_quat)
        a_imu, b_imu = kin.pcc_from_rotation_scalar(R_Sb_tip)
        # spool take-up shortens the tendon inside the arm: dL = -r_spool * angle
        a_ten, b_ten = kin.pcc_from_tendons_scalar(-g.spool_radius * r.servo_angles,
                                                   g.routing_radius)
        p_imu = kin.pcc_tip_position_scalar(a_imu, b_imu, g.arm_length)
        p_ten = kin.pcc_tip_position_scalar(a_ten, b_ten, g.arm_length)
        return ArmEstimate(
            pcc_tendon=np.array([a_ten * math.cos(b_ten), a_ten * math.sin(b_ten)]),
            pcc_imu=np.array([a_imu * math.cos(b_imu), a_imu * math.sin(b_imu)]),
            R_Sb_tip=R_Sb_tip,
            tip_base_imu_pcc=p_imu,
            tip_world_imu_pcc=R_W_Sb @ p_imu + p_W_Sb,
            tip_world_tendon_pcc=R_W_Sb @ p_ten + p_W_Sb,
        )

    def build(self, r: Readings, est: ArmEstimate, setpoint: np.ndarray, task: np.ndarray,
              previous_action: np.ndarray) -> np.ndarray:
        """The flat float32 observation (a fresh array)."""
        parts = (
            r.uav_position - setpoint,
            r.uav_velocity,
            _canonical(r.uav_quat),
            r.uav_rates,
            r.servo_angles,
            r.tensions,
            _canonical(_mat_to_quat(est.R_Sb_tip)),
            r.imu_gyro,
            r.imu_accel,
            est.pcc_tendon,
            est.pcc_imu,
            est.tip_base_imu_pcc,
            task,
            previous_action,
        )
        obs = np.concatenate(parts).astype(np.float32)
        return np.clip(obs, -self.high, self.high, out=obs)
