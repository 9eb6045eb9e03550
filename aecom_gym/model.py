"""Loading the AeCoM MuJoCo model, name-to-id lookups and sensor readers.

The MJCF in ``assets/`` is the one source of physics: masses, stiffnesses, limits, the spool
radius and the slack threshold are read from the compiled model here, never copied into Python.

Units: SI throughout (m, kg, s, N, rad). Quaternions are MuJoCo order (w, x, y, z).
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from aecom_gym.friction import add_hole_friction_tendons
from aecom_gym.tendons import rope_tensions

MOUNTS = ("free", "bench")
_LOAD_OPTIONS = ("mount", "scene")


def assets_dir() -> Path:
    """The folder holding ``scene.xml`` and ``aecom.xml``.

    Inside an installed wheel the assets live in the package (``aecom_gym/assets``); in a source
    checkout (or an editable install) they are the repository's top-level ``assets/``.
    """
    packaged = Path(__file__).resolve().parent / "assets"
    if (packaged / "aecom.xml").is_file():
        return packaged
    source = Path(__file__).resolve().parent.parent / "assets"
    if (source / "aecom.xml").is_file():
        return source
    raise FileNotFoundError(f"AeCoM assets not found in {packaged} or {source}")


def route_mujoco_warnings() -> None:
    """Route MuJoCo's warnings to Python's ``warnings`` (as ``RuntimeWarning``), unless the
    process has set its own handler.

    MuJoCo's default handler appends to ``MUJOCO_LOG.TXT`` in the current directory; the envs
    count warnings through ``data.warning`` instead, so they call this at construction (never
    at import: the handler is process-wide).
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_warn)


def _warn(message: str) -> None:
    warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)


def build_spec(tip_mass: float = 0.0, **options) -> mujoco.MjSpec:
    """The AeCoM model as an editable ``mujoco.MjSpec``, with the tip payload attached.

    Args:
        tip_mass: payload mass (kg) rigidly attached at the gripper, >= 0. A 0 g payload body is
            still added so that envs can change its mass later without recompiling.
        mount: ``"free"`` (flying, a free joint) or ``"bench"`` (UAV welded to the world, as on
            the paper's test stand; for static arm experiments).
        scene: include the floor, light and sky (``True``) or only the robot (``False``).

    Raises:
        ValueError: on a negative or non-finite ``tip_mass``, an unknown option or mount.
    """
    mount, scene = _checked_options(tip_mass, options)
    path = assets_dir() / ("scene.xml" if scene else "aecom.xml")
    spec = mujoco.MjSpec.from_file(str(path))
    _add_payload(spec, float(tip_mass))
    add_hole_friction_tendons(spec)
    if mount == "bench":
        _weld_to_bench(spec)
    return spec


def load_model(tip_mass: float = 0.0, **options) -> mujoco.MjModel:
    """Compile the AeCoM model (see ``build_spec`` for the arguments).

    Models are cached per process by their arguments and returned as copies, so the expensive
    XML parse and compile happens once.
    """
    mount, scene = _checked_options(tip_mass, options)  # before hitting the cache
    return _compiled(float(tip_mass), mount, bool(scene)).__copy__()


def _checked_options(tip_mass: float, options: dict) -> tuple[str, bool]:
    """(mount, scene) of valid ``build_spec`` arguments; ValueError naming a bad one."""
    unknown = sorted(set(options) - set(_LOAD_OPTIONS))
    if unknown:
        raise ValueError(f"unknown load_model option(s) {unknown}; allowed: {list(_LOAD_OPTIONS)}")
    mount = options.get("mount", "free")
    if mount not in MOUNTS:
        raise ValueError(f"mount must be one of {MOUNTS}, got {mount!r}")
    if not np.isfinite(tip_mass) or tip_mass < 0:
        raise ValueError(f"tip_mass must be a finite mass >= 0 kg, got {tip_mass!r}")
    return mount, options.get("scene", True)


@functools.lru_cache(maxsize=32)
def _compiled(tip_mass: float, mount: str, scene: bool) -> mujoco.MjModel:
    return build_spec(tip_mass, mount=mount, scene=scene).compile()


PAYLOAD_RADIUS = 0.01  # m: the tip payload is a 20 mm sphere under the palm


def payload_inertia(mass: float) -> float:
    """Principal inertia (kg m^2) of the tip payload: a solid sphere of ``mass`` kg."""
    return 0.4 * mass * PAYLOAD_RADIUS**2


def _add_payload(spec: mujoco.MjSpec, mass: float) -> None:
    gripper = spec.body("gripper")
    body = gripper.add_body(name="payload", pos=spec.site("payload").pos.copy())
    body.mass = mass
    body.inertia = [payload_inertia(mass)] * 3
    # an explicit inertial needs its frame too: with ipos left undefined MuJoCo put the centre
    # of mass 2 cm beyond the body frame, off the site and the sphere
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.explicitinertial = True
    body.add_geom(
        name="payload_visual",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[PAYLOAD_RADIUS, 0, 0],
        rgba=[0.8, 0.2, 0.2, 1.0 if mass > 0 else 0.0],
        contype=0,
        conaffinity=0,
        group=2,
        mass=0,
    )


def _weld_to_bench(spec: mujoco.MjSpec) -> None:
    uav = spec.body("uav")
    spec.delete(uav.first_joint())
    for key in spec.keys:
        qpos = np.asarray(key.qpos)
        pos, quat = qpos[:3].copy(), qpos[3:7].copy()
        key.qpos = qpos[7:]
        key.qvel = np.asarray(key.qvel)[6:]
        if key.name == "hover":
            uav.pos, uav.quat = pos, quat


@dataclass(frozen=True)
class RobotIds:
    """Ids and addresses of the named elements, resolved once per model."""

    rotor_actuators: np.ndarray
    servo_actuators: np.ndarray
    gripper_actuator: int
    landing_actuators: np.ndarray
    spool_qpos: np.ndarray
    spool_dof: np.ndarray
    tendons: np.ndarray
    gimbal_qpos: np.ndarray
    uav_body: int
    payload_body: int
    tip_site: int
    imu_tip_site: int
    imu_body_site: int
    arm_base_site: int
    grasp_site: int
    root_qpos: int | None
    root_dof: int | None
    sensor: dict[str, slice]
    #: the free joint's columns by meaning (all ``slice(0, 0)`` on a bench mount): position
    #: and quaternion in qpos, linear and angular velocity in qvel
    root_position: slice = field(default_factory=lambda: slice(0, 0))
    root_quat: slice = field(default_factory=lambda: slice(0, 0))
    root_velocity: slice = field(default_factory=lambda: slice(0, 0))
    root_rates: slice = field(default_factory=lambda: slice(0, 0))

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RobotIds:
        def act(name: str) -> int:
            return model.actuator(name).id

        def jnt(name: str):
            return model.joint(name)

        sensors = {}
        for i in range(model.nsensor):
            s = model.sensor(i)
            sensors[s.name] = slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))
        has_root = model.nq > 0 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
        q0 = int(model.joint("root").qposadr[0]) if has_root else 0
        v0 = int(model.joint("root").dofadr[0]) if has_root else 0
        root = ({"root_position": slice(q0, q0 + 3), "root_quat": slice(q0 + 3, q0 + 7),
                 "root_velocity": slice(v0, v0 + 3), "root_rates": slice(v0 + 3, v0 + 6)}
                if has_root else {})
        return cls(
            rotor_actuators=np.array([act(f"rotor_{i}") for i in range(1, 5)]),
            servo_actuators=np.array([act(f"servo_{i}") for i in range(1, 5)]),
            gripper_actuator=act("gripper"),
            landing_actuators=np.array([act("landing_left"), act("landing_right")]),
            spool_qpos=np.array([int(jnt(f"spool_{i}").qposadr[0]) for i in range(1, 5)]),
            spool_dof=np.array([int(jnt(f"spool_{i}").dofadr[0]) for i in range(1, 5)]),
            tendons=np.array([model.tendon(f"tendon_{i}").id for i in range(1, 5)]),
            gimbal_qpos=np.array(
                [int(jnt(f"gimbal_{k}_{a}").qposadr[0]) for k in range(1, 6) for a in "xy"]
            ),
            uav_body=model.body("uav").id,
            payload_body=model.body("payload").id,
            tip_site=model.site("tip").id,
            imu_tip_site=model.site("imu_tip").id,
            imu_body_site=model.site("imu_body").id,
            arm_base_site=model.site("arm_base").id,
            grasp_site=model.site("grasp_center").id,
            root_qpos=q0 if has_root else None,
            root_dof=v0 if has_root else None,
            sensor=sensors,
            **root,
        )


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters derived from the compiled model (see assets/README.md)."""

    routing_radius: float  # m, tendon hole radius on the disks
    arm_length: float  # m, start disk to terminating disk along the straight arm
    num_segments: int
    spool_radius: float  # m
    steps_per_rev: int  # servo encoder steps per revolution
    servo_max_speed: float  # rad/s at the servo shaft
    slack_threshold: float  # N, a tendon below this tension counts as slack
    structural_load_limit: float  # N, the arm structure's rated load
    tension_limit: float  # N, servo stall torque over spool radius
    rest_length: np.ndarray  # (4,) m, tendon length at which tension starts
    spool_range: np.ndarray  # (2,) m, servo goal range as take-up length
    max_rotor_thrust: float  # N per rotor
    gripper_range: np.ndarray  # (2,) m, finger travel
    total_mass: float  # kg, whole robot incl. payload

    @classmethod
    def from_model(cls, model: mujoco.MjModel, ids: RobotIds) -> RobotParams:
        def numeric(name: str) -> float:
            return float(model.numeric(name).data[0])

        hole = model.site("hole_1_1").pos
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        base = data.site_xpos[ids.arm_base_site]
        tip = data.site_xpos[ids.tip_site]
        servo = ids.servo_actuators[0]
        return cls(
            routing_radius=float(np.hypot(hole[0], hole[1])),
            arm_length=float(np.linalg.norm(tip - base)),
            num_segments=len(ids.gimbal_qpos) // 2,
            spool_radius=numeric("spool_radius"),
            steps_per_rev=int(numeric("servo_steps_per_rev")),
            servo_max_speed=numeric("servo_max_speed"),
            slack_threshold=numeric("slack_threshold"),
            structural_load_limit=numeric("structural_load_limit"),
            tension_limit=float(model.actuator_forcerange[servo, 1]),
            rest_length=model.tendon_lengthspring[ids.tendons, 1].copy(),
            spool_range=model.actuator_ctrlrange[servo].copy(),
            max_rotor_thrust=float(model.actuator_ctrlrange[ids.rotor_actuators[0], 1]),
            gripper_range=model.actuator_ctrlrange[ids.gripper_actuator].copy(),
            total_mass=float(model.body_subtreemass[ids.uav_body]),
        )


class Robot:
    """Readers over ``mujoco.MjData`` for one compiled AeCoM model.

    All readers return fresh arrays (never views into ``data``).
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.ids = RobotIds.from_model(model)
        self.params = RobotParams.from_model(model, self.ids)

    def _sensor(self, data: mujoco.MjData, name: str) -> np.ndarray:
        return data.sensordata[self.ids.sensor[name]].copy()

    def tensions(self, data: mujoco.MjData) -> np.ndarray:
        """Tendon tensions (N, shape (4,)), >= 0: k (L - L0) when stretched, 0 when slack.

        This is the rope force MuJoCo applies (tendon spring with a dead band below L0), computed
        from the same model fields, so it is exact, not an estimate.
        """
        t = self.ids.tendons
        out = np.empty((1, len(t)))
        rope_tensions(data.ten_length[None], t, self.model.tendon_lengthspring[t, 1],
                      self.model.tendon_stiffness[t][None], out)
        return out[0]

    def slack(self, data: mujoco.MjData, threshold: float | None = None) -> np.ndarray:
        """Slack flags (bool, (4,)): tension below ``threshold`` N (default: the model's)."""
        limit = self.params.slack_threshold if threshold is None else threshold
        return self.tensions(data) < limit

    def spool_positions(self, data: mujoco.MjData) -> np.ndarray:
        """Spool take-up lengths (m, (4,)); + means tendon pulled in. 0 = just taut, straight."""
        return data.qpos[self.ids.spool_qpos].copy()

    def servo_angles(self, data: mujoco.MjData) -> np.ndarray:
        """Servo shaft angles (rad, (4,)) = take-up length / spool radius."""
        return self.spool_positions(data) / self.params.spool_radius

    def servo_steps(self, data: mujoco.MjData) -> np.ndarray:
        """Servo encoder readings (int steps, (4,)), quantised to 4096 steps per revolution."""
        steps = self.servo_angles(data) * self.params.steps_per_rev / (2 * np.pi)
        return np.rint(steps).astype(np.int64)

    def tip_imu(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip IMU: world attitude quaternion (w,x,y,z), gyro (rad/s) and accelerometer
        (m/s^2, specific force), both in the IMU frame. Noise-free; envs add noise."""
        return (
            self._sensor(data, "imu_tip_quat"),
            self._sensor(data, "imu_tip_gyro"),
            self._sensor(data, "imu_tip_accel"),
        )

    def body_imu(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Body IMU (flight controller): quaternion, gyro (rad/s), accelerometer (m/s^2)."""
        return (
            self._sensor(data, "imu_body_quat"),
            self._sensor(data, "imu_body_gyro"),
            self._sensor(data, "imu_body_accel"),
        )

    def tip_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth tip pose: position (m, world) and rotation matrix (3, 3), the terminating
        disk centre. For info and tests only, never for policies."""
        site = self.ids.tip_site
        return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()

    def arm_base_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Arm base frame {Sb} in the world: position (m) and rotation (3, 3)."""
        site = self.ids.arm_base_site
        return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()

    def uav_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """UAV body pose in the world: position (m) and rotation matrix (3, 3)."""
        body = self.ids.uav_body
        return data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy()

    def mount_transform(self) -> np.ndarray:
        """T_U_Sb (4, 4): the fixed transform from the UAV body frame to the arm base frame,
        read from the model (the paper's CAD transform)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, data)
        p_u, r_u = self.uav_pose(data)
        p_b, r_b = self.arm_base_pose(data)
        out = np.eye(4)
        out[:3, :3] = r_u.T @ r_b
        out[:3, 3] = r_u.T @ (p_b - p_u)
        return out

    def hover_thrust(self) -> float:
        """Thrust per rotor (N) that balances the weight of the whole robot."""
        g = -self.model.opt.gravity[2]
        return float(self.model.body_subtreemass[self.ids.uav_body] * g / 4)


def mujoco_warnings(data: mujoco.MjData) -> dict[str, int]:
    """Non-zero MuJoCo warning counters, by name (e.g. ``{"BADQACC": 1}``)."""
    counts = data.warning.number
    return {name.removeprefix("mjWARN_"): int(counts[int(w)])
            for name, w in mujoco.mjtWarning.__members__.items()
            if name != "mjNWARNING" and counts[int(w)]}

