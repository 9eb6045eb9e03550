"""Skipping collision detection in worlds whose robot cannot touch anything during the next tick.

In free flight nothing touches the floor, yet MuJoCo's collision detection costs ~20 % of each
physics step (the robot's collision geoms against the floor plane, every substep). A world whose
robot stays out of the floor's reach for the next control tick, by that bound, is stepped with
contacts disabled. No contact could have been found in it, so its result is bit-identical to
the full step's (``tests/test_contact_gate.py`` checks trajectories that crash into the floor).

The argument is a conservative bound:

- **reach** (once, from the model): no collidable point of the robot is further than this from
  the UAV body's origin, in any configuration. It follows from the triangle inequality along the
  kinematic tree: body offsets, hinge anchors, slide ranges, geom offsets, bounding spheres and
  contact margins.
- **fall** (per world and tick): the UAV's origin sinks at most ``max(-v_z, 0) T + a T^2 / 2``
  in the tick of length ``T``. Here ``a`` bounds its downward acceleration: gravity, plus all
  rotors at full thrust, plus every tendon at the structural load limit, over the UAV body's
  mass at its lightest under domain randomisation (~250 m/s^2, eight times what the rotors
  can do).

A world may skip contacts if ``z - reach - fall > floor + CLEARANCE``. The gate exists only in
scenes whose collidable geoms besides the robot are horizontal planes (the floor), without
explicit contact pairs, and whose robot cannot collide with itself. With any other obstacle
(aerial-grasp's table and cube) ``floor_gate`` returns None and every step detects contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from aecom_gym.kernels import kernel

CLEARANCE = 0.02  # m, on top of the bound


@dataclass(frozen=True)
class FloorGate:
    """``clear(z, vz)``: (N,) worlds whose robot cannot reach the floor in the next ``tick``."""

    reach: float  # m, collidable robot points from the UAV body origin, at most
    floor_z: float  # m, the highest floor plane
    max_accel: float  # m/s^2, bound on the UAV origin's downward acceleration
    tick: float  # s, physics time per gated step

    def clear(self, z: np.ndarray, vz: np.ndarray) -> np.ndarray:
        out = np.empty(len(z), dtype=bool)
        _clear(z, vz, self.tick, 0.5 * self.max_accel * self.tick**2,
               self.floor_z + self.reach + CLEARANCE, out)
        return out


@kernel
def _clear(z, vz, tick, accel_drop, lowest, out):
    """``out`` (N,): the UAV origin at height ``z`` falling at ``-vz`` stays above ``lowest``
    for ``tick`` s even at the bounding acceleration (``accel_drop`` m of fall from it)."""
    for n in range(z.shape[0]):
        out[n] = z[n] - (max(-vz[n], 0.0) * tick + accel_drop) > lowest


def floor_gate(model: mujoco.MjModel, uav_body: int, tick: float, *, uav_mass: float,
               max_thrust: float, tension_limit: float, n_tendons: int) -> FloorGate | None:
    """The gate for ``model`` (a free-flying robot rooted at ``uav_body``), or None where its
    scene has obstacles other than horizontal floor planes (see the module docstring).

    Args:
        tick: s of physics per gated step.
        uav_mass: kg, the lightest the UAV body can be (domain randomisation included).
        max_thrust: N per rotor (4 rotors). tension_limit: N per tendon, ``n_tendons`` of them.
    """
    collidable = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    robot = model.body_rootid[model.geom_bodyid] == model.body_rootid[uav_body]
    robot_geoms = np.flatnonzero(collidable & robot)
    if model.npair or _self_collidable(model, robot_geoms):
        return None
    others = np.flatnonzero(collidable & ~robot)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    floors = []
    for g in others:
        normal = data.geom_xmat[g].reshape(3, 3)[:, 2]
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE or normal[2] < 1 - 1e-12:
            return None
        floors.append(data.geom_xpos[g, 2])
    if not floors:
        return None
    accel = -model.opt.gravity[2] + (4 * max_thrust + n_tendons * tension_limit) / uav_mass
    return FloorGate(reach=_reach(model, uav_body, robot_geoms),
                     floor_z=float(max(floors)), max_accel=float(accel), tick=float(tick))


def _reach(model: mujoco.MjModel, uav_body: int, geoms: np.ndarray) -> float:
    """Largest distance from the UAV body origin to a collidable robot point, any pose."""
    bound = {uav_body: 0.0}  # body -> bound on |body origin - UAV origin|

    def body_bound(b: int) -> float:
        if b not in bound:
            parent = int(model.body_parentid[b])
            moves = 0.0
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
                    if not model.jnt_limited[j]:
                        return math.inf  # a slider without range can carry a geom anywhere
                    moves += float(np.abs(model.jnt_range[j]).max())
                else:  # a rotation about the anchor moves the origin by <= 2 |anchor|
                    moves += 2.0 * float(np.linalg.norm(model.jnt_pos[j]))
            bound[b] = body_bound(parent) + float(np.linalg.norm(model.body_pos[b])) + moves
        return bound[b]

    return max(body_bound(int(model.geom_bodyid[g])) + float(np.linalg.norm(model.geom_pos[g]))
               + float(model.geom_rbound[g]) + float(model.geom_margin[g]) for g in geoms)


def _self_collidable(model: mujoco.MjModel, geoms: np.ndarray) -> bool:
    t, a = model.geom_contype[geoms], model.geom_conaffinity[geoms]
    return bool(((t[:, None] & a[None, :]) | (t[None, :] & a[:, None])).any())
