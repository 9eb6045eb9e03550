"""``SimView``: the sim plant's ``TaskView``, ground truth read lazily from the batched physics.

Each reading is computed on first use in a step and then kept, so a task pays only for what it
reads. Names of scene elements follow one convention: a body ``object`` (and its free joint)
for a task's object, contact sensors ``finger_left_on_object`` / ``finger_right_on_object``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from aecom_gym.kernels import kernel
from aecom_gym.kernels.quat import mat_t_vec
from aecom_gym.model import RobotIds
from aecom_gym.tasks.observation import ArmEstimate

#: fraction of a limited joint's range beyond either end at which the physics counts as
#: diverged (``SceneIds.limited_lo`` / ``limited_hi``)
DIVERGED_MARGIN = 0.25


class _once:  # noqa: N801 - a decorator, named as the functools one it replaces
    """``functools.cached_property`` without its lock (Python 3.11's takes an ``RLock`` on
    every first access, a third of a microsecond a reading): a view lives within one step of
    one thread."""

    def __init__(self, compute):
        self.compute, self.__doc__ = compute, compute.__doc__

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, view, owner=None):
        if view is None:
            return self
        value = view.__dict__[self.name] = self.compute(view)  # shadows this descriptor
        return value


def adjacent_columns(indices) -> slice | np.ndarray:
    """The columns ``indices`` (ascending ints) as a slice where they are adjacent, else as an
    index array: a slice reads a view and writes in place, cheaper each step than fancy
    indexing, which copies on reading."""
    idx = np.asarray(indices, dtype=int)
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class SceneIds:
    """Ids of the scene elements a view reads, resolved once per model (-1: absent)."""

    def __init__(self, model: mujoco.MjModel, ids: RobotIds):
        self.robot = ids
        self.object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
        self.finger_qpos = int(model.joint("finger_left").qposadr[0])
        s = ids.sensor
        self.finger_contacts = (  # the two sensors' columns of sensordata
            adjacent_columns([s["finger_left_on_object"].start,
                              s["finger_right_on_object"].start])
            if "finger_left_on_object" in s else None)
        # the limited hinges and slides, with their ranges widened by DIVERGED_MARGIN of the
        # width on each side: MuJoCo's soft limits yield by far less, so a joint beyond this
        # is physics that is blowing up while still finite
        limited = [j for j in range(model.njnt) if model.jnt_limited[j]
                   and int(model.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE,
                                                  mujoco.mjtJoint.mjJNT_SLIDE)]
        self.limited_qpos = model.jnt_qposadr[limited].copy()
        lo, hi = model.jnt_range[limited].T
        self.limited_lo = lo - DIVERGED_MARGIN * (hi - lo)
        self.limited_hi = hi + DIVERGED_MARGIN * (hi - lo)


class SimView:
    """One step's ``TaskView`` of the sim's N worlds (``aecom_gym.tasks.base.TaskView``)."""

    def __init__(self, physics, scene: SceneIds, time: np.ndarray, setpoint: np.ndarray,
                 estimate: ArmEstimate | None):
        self._ph, self._ids = physics, scene
        self.time, self.setpoint, self.estimate = time, setpoint, estimate

    @_once
    def uav_position(self) -> np.ndarray:
        return self._ph.qpos[:, self._ids.robot.root_position]

    @_once
    def tip_position(self) -> np.ndarray:
        return self._ph.site_xpos[:, self._ids.robot.tip_site]

    @_once
    def tip_rotation(self) -> np.ndarray:
        return self._ph.site_xmat[:, self._ids.robot.tip_site].reshape(-1, 3, 3)

    @_once
    def arm_base_position(self) -> np.ndarray:
        return self._ph.site_xpos[:, self._ids.robot.arm_base_site]

    @_once
    def arm_base_rotation(self) -> np.ndarray:
        return self._ph.site_xmat[:, self._ids.robot.arm_base_site].reshape(-1, 3, 3)

    @_once
    def tip_in_base(self) -> np.ndarray:
        out = np.empty((len(self.time), 3))
        _in_frame(self.tip_position, self.arm_base_position,
                  self._ph.site_xmat[:, self._ids.robot.arm_base_site], out)
        return out

    @_once
    def grasp_position(self) -> np.ndarray:
        return self._ph.site_xpos[:, self._ids.robot.grasp_site]

    @_once
    def object_position(self) -> np.ndarray:
        if self._ids.object_body < 0:
            raise AttributeError("this scene has no body named 'object'")
        return self._ph.xpos[:, self._ids.object_body].copy()

    @_once
    def finger_opening(self) -> np.ndarray:
        return self._ph.qpos[:, self._ids.finger_qpos]

    @_once
    def finger_command(self) -> np.ndarray:
        return self._ph.ctrl[:, self._ids.robot.gripper_actuator].copy()

    @_once
    def finger_contacts(self) -> np.ndarray:
        if self._ids.finger_contacts is None:
            raise AttributeError("this scene has no finger contact sensors")
        return self._ph.sensordata[:, self._ids.finger_contacts]


@kernel
def _in_frame(point, origin, xmat, out):
    """``out`` (N, 3): each ``point`` (N, 3) in the frame at ``origin`` (N, 3) with rotation
    ``xmat`` (N, 9, row-major; world), ``R^T (point - origin)``."""
    d = np.empty(3)
    for n in range(point.shape[0]):
        for i in range(3):
            d[i] = point[n, i] - origin[n, i]
        mat_t_vec(xmat[n], d, out[n])
