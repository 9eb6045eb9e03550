"""The hole friction as a force instead of solver rows: what it would save, and what it loses.

    python -m aecom_gym.studies.friction_force                  # c = 1000, 2000, 5000 N s/m
    python -m aecom_gym.studies.friction_force --damping 2000

The model's hole friction is MuJoCo friction loss on the 20 hole tendons, one constraint row
each, solved with the other constraints (``aecom_gym.friction``). The same capstan bounds can
act without rows, as a force: an actuator on each hole tendon whose force is ``-c v`` (``v``
the tendon's velocity, the rope's sliding through the hole) clamped to ``[-F_j, F_j]``, its
range refreshed where the rows' bound is. ``implicitfast`` integrates the slope ``c``
implicitly while the force is inside its range and drops it while the force is clamped
(MuJoCo's ``mjd_actuator_vel``), so the sliding is Coulomb friction at the bound. It is
regularised Coulomb friction: there is no force at rest, so a load below the bound does not
stick, and the rope creeps at ``f / c``. A stiffer slope holds better and chatters: from
``c`` of a few 1000 N s/m the clamped force flips sign from one substep to the next in the
light distal holes (``c h`` above their inertia along the tendon).

Measured on the bench, against the rows and against no friction:

- **hysteresis**: ``hysteresis.cycle``'s loop of tendon 1 (bounds refreshed every step, and
  every 20 ms as the env does): the width of the tension loop and the bend gap;
- **hold**: tendon 1 brought to half its stroke once by winding in and once by winding in to
  the full stroke and paying out, then held for ``HOLD`` s. The bend the two approaches leave
  between them at the start and at the end of the hold: friction that sticks keeps it,
  friction that creeps lets it go;
- **validation**: the static bends of ``python -m aecom_gym.studies.validation`` settled
  with each formulation, and the largest change of that table's mm cells from the rows' (a
  friction in place of the rows must keep it within 0.2 mm). The bends settle over 5 s, so
  friction that creeps settles them as no friction does;
- **cost**: us per ``mj_step`` of the cycle (20-step blocks timed, the formulations' cycles
  interleaved, medians).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from aecom_gym.envs.config import SensorNoise
from aecom_gym.friction import (
    CapstanFriction,
    ModelViews,
    friction_tendon_name,
    step_refreshed,
    step_with_friction,
)
from aecom_gym.friction_layout import FRICTION_HOLES, NUM_TENDONS
from aecom_gym.model import build_spec, load_model
from aecom_gym.studies import hysteresis
from aecom_gym.studies.bends import bench_model, pooled, static_bends
from aecom_gym.studies.validation import LOADS_G, error_cells

HOLD = 5.0  # s the spool is held at half stroke
DAMPINGS = (1000.0, 2000.0, 5000.0)  # N s/m, the slopes measured by default


def force_model(damping: float, mount: str = "bench", tip_mass: float = 0.0) -> mujoco.MjModel:
    """The model (``mount`` and ``tip_mass`` as ``load_model``'s) with an actuator on each
    hole tendon, force ``-damping * v`` clamped to a range that ``ForceFriction`` sets (0 until
    then). The actuators come after the robot's, so its actuator ids are unchanged."""
    spec = build_spec(tip_mass, mount=mount)
    for name in _hole_tendons():
        act = spec.add_actuator(name=f"{name}_force", target=name,
                                trntype=mujoco.mjtTrn.mjTRN_TENDON)
        act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = 0.0
        act.biasprm[:3] = [0.0, 0.0, -damping]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-1.0, 1.0]  # the compiler refuses an empty range: zeroed below
    model = spec.compile()
    model.actuator_forcerange[_force_actuators(model)] = 0.0
    return model


class ForceFriction:
    """``refresh(model, data)`` for ``hysteresis.drive``: the rows' capstan bounds and
    hole-tendon coefficients (``CapstanFriction``), the bounds written as the force
    actuators' ranges ``[-F_j, F_j]`` instead of the tendons' friction loss (which stays 0)."""

    def __init__(self, model: mujoco.MjModel):
        self.capstan = CapstanFriction(model)
        self.views = ModelViews(model, self.capstan)
        self.views.frictionloss = np.zeros(model.ntendon)  # the bounds land here
        self.tendons = self.capstan.friction_tendons.reshape(-1)
        self.actuators = _force_actuators(model)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.capstan.apply_world(self.views, 0, data.site_xpos[None], data.ten_length[None],
                                 data.ten_velocity[None])
        bound = self.views.frictionloss[self.tendons]
        model.actuator_forcerange[self.actuators, 0] = -bound
        model.actuator_forcerange[self.actuators, 1] = bound


def force_step(model: mujoco.MjModel):
    """A ``bends.static_bends`` step for a ``force_model``: ``mj_step`` with its ranges
    refreshed every 20 steps, as ``step_with_friction`` refreshes the rows' bounds."""
    refresh = ForceFriction(model)

    def step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> None:
        step_refreshed(model, data, nstep, refresh)

    return step


def validation_shift(dampings=DAMPINGS, loads_g=LOADS_G, episodes: int = 4,
                     seed: int = 0, **grid) -> dict[str, float]:
    """mm, per formulation: the largest change of any of the validation table's mm cells
    (``python -m aecom_gym.studies.validation``, the same bends, loads and sensor episodes)
    from the rows' table (a friction in place of the rows must keep it within 0.2 mm).
    ``grid``: ``bends.static_bends``' arguments (a smaller grid for a quicker look)."""
    noises = [(SensorNoise(), seed + i) for i in range(episodes)]

    def table(model_at, step_of) -> np.ndarray:
        rows = []
        for g in loads_g:
            model = model_at(g / 1000.0)
            rows.append(error_cells(pooled(static_bends(model, noises, step=step_of(model),
                                                         **grid))))
        return np.array(rows)[:, :6]  # the mm columns; the tilt is in degrees

    def rows_step(model):
        return step_with_friction

    forms = {"rows (the model)": (bench_model, rows_step)}
    for c in dampings:
        forms[f"force, c = {c:g} N s/m"] = (
            lambda tip, c=c: force_model(c, mount="bench", tip_mass=tip), force_step)
    forms["no friction"] = (lambda tip: bench_model(tip, hole_friction=0.0), rows_step)
    tables = {label: table(*form) for label, form in forms.items()}
    rows = tables["rows (the model)"]
    return {label: float(np.abs(t - rows).max()) for label, t in tables.items()}


def _hole_tendons() -> list[str]:
    return [friction_tendon_name(i, j) for i in range(1, NUM_TENDONS + 1)
            for j in range(FRICTION_HOLES)]


def _force_actuators(model: mujoco.MjModel) -> np.ndarray:
    return np.array([model.actuator(f"{name}_force").id for name in _hole_tendons()])


def formulations(dampings=DAMPINGS):
    """{label: (model, refresh)}: the rows (the model's friction), the force at each slope,
    and no friction."""
    out = {"rows (the model)": (load_model(mount="bench"), None)}
    for c in dampings:
        model = force_model(c)
        out[f"force, c = {c:g} N s/m"] = (model, ForceFriction(model))
    off = load_model(mount="bench")
    off.numeric("hole_friction").data[0] = 0.0
    out["no friction"] = (off, None)
    return out


def hold_gap(model: mujoco.MjModel, refresh=None, refresh_steps: int = 20) -> tuple[float, float]:
    """rad: the bend of the paid-out approach less the wound-in one at half stroke, at the
    start and at the end of the ``HOLD`` (the module docstring)."""
    profile, settle, ramp = hysteresis.cycle_profile(model.opt.timestep)
    held, up = int(round(HOLD / model.opt.timestep)), profile[settle:settle + ramp]
    approaches = (np.concatenate([np.zeros(settle), up[: ramp // 2], np.full(held, 0.5)]),
                  np.concatenate([np.zeros(settle), up, up[::-1][1: ramp // 2 + 1],
                                  np.full(held, 0.5)]))
    gaps = []
    for profile in approaches:
        start = len(profile) - held
        steps, _, _, bend = hysteresis.drive(model, 0, profile, refresh, refresh_steps,
                                             every=1, start=start)
        gaps.append((bend[0], bend[-1]))
    (in_start, in_end), (out_start, out_end) = gaps
    return out_start - in_start, out_end - in_end


def step_cost(forms: dict, repeats: int = 3) -> dict[str, float]:
    """us per ``mj_step`` over the hysteresis cycle, bounds refreshed every 20 steps as in the
    env, the formulations' cycles interleaved; median of ``repeats`` rounds."""
    times: dict[str, list[float]] = {k: [] for k in forms}
    for _ in range(repeats):
        for label, (model, refresh) in forms.items():
            profile, _, _ = hysteresis.cycle_profile(model.opt.timestep)
            clock = [0.0]
            hysteresis.drive(model, 0, profile, refresh, 20, every=len(profile), clock=clock)
            times[label].append(1e6 * clock[0] / len(profile))
    return {k: statistics.median(v) for k, v in times.items()}


def env_step_cost(dampings=DAMPINGS, steps: int = 100, repeats: int = 5) -> dict[str, float]:
    """us per ``mj_step`` in flight: the states hover-bend visits under random actions (one
    world, ``steps`` control steps), each replayed for a control step (``mj_step(nstep=20)``)
    with the friction that step set, the rows' bounds and coefficients, on the undrawn model
    (``load_model()``) with the rows, with the force at each slope, and with neither;
    interleaved blocks, median of ``repeats``."""
    import gymnasium as gym

    import aecom_gym  # noqa: F401  (registers the IDs)

    env = gym.make("AeCoM/hover-bend-v0")
    u, rng = env.unwrapped, np.random.default_rng(0)
    env.reset(seed=0)
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    visited = []
    for _ in range(steps):
        start = np.empty(mujoco.mj_stateSize(u.model, kind))
        mujoco.mj_getState(u.model, u.data, start, kind)
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        visited.append((start, u.data.ctrl.copy(), u.model.tendon_frictionloss.copy(),
                        u.model.wrap_prm.copy()))
    env.close()
    rows = load_model()
    holes = CapstanFriction(rows).friction_tendons.reshape(-1)

    def with_rows(model, bounds):
        model.tendon_frictionloss[:] = bounds

    def without(model, bounds):
        model.tendon_frictionloss[:] = 0.0

    def as_force(acts):
        def apply(model, bounds):
            model.actuator_forcerange[acts, 0] = -bounds[holes]
            model.actuator_forcerange[acts, 1] = bounds[holes]
        return apply

    forms = {"rows (the model)": (rows, with_rows)}
    for c in dampings:
        model = force_model(c, mount="free")
        forms[f"force, c = {c:g} N s/m"] = (model, as_force(_force_actuators(model)))
    forms["no friction"] = (rows, without)
    # every model's start states, once: the force models have more actuators than the state's
    # layout, so their states are the rows model's fields copied one by one
    scratch = mujoco.MjData(rows)
    starts: dict[int, list[mujoco.MjData]] = {}
    for model, _ in forms.values():
        if id(model) not in starts:
            starts[id(model)] = [_start(rows, scratch, s, model, kind) for s, *_ in visited]
    times: dict[str, list[float]] = {k: [] for k in forms}
    for _ in range(repeats):
        for label, (model, apply) in forms.items():
            data, spent = mujoco.MjData(model), 0.0
            for begin, (_, ctrl, bounds, coefficients) in zip(starts[id(model)], visited,
                                                              strict=True):
                mujoco.mj_copyData(data, model, begin)
                data.ctrl[:len(ctrl)] = ctrl
                model.wrap_prm[:] = coefficients
                apply(model, bounds)
                t = time.process_time()
                mujoco.mj_step(model, data, nstep=u.substeps)
                spent += time.process_time() - t
            times[label].append(1e6 * spent / (u.substeps * len(visited)))
    return {k: statistics.median(v) for k, v in times.items()}


def _start(rows: mujoco.MjModel, scratch: mujoco.MjData, state: np.ndarray,
           model: mujoco.MjModel, kind) -> mujoco.MjData:
    """A new ``MjData`` of ``model`` at the rows model's ``state``: set directly where the
    layouts agree, else its fields copied one by one through ``scratch`` (the rows model's)."""
    data = mujoco.MjData(model)
    if model is rows:
        mujoco.mj_setState(model, data, state, kind)
        return data
    mujoco.mj_setState(rows, scratch, state, kind)
    data.time = scratch.time
    for name in ("qpos", "qvel", "act", "qacc_warmstart"):
        getattr(data, name)[:] = getattr(scratch, name)
    return data


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--damping", type=float, nargs="+", default=list(DAMPINGS),
                        help="the force's slopes c (N s/m) to measure")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds of the cost")
    args = parser.parse_args(argv)
    if any(not c > 0 for c in args.damping) or args.repeats < 1:
        parser.error("--damping must be > 0 and --repeats >= 1")
    forms = formulations(args.damping)
    cost, flight = step_cost(forms, args.repeats), env_step_cost(args.damping,
                                                               repeats=args.repeats)
    shift = validation_shift(args.damping)
    print(f"| friction | width max / mean (N) | width max, 20 ms bounds (N) | bend gap (deg) | "
          f"hold: bend gap at its start / after {HOLD:g} s (deg) | validation table, largest "
          "change (mm) | us per mj_step, bench / hover-bend in flight |")
    print("|---|---|---|---|---|---|---|")
    for label, (model, refresh) in forms.items():
        c = hysteresis.cycle(model=model, refresh=refresh)
        top, mean = c.width()
        tick = hysteresis.cycle(model=model, refresh=refresh, refresh_steps=20).width()[0]
        start, end = np.degrees(hold_gap(model, refresh))
        print(f"| {label} | {top:.3f} / {mean:.3f} | {tick:.3f} | "
              f"{np.degrees(c.bend_gap()):.3f} | {start:.3f} / {end:.3f} | {shift[label]:.2f} | "
              f"{cost[label]:.1f} / {flight[label]:.1f} |")


if __name__ == "__main__":
    main()
