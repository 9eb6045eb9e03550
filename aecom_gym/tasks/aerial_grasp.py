"""AeCoM/aerial-grasp-v0: fly to an object on a table, grasp it with the gripper, lift it."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from aecom_gym.kernels import kernel
from aecom_gym.kernels.links import push_row
from aecom_gym.model import build_spec
from aecom_gym.tasks.base import Task
from aecom_gym.tasks.checks import number
from aecom_gym.tasks.state import WorldBatch, per_world

TABLE_HEIGHT = 0.5  # m, top surface
TABLE_HALF = (0.12, 0.12)  # m
OBJECT_HALF = 0.015  # m, a 30 mm cube
OBJECT_MASS = 0.03  # kg
REACH_SCALE = 0.05  # m: the reach term falls to 1/e at this grasp-point distance
GRASP_REWARD = 0.5  # per step with both fingers on the object
REWARDS = ("dense", "staged")
# the staged reward's geometry: the grasp point closes 4 mm above the cube's centre (the finger
# tips reach 13 mm below it, so they stay off the table), and approaches from 5 cm above it
STAGED_GRASP_Z = 0.004  # m
STAGED_APPROACH_Z = 0.05  # m
STAGED_XY_SCALE = 0.01  # m: at this horizontal error the goal is still 76 % (tanh 1) of the way up
STAGED_REACH_SCALE = 0.15  # m: the broad reach term is 0.76 at 3.7 cm from the goal, 0.5 at 8.2 cm
STAGED_ALIGN_SCALE = 0.02  # m: the align and close terms fall to 1/e here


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


@functools.lru_cache(maxsize=1)
def _finger_open() -> float:
    """m, the fingers' full opening: the finger joint's upper limit in the model."""
    return float(_grasp_model().joint("finger_left").range[1])


@dataclass
class GraspState(WorldBatch):
    object_xy: np.ndarray = per_world(2)  # m, where the table and object stand this episode
    held_time: np.ndarray = per_world()  # s, lifted and grasped without a break
    succeeded: np.ndarray = per_world(dtype=bool)
    # the object's motion capture: samples in flight (oldest first) and this step's standard
    # normal draw (the observation scales it by the noise's magnitude)
    object_samples: np.ndarray = per_world("latency_slots", 3)
    object_noise: np.ndarray = per_world(3)


class AerialGraspTask(Task):
    """Grasp the cube on the table and lift it; ``AerialGraspEnv``'s spec sheet.

    Args:
        object_range: m, the table's random horizontal offset, in [0, 0.5].
        lift_height: m, the lift that counts, in (0, 0.4].
        hold_time: s, held lifted for success, finite and >= 0.
        reward: ``"dense"`` (reach, grasp, lift) or ``"staged"`` (reach, align, close,
            grasp, lift: a broad reach towards a goal that sits 5 cm above the cube until the
            grasp point is over it, then aligned with open fingers, closed at the cube, held,
            lifted; ``staged_reward``'s docstring). The success criterion is the same.
    """

    fields = (("object_error", 3, 10.0), ("object_height", 1, 10.0), ("gripper", 1, 0.1))
    terms = ("reach", "grasp", "lift")
    measured = ("object_position", "finger_command")
    has_gripper = True
    default_action_mode = "arm+setpoint"
    State = GraspState

    def __init__(self, object_range: float = 0.2, lift_height: float = 0.1,
                 hold_time: float = 1.0, reward: str = "dense"):
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        self.reward_kind = reward
        self.terms = ("reach", "align", "close", "grasp", "lift") if reward == "staged" \
            else type(self).terms
        self.object_range = number("object_range", object_range, ge=0, le=0.5, unit="m")
        self.lift_height = number("lift_height", lift_height, gt=0, le=0.4, unit="m")
        self.hold_time = number("hold_time", hold_time, ge=0, unit="s")
        self.object_noise_std, self.object_latency_steps = 0.0, 0

    def use_motion_capture(self, noise_std: float, latency_steps: int) -> None:
        """Observe the object as motion capture does: ``latency_steps`` control steps old, with
        white noise of ``noise_std`` m per axis, drawn from the task's generator. The sim env
        sets these from its ``SensorNoise`` (``uav_position_std``, ``mocap_latency_steps``:
        the object carries markers like the UAV, in the same Vicon system); the real robot's
        object position is motion capture already, so there they stay 0 (exact). Before
        ``bind``.

        Raises:
            ValueError: a negative or non-finite magnitude.
        """
        self.object_noise_std = number("object_noise_std", noise_std, ge=0, unit="m")
        if int(latency_steps) != latency_steps or latency_steps < 0:
            raise ValueError(f"object latency must be a whole number of control steps >= 0, "
                             f"got {latency_steps!r}")
        self.object_latency_steps = int(latency_steps)

    def bind(self, ctx) -> None:
        self.ctx = ctx
        self.state = self.State.zeros(ctx.num_worlds,
                                      latency_slots=self.object_latency_steps + 1)

    def build_model(self) -> mujoco.MjModel:
        return _grasp_model().__copy__()

    def reset(self, w, setpoint, rng) -> None:
        st = self.state
        st.object_xy[w] = rng.uniform(-self.object_range, self.object_range, 2)
        st.held_time[w] = 0.0
        st.succeeded[w] = False
        # the link is full of the object at rest where place() puts it
        st.object_samples[w] = [*st.object_xy[w], TABLE_HEIGHT + OBJECT_HALF]
        st.object_noise[w] = 0.0

    def update(self, time, rngs, only=None):
        """Draw the next observation's motion-capture noise (none while it is off, so
        ``sensor_noise=False`` leaves the task's generator as it was)."""
        if self.object_noise_std > 0:
            noise = self.state.object_noise
            for w in range(len(rngs)) if only is None else (only,):
                rngs[w].standard_normal(out=noise[w])
        return None

    def place(self, w, model, data) -> None:
        xy = self.state.object_xy[w]
        model.geom_pos[model.geom("table").id, :2] = xy
        adr = int(model.joint("object").qposadr[0])
        data.qpos[adr:adr + 3] = [*xy, TABLE_HEIGHT + OBJECT_HALF]
        gripper = model.actuator("gripper")
        data.ctrl[gripper.id] = gripper.ctrlrange[1]  # open

    def observation(self, view) -> np.ndarray:
        """The object as motion capture sees it (``object_latency_steps`` steps old, noisy;
        each call advances the link), the fingers as the robot reports them: commanded (the
        reward reads the true opening)."""
        st = self.state
        out = np.empty((self.ctx.num_worlds, 5))
        _observation(st.object_samples, view.object_position, st.object_noise,
                     self.object_noise_std, view.estimate.tip_world_imu_pcc,
                     view.finger_command, out)
        return out

    def reward(self, view) -> dict[str, np.ndarray]:
        st = self.state
        t = np.empty((5, self.ctx.num_worlds))  # reach, grasp, lift, grasped, lift fraction
        _dense_terms(view.grasp_position, view.object_position, view.finger_contacts,
                     self.lift_height, self.hold_time, self.ctx.dt, st.held_time, st.succeeded,
                     t)
        if self.reward_kind == "staged":
            return staged_reward(view.grasp_position, view.object_position,
                                 view.finger_opening / _finger_open(), t[3], t[4])
        return {"reach": t[0], "grasp": t[1], "lift": t[2]}

    def info(self, view) -> dict[str, np.ndarray]:
        obj, n = view.object_position, self.ctx.num_worlds
        grasped, height = np.empty(n, dtype=bool), np.empty(n)
        _info_terms(view.finger_contacts, obj, grasped, height)
        return {"is_success": self.state.succeeded.copy(), "grasped": grasped,
                "object_height": height, "object_position": obj}

    def markers(self, view):
        above = view.object_position[0] + np.array([0.0, 0.0, 0.05])
        return [(mujoco.mjtGeom.mjGEOM_SPHERE, [0.006, 0, 0], above, [0.1, 0.9, 0.1, 1])]


def staged_reward(grasp: np.ndarray, obj: np.ndarray, opening: np.ndarray, grasped: np.ndarray,
                  lifted: np.ndarray) -> dict[str, np.ndarray]:
    """The staged grasp reward, each term per step and in [0, 1] (grasp and lift in [0, 2]).

    The goal of the grasp point is ``STAGED_GRASP_Z`` above the cube's centre once it is over
    the cube, and ``STAGED_APPROACH_Z`` higher while it is not (blended by ``tanh`` of the
    horizontal error over ``STAGED_XY_SCALE``), so descending is rewarded only from above.
    With ``d`` the distance to that goal and ``o`` the finger opening over its range:

    ==========  =======================================================================
    reach       ``1 - tanh(d / 0.15 m)``: a gradient from anywhere in the set-point range
    align       ``o exp(-(d / 0.02 m)^2)``: at the goal with the fingers open
    close       ``(1 - o) exp(-(d / 0.02 m)^2)``: at the goal with the fingers closed
    grasp       2 while both fingers touch the cube
    lift        ``2 clip(h / lift_height, 0, 1)`` while grasped
    ==========  =======================================================================

    Args:
        grasp: (N, 3) m, the grasp point. obj: (N, 3) m, the cube's centre.
        opening: (N,) the finger opening over its range (0 closed, 1 open).
        grasped: (N,) 1 (or True) where both fingers touch the cube, else 0.
        lifted: (N,) the cube's height over the lift height, clipped to [0, 1].
    """
    out = np.empty((3, len(grasp)))
    _staged_shape(np.ascontiguousarray(grasp, dtype=float), np.ascontiguousarray(obj, float),
                  np.ascontiguousarray(opening, dtype=float), out)
    reach, align, close = out
    return {"reach": reach, "align": align, "close": close, "grasp": 2.0 * grasped,
            "lift": 2.0 * grasped * lifted}


# transcendental functions in kernels, not numpy: numpy's exp and tanh take a SIMD path chosen
# by the CPU (AVX-512 or not) that rounds differently, and a reward should not depend on the host


@kernel
def _dense_terms(grasp, obj, contacts, lift_height, hold_time, dt, held_time, succeeded, out):
    """The dense reward's terms into ``out`` (5, N): reach ``exp(-(d / REACH_SCALE)^2)`` of
    the grasp point's distance ``d`` from the object, grasp ``GRASP_REWARD`` while both
    fingers touch it, lift (its height over ``lift_height``, clipped to [0, 1], while grasped);
    then whether it is grasped (1 or 0) and the clipped lift fraction. Advances the time the
    object has been held lifted and the success flags (N,), in place."""
    scale2 = REACH_SCALE**2
    for n in range(grasp.shape[0]):
        g0, g1, g2 = grasp[n, 0] - obj[n, 0], grasp[n, 1] - obj[n, 1], grasp[n, 2] - obj[n, 2]
        grasped, height = _grasp_of(contacts, obj, n)
        lifted = grasped and height >= lift_height
        held_time[n] = held_time[n] + dt if lifted else 0.0
        if lifted and held_time[n] >= hold_time - 1e-9:
            succeeded[n] = True
        lift = min(max(height / lift_height, 0.0), 1.0)
        out[0, n] = math.exp(-(g0 * g0 + g1 * g1 + g2 * g2) / scale2)
        out[1, n] = GRASP_REWARD if grasped else 0.0
        out[2, n] = lift if grasped else 0.0
        out[3, n] = 1.0 if grasped else 0.0
        out[4, n] = lift


@kernel
def _info_terms(contacts, obj, grasped, height):
    """``grasped`` (N,) whether both fingers touch the object (``contacts`` (N, 2)) and
    ``height`` (N,) m of the object's centre ``obj`` (N, 3) over its rest on the table."""
    for n in range(obj.shape[0]):
        grasped[n], height[n] = _grasp_of(contacts, obj, n)


@kernel
def _grasp_of(contacts, obj, n):
    """World ``n``'s (grasped, height): whether both fingers touch the object (``contacts``
    (N, 2)), and m of the object's centre ``obj`` (N, 3) over its rest on the table; the one
    definition the reward and the info share."""
    return contacts[n, 0] > 0 and contacts[n, 1] > 0, obj[n, 2] - TABLE_HEIGHT - OBJECT_HALF


@kernel
def _observation(samples, position, noise, noise_std, tip_estimate, finger_command, out):
    """``out`` (N, 5): the measured object less the IMU-PCC tip estimate (m, world), its
    height over the table (m), the commanded finger opening (m). The measured object is the
    oldest sample of each world's latency link ``samples`` (N, slots, 3), into which its true
    ``position`` (N, 3) is pushed (in place), plus ``noise_std`` m times the draw ``noise``
    (N, 3)."""
    for n in range(samples.shape[0]):
        push_row(samples[n], position[n])
        for i in range(3):
            measured = samples[n, 0, i] + noise[n, i] * noise_std
            out[n, i] = measured - tip_estimate[n, i]
            if i == 2:
                out[n, 3] = measured - TABLE_HEIGHT - OBJECT_HALF
        out[n, 4] = finger_command[n]


@kernel
def _staged_shape(grasp, obj, opening, out):
    """``staged_reward``'s reach, align and close terms into ``out`` (3, N)."""
    for n in range(grasp.shape[0]):
        gx, gy, gz = obj[n, 0] - grasp[n, 0], obj[n, 1] - grasp[n, 1], obj[n, 2] - grasp[n, 2]
        xy = math.hypot(gx, gy)
        goal_z = STAGED_GRASP_Z + STAGED_APPROACH_Z * math.tanh(xy / STAGED_XY_SCALE)
        d = math.sqrt(xy * xy + (gz + goal_z) ** 2)
        o = min(max(opening[n], 0.0), 1.0)
        near = math.exp(-(d / STAGED_ALIGN_SCALE) ** 2)
        out[0, n] = 1.0 - math.tanh(d / STAGED_REACH_SCALE)
        out[1, n] = o * near
        out[2, n] = (1.0 - o) * near
