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

from dataclasses import dataclass

import numpy as np
from numba import literal_unroll

from aecom_gym import kinematics as kin
from aecom_gym.kernels import kernel
from aecom_gym.kernels.quat import canonical
from aecom_gym.tasks.estimate import arm_estimates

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
    """One tick of (possibly noisy) sensor readings of N worlds, as the real robot delivers them.

    Every array has a leading world axis: the simulated env fills N rows, the hardware env one.
    """

    uav_position: np.ndarray  # (N, 3) m, world (motion capture)
    uav_velocity: np.ndarray  # (N, 3) m/s, world
    uav_quat: np.ndarray  # (N, 4) w, x, y, z, body in world
    uav_rates: np.ndarray  # (N, 3) rad/s, body frame
    servo_angles: np.ndarray  # (N, 4) rad, 0 = tendon just taut with the arm straight
    tensions: np.ndarray  # (N, 4) N
    imu_quat: np.ndarray  # (N, 4) tip IMU attitude in the world
    imu_gyro: np.ndarray  # (N, 3) rad/s
    imu_accel: np.ndarray  # (N, 3) m/s^2
    #: (N, 4) the error of the arm mount the estimators believe: ``T_U_Sb``'s rotation is
    #: composed with it (``q_U_Sb (x) this``); None: the identity (the robot's calibration)
    mount_error_quat: np.ndarray | None = None
    #: (N, 3) m, the believed mount's offset error, added to ``ArmMount.p_Sb_U``; None: zero
    mount_error_offset: np.ndarray | None = None

    def __post_init__(self):
        n = len(self.uav_quat)
        if self.mount_error_quat is None:
            self.mount_error_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        if self.mount_error_offset is None:
            self.mount_error_offset = np.zeros((n, 3))


@dataclass(frozen=True)
class ArmGeometry:
    """What the estimators need to know about the arm (read from the model or calibration)."""

    routing_radius: float  # m
    arm_length: float  # m
    spool_radius: float  # m
    T_U_Sb: np.ndarray  # (4, 4) arm base in the UAV body frame


@dataclass
class ArmEstimate:
    """Both kinematics estimates of one tick, for N worlds (leading axis)."""

    pcc_tendon: np.ndarray  # (N, 2) alpha cos beta, alpha sin beta
    pcc_imu: np.ndarray  # (N, 2)
    tip_quat: np.ndarray  # (N, 4) tip IMU attitude relative to the arm base, w >= 0
    tip_base_imu_pcc: np.ndarray  # (N, 3) m, arm base frame
    tip_world_imu_pcc: np.ndarray  # (N, 3) m, world
    tip_world_tendon_pcc: np.ndarray  # (N, 3) m, world


@kernel
def pack_clipped(parts, high, out):
    """``out`` (N, size) float32: the (N, k) ``parts`` side by side, each value rounded to
    float32 and then clipped to [-high, high] (the observation space: sensor saturation)."""
    for n in range(out.shape[0]):
        col = 0
        for part in literal_unroll(parts):
            for i in range(part.shape[1]):
                v = np.float32(part[n, i])
                h = high[col]
                out[n, col] = h if v > h else (-h if v < -h else v)
                col += 1


@kernel
def _uav_pose(position, setpoint, quat, error, attitude):
    """The observation's UAV pose of N worlds: ``error`` (N, 3) = ``position - setpoint`` (m)
    and ``attitude`` (N, 4) = ``quat`` with ``w >= 0`` (``kernels.quat.canonical``)."""
    for n in range(position.shape[0]):
        for i in range(3):
            error[n, i] = position[n, i] - setpoint[n, i]
        canonical(quat[n], attitude[n])


def target_and_error(target: np.ndarray, estimate: np.ndarray) -> np.ndarray:
    """A task's observation fields (N, 2k): its ``target`` (N, k), then the target less the
    ``estimate`` (N, k) of it."""
    out = np.empty((target.shape[0], 2 * target.shape[1]))
    _target_and_error(target, estimate, out)
    return out


@kernel
def _target_and_error(target, estimate, out):
    k = target.shape[1]
    for n in range(target.shape[0]):
        for i in range(k):
            out[n, i] = target[n, i]
            out[n, k + i] = target[n, i] - estimate[n, i]


def layout_of(fields: tuple[tuple, ...]) -> dict[str, slice]:
    """Field name -> slice of the flat vector, in order, tiling it without gaps; ``fields`` are
    ``(name, size, ...)`` tuples."""
    out, start = {}, 0
    for name, size, *_ in fields:
        out[name] = slice(start, start + size)
        start += size
    return out


class ObservationBuilder:
    """Builds the flat observations of N worlds from their readings, without a loop over worlds.

    Every operation is elementwise or a reduction within one world's row, so a world's
    observation does not depend on how many worlds are built with it (the native vector env
    relies on this to equal single envs bit for bit).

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
        self._mount = kin.ArmMount.from_transform(geometry.T_U_Sb)

    def estimate(self, r: Readings) -> ArmEstimate:
        """Tendon-PCC and IMU-PCC estimates from the readings (one kernel for all worlds:
        ``aecom_gym.tasks.estimate``), each world through the geometry's mount with that
        world's ``mount_error_quat`` / ``mount_error_offset``."""
        g, n = self.geometry, len(r.uav_quat)
        est = ArmEstimate(pcc_tendon=np.empty((n, 2)), pcc_imu=np.empty((n, 2)),
                          tip_quat=np.empty((n, 4)), tip_base_imu_pcc=np.empty((n, 3)),
                          tip_world_imu_pcc=np.empty((n, 3)),
                          tip_world_tendon_pcc=np.empty((n, 3)))
        arm_estimates(r.uav_quat, r.uav_position, r.imu_quat, r.servo_angles,
                      self._mount.q_U_Sb, self._mount.p_Sb_U,
                      np.ascontiguousarray(r.mount_error_quat, dtype=float),
                      np.ascontiguousarray(r.mount_error_offset, dtype=float),
                      g.spool_radius, g.routing_radius, g.arm_length, est.pcc_tendon,
                      est.pcc_imu, est.tip_quat, est.tip_base_imu_pcc,
                      est.tip_world_imu_pcc, est.tip_world_tendon_pcc)
        return est

    def build(self, r: Readings, est: ArmEstimate, setpoint: np.ndarray, task: np.ndarray,
              previous_action: np.ndarray) -> np.ndarray:
        """The flat float32 observations, (N, size) (a fresh array).

        Args:
            r, est: the readings and their estimate.
            setpoint: (N, 3) m, the UAV set point.
            task: (N, k) the task's fields.
            previous_action: (N, action_dim).
        """
        n = len(setpoint)
        error, quat = np.empty((n, 3)), np.empty((n, 4))
        _uav_pose(r.uav_position, setpoint, r.uav_quat, error, quat)
        parts = (
            error,
            r.uav_velocity,
            quat,
            r.uav_rates,
            r.servo_angles,
            r.tensions,
            est.tip_quat,
            r.imu_gyro,
            r.imu_accel,
            est.pcc_tendon,
            est.pcc_imu,
            est.tip_base_imu_pcc,
            task,
            previous_action,
        )
        obs = np.empty((n, self.size), dtype=np.float32)
        pack_clipped(parts, self.high, obs)
        return obs
