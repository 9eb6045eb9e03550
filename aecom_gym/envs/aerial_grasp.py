"""AeCoM/aerial-grasp-v0: fly to an object on a table, grasp it with the gripper, lift it."""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from aecom_gym.envs.base import AecomEnv
from aecom_gym.model import build_spec

TABLE_HEIGHT = 0.5  # m, top surface
TABLE_HALF = (0.12, 0.12)  # m
OBJECT_HALF = 0.015  # m, a 30 mm cube
OBJECT_MASS = 0.03  # kg


@functools.lru_cache(maxsize=1)
def _grasp_model() -> mujoco.MjModel:
    spec = build_spec()
    world = spec.worldbody
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[*TABLE_HALF, TABLE_HEIGHT / 2], pos=[0.0, 0.0, TABLE_HEIGHT / 2],
                   rgba=[0.55, 0.4, 0.3, 1], contype=1, conaffinity=2, friction=[1.0, 0.01, 0.001])
    obj = world.add_body(name="object", pos=[0.0, 0.0, TABLE_HEIGHT + OBJECT_HALF])
    obj.add_freejoint(name="object")
    obj.add_geom(name="object", type=mujoco.mjtGeom.mjGEOM_BOX, size=[OBJECT_HALF] * 3,
                 mass=OBJECT_MASS, rgba=[0.2, 0.5, 0.9, 1], contype=1, conaffinity=3,
                 condim=4, friction=[1.2, 0.02, 0.001], solref=[0.004, 1.0])
    # one contact sensor per finger (number of finger-object contacts found): the grasp check
    # reads sensordata, which the vector env's batched physics returns for every world
    for side in ("left", "right"):
        spec.add_sensor(name=f"finger_{side}_on_object", type=mujoco.mjtSensor.mjSENS_CONTACT,
                        objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=f"finger_{side}_collision",
                        reftype=mujoco.mjtObj.mjOBJ_GEOM, refname="object", intprm=[1, 0, 1])
    for key in spec.keys:  # the object's free joint comes last in qpos
        key.qpos = np.concatenate([key.qpos, [0.0, 0.0, TABLE_HEIGHT + OBJECT_HALF, 1, 0, 0, 0]])
        key.qvel = np.concatenate([key.qvel, np.zeros(6)])
    return spec.compile()


class AerialGraspEnv(AecomEnv):
    """Fly to an object on a table, close the gripper on it and lift it.

    The paper's aerial grasping experiment (Sec. V-D). A 30 mm, 30 g cube sits on a table
    (top at 0.5 m) placed at a random horizontal offset of up to ``object_range`` m from the
    start. The UAV starts hovering at 1 m. The gripper's two fingers and the cube make real
    MuJoCo contact (friction cones): the cube only rises if it is squeezed.

    **Action** (float32, [-1, 1], clipped; default mode ``arm+setpoint``): 3 set-point offsets
    (+-0.5 m), 4 tendon servo goals, then the gripper (-1 closed, +1 open).

    **Observation**: common layout, then

    ==============  ====  ===========================================================
    object_error    3     object centre minus the IMU-PCC tip estimate, world (m)
    object_height   1     object height above the table top (m)
    gripper         1     finger opening (m)
    ==============  ====  ===========================================================

    then the previous action.

    **Reward**: ``reach = exp(-(d / 0.05 m)^2)`` with d the grasp point to object distance;
    ``grasp = 0.5`` while both fingers touch the object; ``lift = clip(h / lift_height, 0, 1)``
    with h the object's height above the table (only while grasped); shared ``slack``,
    ``action_rate``, ``hover`` terms.

    **Success** (``info["is_success"]``): the object has been ``lift_height`` above the table
    and grasped for ``hold_time`` s.

    **Episode end**: as hover-bend (crash, structural limit, divergence); truncated at 750
    steps (15 s). Success does not end the episode.

    **Arguments**: ``object_range`` (m, 0.2), ``lift_height`` (m, 0.1), ``hold_time`` (s, 1.0);
    all of ``AecomEnv``'s.

    **Version history**: v0: initial release.
    """

    task_fields = (("object_error", 3, 10.0), ("object_height", 1, 10.0), ("gripper", 1, 0.1))
    has_gripper = True
    task_state = ("_held_time", "_succeeded")

    def __init__(self, object_range: float = 0.2, lift_height: float = 0.1,
                 hold_time: float = 1.0, action_mode: str = "arm+setpoint", num_worlds: int = 1,
                 **kwargs):
        if not 0 <= object_range <= 0.5:
            raise ValueError(f"object_range must be in [0, 0.5] m, got {object_range!r}")
        if not 0 < lift_height <= 0.4:
            raise ValueError(f"lift_height must be in (0, 0.4] m, got {lift_height!r}")
        if not hold_time >= 0:
            raise ValueError(f"hold_time must be >= 0 s, got {hold_time!r}")
        self.object_range, self.lift_height, self.hold_time = object_range, lift_height, hold_time
        self._held_time = np.zeros(num_worlds)
        self._succeeded = np.zeros(num_worlds, dtype=bool)
        super().__init__(action_mode=action_mode, num_worlds=num_worlds, **kwargs)
        m = self.model
        self._table_geom = m.geom("table").id
        self._object_body = m.body("object").id
        self._object_qpos = int(m.joint("object").qposadr[0])
        self._finger_qpos = int(m.joint("finger_left").qposadr[0])
        s = self.robot.ids.sensor
        self._finger_contacts = np.array([s["finger_left_on_object"].start,
                                          s["finger_right_on_object"].start])

    def _build_model(self) -> mujoco.MjModel:
        return _grasp_model().__copy__()

    def _task_reset(self, w, data, rng) -> None:
        xy = rng.uniform(-self.object_range, self.object_range, 2)
        self.models[w].geom_pos[self._table_geom, :2] = xy
        data.qpos[self._object_qpos:self._object_qpos + 3] = [*xy, TABLE_HEIGHT + OBJECT_HALF]
        data.ctrl[self.robot.ids.gripper_actuator] = self.robot.params.gripper_range[1]
        self._held_time[w] = 0.0
        self._succeeded[w] = False

    def object_positions(self) -> np.ndarray:
        """(N, 3) m, each world's object centre."""
        return self.physics.xpos[:, self._object_body].copy()

    def object_position(self) -> np.ndarray:
        """(3,) m, world 0's object centre."""
        return self.object_positions()[0]

    def _grasped(self) -> np.ndarray:
        """(N,) whether both fingers touch the object."""
        return (self.physics.sensordata[:, self._finger_contacts] > 0).all(axis=1)

    def _object_height(self, obj: np.ndarray) -> np.ndarray:
        return obj[:, 2] - TABLE_HEIGHT - OBJECT_HALF

    def _task_observation(self, est) -> np.ndarray:
        obj = self.object_positions()
        return np.concatenate([obj - est.tip_world_imu_pcc, self._object_height(obj)[:, None],
                               self.physics.qpos[:, self._finger_qpos, None]], axis=1)

    def _reward_terms(self, est) -> dict[str, np.ndarray]:
        obj = self.object_positions()
        gap = self.physics.site_xpos[:, self.robot.ids.grasp_site] - obj
        dist2 = (gap * gap).sum(axis=1)
        grasped = self._grasped()
        height = self._object_height(obj)
        lifted = grasped & (height >= self.lift_height)
        self._held_time = np.where(lifted, self._held_time + self.dt, 0.0)
        self._succeeded |= lifted & (self._held_time >= self.hold_time - 1e-9)
        return {
            "reach": np.exp(-dist2 / 0.05**2),
            "grasp": 0.5 * grasped,
            "lift": np.where(grasped, np.clip(height / self.lift_height, 0.0, 1.0), 0.0),
            **self._common_terms(),
        }

    def _task_info(self, est) -> dict[str, np.ndarray]:
        obj = self.object_positions()
        return {"is_success": self._succeeded.copy(), "grasped": self._grasped(),
                "object_height": self._object_height(obj), "object_position": obj}

    def _render_markers(self):
        above = self.object_position() + np.array([0.0, 0.0, 0.05])
        return [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.006, 0, 0], above, [0.1, 0.9, 0.1, 1])]
