"""Tendon friction in the disk holes: a capstan model on MuJoCo's tendon friction loss.

Each tendon passes through a hole in each of the 6 disks. Where the tendon changes direction
by the wrap angle ``theta_j`` at hole ``j``, it presses on the hole's edge and the capstan
(Euler-Eytelwein) law bounds the tension drop across the hole while the tendon slides:
``T_out = T_in exp(-mu theta_j)``. Summed over the holes, the tension reaching the arm's tip
is ``T_spool exp(-mu Theta)`` when the spool pulls in, where ``Theta`` is the total wrap angle
(about the arm's bending angle), and it is larger than ``T_spool`` when the spool pays out.

How it is simulated. MuJoCo's ``frictionloss`` on the tendon itself would be the wrong
element: it acts on the tendon's total length (the rope's stretch), adds the same force at
the spool and at the arm, and is a constant, not proportional to tension. Here each hole ``j``
of tendon ``i`` has a tendon ``hole_friction_i_j`` whose length rate is the rate at which the
rope slides through the hole: that of ``L_ij``, the rope's path from hole ``j`` to the
terminating disk. A friction-loss force ``f_j`` on it changes the tension of every segment
beyond hole ``j`` by ``-f_j``, with the reaction on disk ``j``: the spool segment carries the
rope's spring tension ``T = k (L - L0)``, the segments down the arm ``T - sum f``. MuJoCo's
friction-loss constraint (one solver row per hole) gives stiction and sliding; its bound is
set before every physics step (``FrictionalPhysics``) from the tension, the wrap angles and
the sliding directions of the last step. Where the rope is drawn towards the spool through
hole ``j``:

    F_j = T (exp(-mu Theta_<j) - exp(-mu Theta_<=j)),    sum_j F_j = T (1 - exp(-mu Theta))

and where it is drawn out, ``F_j = T (exp(mu Theta_<=j) - exp(mu Theta_<j))``, summing to
``T (exp(mu Theta) - 1)``: the capstan law both ways. A slack tendon has no friction.

The hole tendons are *fixed* tendons over gimbals ``j + 1`` to 5 whose coefficients, the
Jacobian ``dL_ij / dq`` (segment ``k``, disk ``k`` to ``k + 1``, moves with gimbal ``k + 1`` only),
are rewritten at every refresh: a spatial tendon's row with its Jacobian held for the tick, for
~13 % less per physics step (docs/model.md). Compiled with the straight arm's coefficients,
MuJoCo's constraint softness (``tendon_invweight0``) is the spatial path's. Wrap angles, bounds
and Jacobians are kernels (``aecom_gym.kernels``, the same scalar code for each listed world)
of the site positions (each disk's frame from its four holes), the tendon lengths and the hole
tendons' velocities.

What the load cells read. They sit at the spools, so they measure the spool segment, which is
the rope's spring tension: ``aecom_gym.tendons.rope_tension`` and ``info["tension"]`` remain
exactly what a load cell reads. The arm sees less while the spool pulls and more while it
pays out; that difference is the friction error of a tension-based estimate.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from aecom_gym.friction_layout import (
    FRICTION_HOLES,
    NUM_DISKS,
    NUM_TENDONS,
    coefficient_slots,
    friction_tendon_name,
    gimbal_offsets,
    named_ids,
)
from aecom_gym.kernels import kernel
from aecom_gym.kernels.quat import cross
from aecom_gym.tendons import rope_tension

__all__ = ["COEFFICIENT", "FRICTION_HOLES", "MIN_BOUND", "NUM_DISKS", "NUM_TENDONS",
           "CapstanFriction", "FrictionalPhysics", "ModelViews", "add_hole_friction_tendons",
           "capstan_refresh", "friction_tendon_name", "step_with_friction",
           "with_hole_friction"]

COEFFICIENT = "hole_friction"  # the <custom><numeric> holding mu
#: N per hole: bounds below this are 0, so an arm swaying by a degree or two in flight adds no
#: solver rows; together < 0.025 N per tendon, half the load cells' 0.05 N noise
MIN_BOUND = 0.005
#: coefficients of the 20 hole tendons: hole j's spans gimbals j+1..5, 2 angles each
NUM_COEFFICIENTS = NUM_TENDONS * sum(2 * (FRICTION_HOLES - j) for j in range(FRICTION_HOLES))


def add_hole_friction_tendons(spec: mujoco.MjSpec) -> None:
    """Add the 4 x 5 hole tendons to ``spec``: fixed tendons over the angles of gimbals
    ``j + 1`` to 5 (hole ``j`` to the terminating disk), no spring, friction loss 0 until
    ``CapstanFriction`` sets it, invisible (group 5).

    Their coefficients are the straight arm's ``dL_ij / dq`` (the hole's offset from its
    gimbal's pivot, ``(y, -x)`` for the x and y hinges), so that MuJoCo's ``tendon_invweight0``
    is the straight spatial path's; ``CapstanFriction`` overwrites them at every refresh.
    """
    for i in range(1, NUM_TENDONS + 1):
        for j in range(FRICTION_HOLES):
            # impedance 0.999 (MuJoCo's default 0.9 left the slowly sliding distal holes in the
            # soft constraint's viscous range at 10-50 % of their bound)
            tendon = spec.add_tendon(name=friction_tendon_name(i, j), group=5,
                                     solimp_friction=[0.999, 0.999, 0.001, 0.5, 2.0])
            for g in range(j + 1, NUM_DISKS):
                offset = spec.site(f"hole_{i}_{g}").pos - spec.joint(f"gimbal_{g}_x").pos
                tendon.wrap_joint(f"gimbal_{g}_x", float(offset[1]))
                tendon.wrap_joint(f"gimbal_{g}_y", float(-offset[0]))


@kernel
def wrap_angles_kernel(site_xpos, path_sites, out):
    """Fill ``out`` (N, 4, 5) rad with the wrap angles of N worlds from their site positions
    ``site_xpos`` (N, nsite, 3) m (``CapstanFriction.wrap_angles``; ``path_sites`` as there)."""
    for n in range(out.shape[0]):
        _world_wrap_angles(site_xpos[n], path_sites, out[n])


@kernel
def _world_wrap_angles(xpos, path_sites, theta):
    """One world's (4, 5) wrap angles into ``theta``: the angle between the unit segments on
    either side of holes 0-4; all 0 where a segment has no length (sites at 0: a model whose
    kinematics have not run yet)."""
    before, after = np.empty(3), np.empty(3)
    for i in range(path_sites.shape[0]):
        for s in range(path_sites.shape[1] - 1):  # spool->hole 0, hole 0->1, ..., 4->5
            if _unit_difference(xpos, path_sites[i, s + 1], path_sites[i, s], after) == 0.0:
                theta[:, :] = 0.0
                return
            if s > 0:
                cos = before[0] * after[0] + before[1] * after[1] + before[2] * after[2]
                if cos > 1.0:  # comparisons, not min/max: a NaN stays NaN, as in numpy
                    cos = 1.0
                if cos < -1.0:
                    cos = -1.0
                theta[i, s - 1] = math.acos(cos)
            before, after = after, before


@kernel
def capstan_refresh(worlds, site_xpos, ten_length, ten_velocity, mu, stiffness, path_sites,
                    offsets, tendons, friction_tendons, rest_length, bounds, coefficients):
    """Fill the bounds and the hole tendons' coefficients of the n listed worlds
    (``CapstanFriction.bounds``, ``CapstanFriction.apply``).

    Args:
        worlds: (n,) int, rows of the next three arrays.
        site_xpos: (N, nsite, 3) m; ten_length: (N, ntendon) m; ten_velocity: (N, ntendon) m/s.
        mu: (n,) friction coefficients; stiffness: (n, 4) N/m, the four ropes' (row k: world
            ``worlds[k]``'s).
        path_sites, offsets, tendons, friction_tendons, rest_length: ``CapstanFriction``'s.
        bounds: (n, 4, 5) out, N.
        coefficients: (n, NUM_COEFFICIENTS) out, m/rad: tendon (i, j)'s, i then j, in the
            order of its joints (gimbal j+1 x, y, ..., gimbal 5 x, y).
    """
    n_worlds = worlds.shape[0]
    if mu.shape[0] != n_worlds or stiffness.shape[0] != n_worlds \
            or bounds.shape[0] != n_worlds or coefficients.shape[0] != n_worlds:
        raise ValueError("capstan_refresh: mu, stiffness and the outputs need a row per world")
    jac = np.empty((NUM_TENDONS, FRICTION_HOLES, 2))
    scratch = np.empty((7, 3))
    for n in range(n_worlds):
        w = worlds[n]
        if w < 0 or w >= site_xpos.shape[0]:
            raise IndexError("capstan_refresh: a listed world is outside the state arrays")
        _world_refresh(site_xpos[w], ten_length[w], ten_velocity[w], mu[n], stiffness[n],
                       path_sites, offsets, tendons, friction_tendons, rest_length, bounds[n],
                       coefficients[n], jac, scratch)


@kernel
def capstan_apply(w, site_xpos, ten_length, ten_velocity, numeric, coefficient_adr,
                  tendon_stiffness, path_sites, offsets, tendons, friction_tendons, rest_length,
                  slots, frictionloss, wrap_prm):
    """``capstan_refresh`` of world ``w`` written into its model: its coefficient
    ``numeric[coefficient_adr]`` and its ropes' ``tendon_stiffness`` in, the bounds into
    ``frictionloss`` (the model's ``tendon_frictionloss``) and the coefficients into
    ``wrap_prm`` at ``slots`` (``CapstanFriction.coefficient_slots``)."""
    if w < 0 or w >= site_xpos.shape[0]:
        raise IndexError("capstan_apply: the world is outside the state arrays")
    k = np.empty(NUM_TENDONS)
    for i in range(NUM_TENDONS):
        k[i] = tendon_stiffness[tendons[i]]
    bounds = np.empty((NUM_TENDONS, FRICTION_HOLES))
    coefficients = np.empty(slots.shape[0])
    _world_refresh(site_xpos[w], ten_length[w], ten_velocity[w], numeric[coefficient_adr], k,
                   path_sites, offsets, tendons, friction_tendons, rest_length, bounds,
                   coefficients, np.empty((NUM_TENDONS, FRICTION_HOLES, 2)), np.empty((7, 3)))
    for i in range(NUM_TENDONS):
        for j in range(FRICTION_HOLES):
            frictionloss[friction_tendons[i, j]] = bounds[i, j]
    for c in range(slots.shape[0]):
        wrap_prm[slots[c]] = coefficients[c]


@kernel
def _world_refresh(xpos, length, velocity, mu, k, path_sites, offsets, tendons,
                   friction_tendons, rest_length, bounds, coefficients, jac, scratch):
    """One world's (4, 5) ``bounds`` and (NUM_COEFFICIENTS,) ``coefficients``."""
    _world_bounds(xpos, length, velocity, mu, k, path_sites, tendons, friction_tendons,
                  rest_length, bounds)
    _world_jacobians(xpos, path_sites, offsets, jac, scratch)
    c = 0
    for i in range(NUM_TENDONS):
        for j in range(FRICTION_HOLES):
            for g in range(j, FRICTION_HOLES):  # the path beyond hole j: segments j..4
                coefficients[c] = jac[i, g, 0]
                coefficients[c + 1] = jac[i, g, 1]
                c += 2


@kernel
def _world_jacobians(xpos, path_sites, offsets, jac, scratch):
    """One world's (4, 5, 2) ``jac[i, k]``: d(length of tendon i's segment from disk k to disk
    k + 1) / d(gimbal k + 1's x and y angles), m/rad; the straight arm's where a segment has
    no length (sites at 0: kinematics not run yet).

    Gimbal k + 1's x hinge turns about disk k's x axis, its y hinge about disk k + 1's y axis
    (x is applied first); a hole p on disk k + 1 moves by ``axis x (p - pivot)``, and the
    segment's length by that along the segment's direction ``u``. Each disk's frame comes from
    its holes: tendon 1 at +x, 3 at -x, 2 at -y, 4 at +y (``CapstanFriction`` checks it).
    """
    ax, ex, ey, ez, u, r, t = (scratch[0], scratch[1], scratch[2], scratch[3], scratch[4],
                               scratch[5], scratch[6])
    degenerate = False
    for k in range(FRICTION_HOLES):
        near, far = k + 1, k + 2  # columns of path_sites: holes on disk k and on disk k + 1
        sizes = (_unit_difference(xpos, path_sites[0, near], path_sites[2, near], ax),
                 _unit_difference(xpos, path_sites[0, far], path_sites[2, far], ex),
                 _unit_difference(xpos, path_sites[3, far], path_sites[1, far], ey))
        degenerate |= sizes[0] == 0.0 or sizes[1] == 0.0 or sizes[2] == 0.0
        cross(ex, ey, ez)
        for i in range(NUM_TENDONS):
            degenerate |= _unit_difference(xpos, path_sites[i, far], path_sites[i, near],
                                           u) == 0.0
            for c in range(3):  # the hole on disk k + 1 from the pivot, in the world
                r[c] = (ex[c] * offsets[i, k, 0] + ey[c] * offsets[i, k, 1]
                        + ez[c] * offsets[i, k, 2])
            cross(ax, r, t)
            jac[i, k, 0] = u[0] * t[0] + u[1] * t[1] + u[2] * t[2]
            cross(ey, r, t)
            jac[i, k, 1] = u[0] * t[0] + u[1] * t[1] + u[2] * t[2]
    if degenerate:  # the straight arm's (u = z, hinge axes x and y)
        for i in range(NUM_TENDONS):
            for k in range(FRICTION_HOLES):
                jac[i, k, 0] = offsets[i, k, 1]
                jac[i, k, 1] = -offsets[i, k, 0]


@kernel
def _unit_difference(xpos, head, tail, out):
    """``out`` = the unit vector from site ``tail`` to site ``head``; returns the distance
    (m; 0 leaves ``out`` at 0)."""
    for c in range(3):
        out[c] = xpos[head, c] - xpos[tail, c]
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    if norm > 0.0:
        for c in range(3):  # divide (not multiply by 1 / norm): the numpy it replaced rounded so
            out[c] /= norm
    return norm


@kernel
def _world_bounds(xpos, length, velocity, mu, k, path_sites, tendons, friction_tendons,
                  rest_length, f):
    """One world's (4, 5) bounds into ``f`` (the wrap angles first, then the capstan drops)."""
    _world_wrap_angles(xpos, path_sites, f)
    for i in range(f.shape[0]):
        tension = rope_tension(length[tendons[i]], rest_length[i], k[i])
        wrap, before = 0.0, 1.0  # Theta_<=j and e^(mu Theta_<j), the holes in order
        for j in range(f.shape[1]):
            wrap += f[i, j]
            grow = math.exp(mu * wrap)
            if velocity[friction_tendons[i, j]] > 0.0:  # paying out: rises towards the tip
                drop = grow - before
            else:
                drop = 1.0 / before - 1.0 / grow
            bound = tension * drop
            f[i, j] = 0.0 if bound < MIN_BOUND else bound
            before = grow


class CapstanFriction:
    """The capstan model's friction bounds for one model layout (ids resolved once).

    Args:
        model: a compiled AeCoM model (with the hole tendons of ``add_hole_friction_tendons``).

    Raises:
        ValueError: where the arm is not the layout the kernels assume (``_gimbal_offsets``).
    """

    def __init__(self, model: mujoco.MjModel):
        tendon, site = mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_SITE
        rows = range(1, NUM_TENDONS + 1)
        self.tendons = named_ids(model, tendon, [f"tendon_{i}" for i in rows])
        self.friction_tendons = named_ids(model, tendon, [friction_tendon_name(i, j) for i in rows
                                                     for j in range(FRICTION_HOLES)]
                                     ).reshape(NUM_TENDONS, FRICTION_HOLES)
        self.path_sites = named_ids(model, site, [f"hole_{i}_{k}" if k >= 0 else f"spool_{i}"
                                             for i in rows for k in range(-1, NUM_DISKS)]
                               ).reshape(NUM_TENDONS, NUM_DISKS + 1)  # spool, holes 0..5
        self.rest_length = model.tendon_lengthspring[self.tendons, 1].copy()
        self.coefficient_adr = int(model.numeric(COEFFICIENT).adr[0])
        gimbals = named_ids(model, mujoco.mjtObj.mjOBJ_JOINT,
                       [f"gimbal_{g}_{a}" for g in range(1, NUM_DISKS) for a in "xy"])
        #: (4, 5, 3) m: tendon i's hole on disk k + 1 in that disk's frame, from its pivot
        self.offsets = gimbal_offsets(model, self.path_sites, gimbals.reshape(-1, 2))
        #: (NUM_COEFFICIENTS,) the hole tendons' coefficients in ``model.wrap_prm``
        self.coefficient_slots = coefficient_slots(model, self.friction_tendons, gimbals)

    def coefficient(self, model: mujoco.MjModel) -> float:
        """mu of ``model`` (a world's copy, possibly randomised)."""
        return float(model.numeric_data[self.coefficient_adr])

    def wrap_angles(self, site_xpos: np.ndarray) -> np.ndarray:
        """(N, 4, 5) rad: the direction change of each tendon at holes 0-4 (0 in a world whose
        sites are all at 0, i.e. whose kinematics have not run yet).

        Args:
            site_xpos: (N, nsite, 3) site positions of N worlds.
        """
        out = np.empty((site_xpos.shape[0], NUM_TENDONS, FRICTION_HOLES))
        wrap_angles_kernel(site_xpos, self.path_sites, out)
        return out

    def bounds(self, site_xpos: np.ndarray, ten_length: np.ndarray, ten_velocity: np.ndarray,
               mu: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
        """(N, 4, 5) N: each hole's friction bound, the capstan drop across it.

        Where the rope is drawn towards the spool through hole ``j`` (its hole tendon
        shortens) the tension falls towards the tip, ``T (e^(-mu Theta_<j) - e^(-mu
        Theta_<=j))``; where it is drawn out (paying out), it rises towards the tip, ``T
        (e^(mu Theta_<=j) - e^(mu Theta_<j))``. ``T`` is the spool segment's tension, the rope
        law ``k max(L - L0, 0)`` (``aecom_gym.tendons.rope_tension``). Bounds under
        ``MIN_BOUND`` are 0.

        Args:
            site_xpos: (N, nsite, 3) site positions.
            ten_length: (N, ntendon) tendon lengths.
            ten_velocity: (N, ntendon) tendon length rates (the hole tendons' give the
                sliding directions).
            mu: (N,) friction coefficients.
            stiffness: (N, 4) tendon stiffness (N/m) of each world.
        """
        return self._refresh(np.arange(site_xpos.shape[0]), site_xpos, ten_length,
                             ten_velocity, np.asarray(mu, float),
                             np.asarray(stiffness, float))[0]

    def _refresh(self, worlds, site_xpos, ten_length, ten_velocity, mu, stiffness):
        """(bounds, coefficients) of the listed worlds (``capstan_refresh``)."""
        n = len(worlds)
        bounds = np.empty((n, NUM_TENDONS, FRICTION_HOLES))
        coefficients = np.empty((n, NUM_COEFFICIENTS))
        capstan_refresh(worlds, site_xpos, ten_length, ten_velocity, mu, stiffness,
                        self.path_sites, self.offsets, self.tendons, self.friction_tendons,
                        self.rest_length, bounds, coefficients)
        return bounds, coefficients

    def apply(self, models: Sequence[mujoco.MjModel], site_xpos: np.ndarray,
              ten_length: np.ndarray, ten_velocity: np.ndarray, worlds: np.ndarray) -> None:
        """Write the listed worlds' bounds and hole-tendon coefficients into their models
        (``tendon_frictionloss``, ``wrap_prm``; arrays as for ``bounds``, with all N worlds)."""
        views = [ModelViews(models[w], self) for w in worlds]
        self.apply_views(views, site_xpos, ten_length, ten_velocity, worlds)

    def apply_views(self, views: Sequence[ModelViews], site_xpos: np.ndarray,
                    ten_length: np.ndarray, ten_velocity: np.ndarray,
                    worlds: np.ndarray) -> None:
        """``apply`` on the views of the listed worlds' models (``views[k]`` is world
        ``worlds[k]``'s)."""
        worlds = np.asarray(worlds)
        if worlds.dtype.kind not in "iu":
            raise TypeError(f"worlds must be world indices, got dtype {worlds.dtype}")
        for v, w in zip(views, worlds.tolist(), strict=True):
            self.apply_world(v, w, site_xpos, ten_length, ten_velocity)

    def apply_world(self, v: ModelViews, w: int, site_xpos: np.ndarray, ten_length: np.ndarray,
                    ten_velocity: np.ndarray) -> None:
        """``apply_views`` of one world ``w`` (an int), its model's views ``v``."""
        capstan_apply(w, site_xpos, ten_length, ten_velocity, v.numeric, self.coefficient_adr,
                      v.stiffness, self.path_sites, self.offsets, self.tendons,
                      self.friction_tendons, self.rest_length, self.coefficient_slots,
                      v.frictionloss, v.wrap_prm)


class ModelViews:
    """The model arrays the capstan model reads and writes, fetched once (MjModel's attribute
    access builds a new array each time)."""

    def __init__(self, model: mujoco.MjModel, capstan: CapstanFriction):
        self.numeric = model.numeric_data
        self.stiffness = model.tendon_stiffness
        self.frictionloss = model.tendon_frictionloss
        self.wrap_prm = model.wrap_prm


class FrictionalPhysics:
    """A physics backend (``SingleWorld`` or ``BatchedWorlds``) whose ``step`` first refreshes
    the capstan friction bounds of the worlds it steps; everything else is the backend's.

    The bounds are a pure function of each world's last physics step and its model, so saving
    and restoring a world's state restores its friction too.
    """

    def __init__(self, physics, models: Sequence[mujoco.MjModel]):
        self.inner = physics
        self.capstan = CapstanFriction(models[0])
        self._use(models)
        self._bind_velocity()

    def _bind_velocity(self) -> None:
        # the backends expose no tendon velocity: a (N, ntendon) view of their own; their own
        # arrays are bound too (a lookup through __getattr__ costs ~0.5 us, ~20 a step)
        inner = self.inner
        for name in (*inner.fields, "warnings"):
            setattr(self, name, getattr(inner, name))
        self._ten_velocity = (inner.data.ten_velocity[None] if hasattr(inner, "data")
                              else inner.batch.bind("ten_velocity"))

    def _use(self, models: Sequence[mujoco.MjModel]) -> None:
        self.models = list(models)
        self._views = [ModelViews(m, self.capstan) for m in self.models]

    def __getattr__(self, name: str):
        if name == "inner":  # not set yet (unpickling)
            raise AttributeError(name)
        return getattr(self.inner, name)

    def step(self, worlds: np.ndarray, nstep: int, skip_contacts: np.ndarray | None = None):
        inner, capstan = self.inner, self.capstan
        for w in np.asarray(worlds).tolist():
            capstan.apply_world(self._views[w], w, inner.site_xpos, inner.ten_length,
                                self._ten_velocity)
        inner.step(worlds, nstep, skip_contacts)

    def set_models(self, models: list[mujoco.MjModel]) -> None:
        self._use(models)
        self.inner.set_models(models)

    def __getstate__(self):
        return {"inner": self.inner, "models": self.models, "capstan": self.capstan}

    def __setstate__(self, state):
        self.inner, self.capstan = state["inner"], state["capstan"]
        self._use(state["models"])
        self._bind_velocity()


def with_hole_friction(physics, models: Sequence[mujoco.MjModel]):
    """``physics`` with the capstan friction, or ``physics`` itself where every model's
    coefficient is 0 (then nothing is computed and the dynamics are frictionless)."""
    capstan = CapstanFriction(models[0])
    if all(capstan.coefficient(m) == 0.0 for m in models):
        return physics
    return FrictionalPhysics(physics, models)


#: ``step_with_friction``'s ``CapstanFriction`` of each model it has stepped (held weakly)
_CAPSTANS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def step_with_friction(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1,
                       refresh_steps: int = 20) -> None:
    """``mj_step`` ``nstep`` times on a bare model (no env) with the capstan friction, its
    bounds refreshed every ``refresh_steps`` steps as the env does once per flight tick.

    For scripts that step ``load_model()`` directly (the static validation, the simulated
    robot): without this the hole tendons keep their bound of 0 and the arm is frictionless.
    """
    capstan = _CAPSTANS.get(model)
    if capstan is None:  # ~1.3 ms of id look-ups and layout checks: once per model
        capstan = _CAPSTANS[model] = CapstanFriction(model)
    if capstan.coefficient(model) == 0.0:
        mujoco.mj_step(model, data, nstep=nstep)
        return
    views, world = [ModelViews(model, capstan)], np.array([0])

    def refresh(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        capstan.apply_views(views, data.site_xpos[None], data.ten_length[None],
                            data.ten_velocity[None], world)

    step_refreshed(model, data, nstep, refresh, refresh_steps)


def step_refreshed(model: mujoco.MjModel, data: mujoco.MjData, nstep: int,
                   refresh: Callable[[mujoco.MjModel, mujoco.MjData], None],
                   refresh_steps: int = 20) -> None:
    """``mj_step`` ``nstep`` times, ``refresh(model, data)`` before the first and then before
    every ``refresh_steps``-th: a friction's bounds set from the state, as the env sets them
    once per flight tick (``step_with_friction``'s with the capstan rows)."""
    for done in range(0, nstep, refresh_steps):
        refresh(model, data)
        mujoco.mj_step(model, data, nstep=min(refresh_steps, nstep - done))
