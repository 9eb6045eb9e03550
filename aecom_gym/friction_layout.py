"""The layout the hole friction relies on: names, counts, and the checks that a model has it.

``aecom_gym.friction`` builds its capstan model on these: 4 tendons through 6 disks (5
sliding holes each), every disk on a two-hinge gimbal, and a fixed hole tendon over the
gimbals beyond each hole. A model that differs is refused with the element that differs.
"""

from __future__ import annotations

import mujoco
import numpy as np

NUM_TENDONS = 4
NUM_DISKS = 6  # hole 0 in the start disk ... hole 5 in the terminating disk (the anchor)
FRICTION_HOLES = NUM_DISKS - 1  # the anchor hole does not slide


def friction_tendon_name(tendon: int, hole: int) -> str:
    """Name of the tendon carrying the friction of ``tendon`` (1-4) at ``hole`` (0-4)."""
    return f"hole_friction_{tendon}_{hole}"


def named_ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: list[str]) -> np.ndarray:
    """Ids of the named objects of ``kind``; ValueError naming a missing one."""
    ids = np.array([mujoco.mj_name2id(model, kind, n) for n in names])
    if (ids < 0).any():
        raise ValueError(f"hole friction: no {names[int(np.argmin(ids))]!r} in the model")
    return ids


def gimbal_offsets(model: mujoco.MjModel, path_sites: np.ndarray,
                    gimbals: np.ndarray) -> np.ndarray:
    """(4, 5, 3) m: tendon i's hole on disk k + 1 in that disk's frame, from gimbal k + 1's
    pivot (``gimbals`` (5, 2): its x and y joint ids), after checking the layout
    ``aecom_gym.friction._world_jacobians`` relies on.

    Raises:
        ValueError: naming the gimbal whose layout differs.
    """
    out = np.empty((NUM_TENDONS, FRICTION_HOLES, 3))
    jtype, jbody, jpos, jaxis = model.jnt_type, model.jnt_bodyid, model.jnt_pos, model.jnt_axis
    site_pos, site_body = model.site_pos, model.site_bodyid
    for g, (jx, jy) in enumerate(gimbals, start=1):
        body = int(jbody[jx])
        holes, below = path_sites[:, g + 1], path_sites[:, g]
        local = site_pos[holes] - jpos[jx]
        ok = (jtype[jx] == jtype[jy] == mujoco.mjtJoint.mjJNT_HINGE and jy == jx + 1
              and jbody[jy] == body and np.array_equal(jpos[jx], jpos[jy])
              and np.array_equal(jaxis[jx], [1, 0, 0]) and np.array_equal(jaxis[jy], [0, 1, 0])
              and np.array_equal(model.body_quat[body], [1, 0, 0, 0])
              and (site_body[holes] == body).all()
              and (site_body[below] == model.body_parentid[body]).all()
              and _cross_layout(local) and _cross_layout(site_pos[below]))
        if not ok:
            raise ValueError(
                f"hole friction: gimbal {g} is not the layout the capstan Jacobians assume "
                "(hinges x then y at one pivot of an unrotated disk, tendon 1's and 3's holes "
                "on +x and -x, 2's and 4's on -y and +y)")
        out[:, g - 1] = local
    return out


def _cross_layout(p: np.ndarray) -> bool:
    """Whether holes ``p`` (4, 3) of one disk give its axes: 1 - 3 along +x, 4 - 2 along +y."""
    x, y = p[0] - p[2], p[3] - p[1]
    return bool(x[0] > 0 == x[1] == x[2] and y[1] > 0 == y[0] == y[2])


def coefficient_slots(model: mujoco.MjModel, friction_tendons: np.ndarray,
                       gimbals: np.ndarray) -> np.ndarray:
    """Indices into ``wrap_prm`` of the hole tendons' coefficients, in the order of
    ``aecom_gym.friction.capstan_refresh``, after checking each tendon's joints (``gimbals``
    (10,): the x and y joint ids of gimbals 1-5).

    Raises:
        ValueError: where a hole tendon is not the one ``add_hole_friction_tendons`` adds.
    """
    slots = []
    adrs, nums = model.tendon_adr, model.tendon_num
    wrap_type, wrap_objid = model.wrap_type, model.wrap_objid
    for i in range(NUM_TENDONS):
        for j in range(FRICTION_HOLES):
            t = int(friction_tendons[i, j])
            want = gimbals[2 * j:]  # gimbals j+1..5
            adr, num = int(adrs[t]), int(nums[t])
            wraps = slice(adr, adr + num)
            if (num != len(want) or (wrap_type[wraps] != mujoco.mjtWrap.mjWRAP_JOINT).any()
                    or not np.array_equal(wrap_objid[wraps], want)):
                raise ValueError(f"hole friction: {friction_tendon_name(i + 1, j)} is not "
                                 "add_hole_friction_tendons' fixed tendon")
            slots.extend(range(adr, adr + num))
    return np.array(slots)
