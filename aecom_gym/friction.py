"""Tendon friction in the disk holes: a capstan model on MuJoCo's tendon friction loss.

Each tendon passes through a hole in each of the 6 disks. Where the tendon changes direction
by the wrap angle ``theta_j`` at hole ``j``, it presses on the hole's edge and the capstan
(Euler-Eytelwein) law bounds the tension drop across the hole while the tendon slides:
``T_out = T_in exp(-mu theta_j)``. Summed over the holes, the tension reaching the arm's tip
is ``T_spool exp(-mu Theta)`` when the spool pulls in, where ``Theta`` is the total wrap angle
(about the arm's bending angle), and it is larger than ``T_spool`` when the spool pays out.

How it is simulated. MuJoCo's ``frictionloss`` on the tendon itself would be the wrong
element: it acts on the tendon's total length (the rope's stretch), adds the same force at
the spool and at the arm, and is a constant, not proportional to tension. Here each hole
``j`` of tendon ``i`` gets a *partial* spatial tendon ``hole_friction_i_j`` from hole ``j`` to
the terminating disk, with no spring. Its length changes exactly as the rope slides through
hole ``j``, and a friction-loss force ``f_j`` on it changes the tension of every segment
beyond hole ``j`` by ``-f_j``, with the reaction on disk ``j``: the spool segment carries the
rope's spring tension ``T = k (L - L0)``, the segments down the arm ``T - sum f``. MuJoCo's
friction-loss constraint gives stiction and sliding; its bound is set before every physics
step (``FrictionalPhysics``) from the tension, the wrap angles and the sliding directions of
the last step. Where the rope is drawn towards the spool through hole ``j``:

    F_j = T (exp(-mu Theta_<j) - exp(-mu Theta_<=j)),    sum_j F_j = T (1 - exp(-mu Theta))

and where it is drawn out, ``F_j = T (exp(mu Theta_<=j) - exp(mu Theta_<j))``, summing to
``T (exp(mu Theta) - 1)``: the capstan law both ways. A slack tendon has no friction.

How it is computed. The wrap angles and bounds are kernels (``aecom_gym.kernels``): a loop
over the listed worlds running the same scalar code for each, so a world's bounds do not depend
on how many are computed with it (~6 us per refresh of one world, ~1.5 us more per world; the
Python gathering of each world's mu and stiffness and the writing of its row are most of it).

What the load cells read. They sit at the spools, so they measure the spool segment, which is
the rope's spring tension: ``aecom_gym.tendons.rope_tension`` and ``info["tension"]`` remain
exactly what a load cell reads. The arm sees less while the spool pulls and more while it
pays out; that difference is the friction error of a tension-based estimate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from aecom_gym.kernels import kernel

NUM_TENDONS = 4
NUM_DISKS = 6  # hole 0 in the start disk ... hole 5 in the terminating disk (the anchor)
FRICTION_HOLES = NUM_DISKS - 1  # the anchor hole does not slide
COEFFICIENT = "hole_friction"  # the <custom><numeric> holding mu
#: N per hole: bounds below this are 0, so an arm swaying by a degree or two in flight adds no
#: solver rows; together < 0.025 N per tendon, half the load cells' 0.05 N noise
MIN_BOUND = 0.005


def friction_tendon_name(tendon: int, hole: int) -> str:
    """Name of the partial tendon carrying the friction of ``tendon`` (1-4) at ``hole`` (0-4)."""
    return f"hole_friction_{tendon}_{hole}"


def add_hole_friction_tendons(spec: mujoco.MjSpec) -> None:
    """Add the 4 x 5 partial tendons (hole ``j`` to the terminating disk, no spring, friction
    loss 0 until ``CapstanFriction`` sets it) to ``spec``; invisible (group 5)."""
    for i in range(1, NUM_TENDONS + 1):
        for j in range(FRICTION_HOLES):
            # a hard friction constraint (impedance 0.999, MuJoCo's default is 0.9): at the
            # default the distal holes, which slide slowly, stayed in the soft constraint's
            # viscous range at 10-50 % of their bound; at 0.999 every hole reaches its bound
            tendon = spec.add_tendon(name=friction_tendon_name(i, j), group=5, width=0.0003,
                                     rgba=[1.0, 0.3, 0.3, 0.0],
                                     solimp_friction=[0.999, 0.999, 0.001, 0.5, 2.0])
            for k in range(j, NUM_DISKS):
                tendon.wrap_site(f"hole_{i}_{k}")


@kernel
def wrap_angles_kernel(site_xpos, path_sites, out):
    """Fill ``out`` (N, 4, 5) rad with each world's wrap angles (``CapstanFriction.wrap_angles``).

    Args:
        site_xpos: (N, nsite, 3) m, site positions of N worlds.
        path_sites: (4, 7) site ids of each tendon's path: spool, holes 0..5.
    """
    for n in range(out.shape[0]):
        _world_wrap_angles(site_xpos[n], path_sites, out[n])


@kernel
def _world_wrap_angles(xpos, path_sites, theta):
    """One world's (4, 5) wrap angles into ``theta``: the angle between the unit segments on
    either side of holes 0-4; all 0 where a segment has no length (sites at 0: a model whose
    kinematics have not run yet)."""
    for i in range(path_sites.shape[0]):
        ux = uy = uz = 0.0
        for s in range(path_sites.shape[1] - 1):  # spool->hole 0, hole 0->1, ..., 4->5
            a, b = path_sites[i, s], path_sites[i, s + 1]
            dx = xpos[b, 0] - xpos[a, 0]
            dy = xpos[b, 1] - xpos[a, 1]
            dz = xpos[b, 2] - xpos[a, 2]
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            if norm == 0.0:
                theta[:, :] = 0.0
                return
            # divide (not multiply by 1 / norm): the rounding of the numpy this replaced
            dx, dy, dz = dx / norm, dy / norm, dz / norm
            if s > 0:
                cos = ux * dx + uy * dy + uz * dz
                if cos > 1.0:  # comparisons, not min/max: a NaN stays NaN, as in numpy
                    cos = 1.0
                if cos < -1.0:
                    cos = -1.0
                theta[i, s - 1] = math.acos(cos)
            ux, uy, uz = dx, dy, dz


@kernel
def capstan_bounds(worlds, site_xpos, ten_length, ten_velocity, mu, stiffness, path_sites,
                   tendons, friction_tendons, rest_length, out):
    """Fill ``out`` (n, 4, 5) N with the bounds of the n listed worlds (``CapstanFriction.bounds``).

    Args:
        worlds: (n,) int, rows of the next three arrays.
        site_xpos: (N, nsite, 3) m; ten_length: (N, ntendon) m; ten_velocity: (N, ntendon) m/s.
        mu: (n,) friction coefficients; stiffness: (n, 4) N/m, the four ropes' (row k: world
            ``worlds[k]``'s).
        path_sites: (4, 7) site ids; tendons: (4,) rope tendon ids; friction_tendons: (4, 5)
            partial tendon ids; rest_length: (4,) m, the ropes' L0.
    """
    if mu.shape[0] != worlds.shape[0] or stiffness.shape[0] != worlds.shape[0] \
            or out.shape[0] != worlds.shape[0]:
        raise ValueError("capstan_bounds: mu, stiffness and out need a row per listed world")
    for n in range(worlds.shape[0]):
        w = worlds[n]
        if w < 0 or w >= site_xpos.shape[0]:
            raise IndexError("capstan_bounds: a listed world is outside the state arrays")
        _world_bounds(site_xpos[w], ten_length[w], ten_velocity[w], mu[n], stiffness[n],
                      path_sites, tendons, friction_tendons, rest_length, out[n])


@kernel
def _world_bounds(xpos, length, velocity, mu, k, path_sites, tendons, friction_tendons,
                  rest_length, f):
    """One world's (4, 5) bounds into ``f`` (the wrap angles first, then the capstan drops)."""
    _world_wrap_angles(xpos, path_sites, f)
    for i in range(f.shape[0]):
        stretch = length[tendons[i]] - rest_length[i]
        if stretch < 0.0:  # slack: no tension (a comparison, so a NaN stays NaN)
            stretch = 0.0
        tension = k[i] * stretch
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
        model: a compiled AeCoM model (with the partial tendons of ``add_hole_friction_tendons``).
    """

    def __init__(self, model: mujoco.MjModel):
        self.tendons = np.array([model.tendon(f"tendon_{i}").id
                                 for i in range(1, NUM_TENDONS + 1)])
        self.friction_tendons = np.array(
            [[model.tendon(friction_tendon_name(i, j)).id for j in range(FRICTION_HOLES)]
             for i in range(1, NUM_TENDONS + 1)])
        self.path_sites = np.array(
            [[model.site(f"spool_{i}").id] + [model.site(f"hole_{i}_{k}").id
                                              for k in range(NUM_DISKS)]
             for i in range(1, NUM_TENDONS + 1)])  # (4, 7): spool, holes 0..5
        self.rest_length = model.tendon_lengthspring[self.tendons, 1].copy()
        self.coefficient_adr = int(model.numeric(COEFFICIENT).adr[0])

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

        Where the rope is drawn towards the spool through hole ``j`` (its partial tendon
        shortens) the tension falls towards the tip, ``T (e^(-mu Theta_<j) - e^(-mu
        Theta_<=j))``; where it is drawn out (paying out), it rises towards the tip, ``T
        (e^(mu Theta_<=j) - e^(mu Theta_<j))``. ``T`` is the spool segment's tension, the rope
        law ``k max(L - L0, 0)`` (``aecom_gym.tendons.rope_tension``). Bounds under
        ``MIN_BOUND`` are 0.

        Args:
            site_xpos: (N, nsite, 3) site positions.
            ten_length: (N, ntendon) tendon lengths.
            ten_velocity: (N, ntendon) tendon length rates.
            mu: (N,) friction coefficients.
            stiffness: (N, 4) tendon stiffness (N/m) of each world.
        """
        n = site_xpos.shape[0]
        out = np.empty((n, NUM_TENDONS, FRICTION_HOLES))
        capstan_bounds(np.arange(n), site_xpos, ten_length, ten_velocity,
                       np.asarray(mu, float), np.asarray(stiffness, float), self.path_sites,
                       self.tendons, self.friction_tendons, self.rest_length, out)
        return out

    def apply(self, models: Sequence[mujoco.MjModel], site_xpos: np.ndarray,
              ten_length: np.ndarray, ten_velocity: np.ndarray, worlds: np.ndarray) -> None:
        """Write the bounds of the listed worlds into their models' ``tendon_frictionloss``
        (arrays as for ``bounds``, with all N worlds)."""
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
        mu = np.array([v.numeric[self.coefficient_adr] for v in views])
        k = np.array([v.stiffness[self.tendons] for v in views])
        f = np.empty((len(views), NUM_TENDONS, FRICTION_HOLES))
        capstan_bounds(worlds, site_xpos, ten_length, ten_velocity, mu, k, self.path_sites,
                       self.tendons, self.friction_tendons, self.rest_length, f)
        for v, row in zip(views, f, strict=True):
            v.frictionloss[self.friction_tendons] = row


class ModelViews:
    """The model arrays the capstan model reads and writes, fetched once (MjModel's attribute
    access builds a new array each time)."""

    def __init__(self, model: mujoco.MjModel, capstan: CapstanFriction):
        self.numeric = model.numeric_data
        self.stiffness = model.tendon_stiffness
        self.frictionloss = model.tendon_frictionloss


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
        # the backends expose no tendon velocity: a (N, ntendon) view of their own
        inner = self.inner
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
        if len(worlds):
            worlds = np.asarray(worlds)
            views = [self._views[w] for w in worlds]
            self.capstan.apply_views(views, self.inner.site_xpos, self.inner.ten_length,
                                     self._ten_velocity, worlds)
        self.inner.step(worlds, nstep, skip_contacts)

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


def step_with_friction(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1,
                       refresh_steps: int = 20) -> None:
    """``mj_step`` ``nstep`` times on a bare model (no env) with the capstan friction, its
    bounds refreshed every ``refresh_steps`` steps as the env does once per flight tick.

    For scripts that step ``load_model()`` directly (the static validation, the simulated
    robot): without this the partial tendons keep their bound of 0 and the arm is frictionless.
    """
    capstan = CapstanFriction(model)
    if capstan.coefficient(model) == 0.0:
        mujoco.mj_step(model, data, nstep=nstep)
        return
    views, world = [ModelViews(model, capstan)], np.array([0])
    done = 0
    while done < nstep:
        n = min(refresh_steps, nstep - done)
        capstan.apply_views(views, data.site_xpos[None], data.ten_length[None],
                            data.ten_velocity[None], world)
        mujoco.mj_step(model, data, nstep=n)
        done += n
