"""How many hole-friction rows could go: do the ropes slide one way through a whole tick?

The capstan friction (``aecom_gym.friction``) puts one MuJoCo friction-loss row on each hole
with a bound, every physics step. A row is needed only where the rope can stick: where it
slides one way for a whole flight tick, the row applies its bound against that direction
throughout, and a force could stand in for it (no row, no solver work). This study measures
how often that is so, which bounds what any "rows only while a hole can stick" formulation
can save:

- **with a row**: the share of (hole, tick) pairs whose friction bound is on;
- **one way all tick**: of those, the share whose sliding speed stays above 0.1 mm/s with one
  sign through all the tick's substeps. With a perfect forecast of each hole's next 20 ms,
  at most this share of the rows could be replaced;
- **forecast by the tick's first substep**: the rows a rule "no row where the first substep
  slides faster than v" removes, and the share of those whose rope reverses or stops within
  the tick anyway (where the replacing force would push the wrong way);
- **Newton iterations per substep**: MuJoCo's ``solver_niter``, its mean over all substeps,
  over each tick's first (where the bounds, the coefficients and the servo goals change), and
  its most; and the share of substeps solved in one. With no hole rows the solver needs one
  (the finger linkage's equality row alone); with them it iterates until it has found which
  holes stick and which slide (``--cost`` times the iterations).

Each row of the table is one rollout of hover-bend (``steps`` control steps from ``seed``,
sensor noise and domain randomisation on) under random actions, as in training, or under a
baseline. The substeps are stepped one ``mj_step`` at a time, which is bit-identical to the
env's own ``nstep`` call (``tests/test_friction_sticking.py`` checks it).

    python -m aecom_gym.studies.friction_sticking            # the table (about a minute)
    python -m aecom_gym.studies.friction_sticking --cost     # what the rows and iterations cost

``--cost`` replays the states a random-action rollout visits (one control step from each,
``mj_step(nstep=20)`` at the defaults, friction bounds as the env set them) with no hole rows,
with the rows and Newton capped at 1 and 2 iterations, with the rows and a tolerance of 1e-3
(the model's is 1e-8), and with the rows as the env solves them; CPU time, interleaved blocks,
medians. The cap measures the rows' setup and an iteration's price; a capped solve is not the
same physics (the hysteresis study's ``--solver-iterations``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

import aecom_gym  # noqa: F401  (registers the IDs)

SLIDING = 1e-4  # m/s: slower than this the rope counts as stopped
FORECASTS = (1e-3, 3e-3, 1e-2)  # m/s: the first-substep speeds above which a rule drops a row
POLICIES = ("random", "smc+tension", "smc+tension+imu")


@dataclass(frozen=True)
class Rollout:
    """A rollout's hole sliding speeds, per tick and substep, and the friction bounds."""

    velocity: np.ndarray  # (ticks, substeps, holes) m/s, each hole tendon's length rate
    bound: np.ndarray  # (ticks, holes) N, the friction-loss bound the tick stepped with
    iterations: np.ndarray | None = None  # (ticks, substeps), the Newton solver's per substep

    @property
    def with_row(self) -> np.ndarray:
        return self.bound > 0.0

    @property
    def one_way(self) -> np.ndarray:
        """(ticks, holes): sliding faster than ``SLIDING`` with one sign through the tick."""
        v = self.velocity
        return (np.abs(v) > SLIDING).all(axis=1) & (np.sign(v) == np.sign(v[:, :1])).all(axis=1)

    def summary(self) -> dict[str, float]:
        """The shares of the module docstring, and the median sliding speed (mm/s) of the
        holes with a row, over all their substeps."""
        rows, one_way = self.with_row, self.one_way
        speed = np.abs(self.velocity).transpose(0, 2, 1)[rows]  # (rows, substeps)
        out = {"with a row": float(rows.mean()),
               "one way all tick": float(one_way[rows].mean()) if rows.any() else 0.0,
               "median speed": float(np.median(speed) * 1e3) if rows.any() else 0.0}
        if self.iterations is not None:  # where the solver's work is: which substeps iterate
            it = self.iterations
            out["newton iterations"] = float(it.mean())
            out["first substep iterations"] = float(it[:, 0].mean())
            out["most iterations"] = float(it.max())
            out["solved in one iteration"] = float((it == 1).mean())
        for forecast in FORECASTS:
            dropped = rows & (np.abs(self.velocity[:, 0]) > forecast)
            wrong = dropped & ~one_way
            out[f"dropped above {forecast * 1e3:g} mm/s"] = float(
                dropped.sum() / max(rows.sum(), 1))
            out[f"of them reversing above {forecast * 1e3:g} mm/s"] = float(
                wrong.sum() / max(dropped.sum(), 1))
        return out


def record(policy: str = "random", steps: int = 1500, seed: int = 0,
           env_id: str = "AeCoM/hover-bend-v0", **env_kwargs) -> tuple[Rollout, list]:
    """Roll ``policy`` (``"random"`` or a baseline's name) out for ``steps`` control steps.

    Returns:
        (the rollout, the observations it returned: one per step after the reset's).
    """
    from aecom_gym.baselines.registry import make_baseline

    env = gym.make(env_id, **env_kwargs)
    physics = env.unwrapped.physics
    if not hasattr(physics, "capstan"):
        env.close()
        raise ValueError(f"{env_id} with {env_kwargs} has no hole friction (hole_friction=0): "
                         "no rows to study")
    world = physics.inner  # the one world's SingleWorld under the friction
    model, data = world.model, world.data
    holes = physics.capstan.friction_tendons.ravel()  # tendon-major, hole-minor
    ticks: list[list[np.ndarray]] = []
    iterations: list[list[int]] = []

    def one_substep_at_a_time(nstep: int) -> None:
        for _ in range(nstep):
            mujoco.mj_step(model, data)
            ticks[-1].append(data.ten_velocity[holes].copy())
            iterations[-1].append(int(data.solver_niter[0]))

    # the instance attribute shadows the method: the env's step calls this instead
    world._mj_step = one_substep_at_a_time
    env.action_space.seed(seed)
    controller = None if policy == "random" else make_baseline(env, policy)
    obs, _ = env.reset(seed=seed)
    if controller is not None:
        controller.reset()
    bounds, observations = [], [obs]
    for _ in range(steps):
        action = env.action_space.sample() if controller is None else controller(obs)
        ticks.append([])
        iterations.append([])
        obs, _, terminated, truncated, _ = env.step(action)
        bounds.append(model.tendon_frictionloss[holes].copy())
        observations.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
            if controller is not None:
                controller.reset()
    env.close()
    return Rollout(np.array(ticks), np.array(bounds), np.array(iterations)), observations


def table(policies=POLICIES, steps: int = 1500, seed: int = 0) -> str:
    """The study's markdown table, one row per policy; a forecast column gives the share of
    the rows it drops / the share of those whose rope reverses or stops in the tick."""
    head = ["policy", "holes with a row", "median sliding (mm/s)", "one way all tick"]
    head += [f"first substep > {f * 1e3:g} mm/s: dropped / reversing" for f in FORECASTS]
    head += ["Newton iterations per substep: mean / the tick's first / most",
             "substeps solved in one iteration"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for policy in policies:
        s = record(policy, steps, seed)[0].summary()
        cells = [policy, f"{s['with a row']:.2f}", f"{s['median speed']:.2f}",
                 f"{s['one way all tick']:.2f}"]
        cells += [f"{s[f'dropped above {f * 1e3:g} mm/s']:.2f} / "
                  f"{s[f'of them reversing above {f * 1e3:g} mm/s']:.2f}" for f in FORECASTS]
        cells += [f"{s['newton iterations']:.2f} / {s['first substep iterations']:.2f} / "
                  f"{s['most iterations']:.0f}", f"{s['solved in one iteration']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def solver_cost(steps: int = 60, blocks: int = 7, seed: int = 0) -> dict[str, tuple]:
    """us per ``mj_step`` and mean Newton iterations, per variant of the module docstring's
    ``--cost``, on the states of ``steps`` random-action control steps of hover-bend."""
    import time

    from aecom_gym.studies.speed_split import random_states, replayed

    # the env's own model: the variants below edit it
    model, substeps, states = random_states("AeCoM/hover-bend-v0", steps, seed)
    opt = model.opt
    solved, tolerance = opt.iterations, opt.tolerance
    # (hole rows on, iteration cap, Newton tolerance)
    variants = {"no hole rows": (False, solved, tolerance),
                "rows, 1 iteration": (True, 1, tolerance),
                "rows, 2 iterations": (True, 2, tolerance),
                "rows, tolerance 1e-3": (True, solved, 1e-3),
                "rows, solved": (True, solved, tolerance)}
    data = mujoco.MjData(model)
    times: dict[str, list[float]] = {k: [] for k in variants}
    iterations: dict[str, list[int]] = {k: [] for k in variants}
    for _ in range(blocks):
        for name, (rows, cap, tol) in variants.items():
            opt.iterations, opt.tolerance = cap, tol
            elapsed = 0.0
            for state, bounds in states:
                elapsed += replayed(model, data, state, bounds if rows else 0.0, substeps,
                                    time.process_time)
                iterations[name].append(int(data.solver_niter[0]))
            times[name].append(elapsed / (substeps * len(states)))
    return {k: (1e6 * float(np.median(times[k])), float(np.mean(iterations[k])))
            for k in variants}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1500, help="control steps per policy")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policies", nargs="+", default=list(POLICIES))
    p.add_argument("--cost", action="store_true",
                   help="instead: time mj_step with and without the rows, Newton capped or not")
    args = p.parse_args(argv)
    if args.steps <= 0:
        p.error("--steps must be positive")
    if args.cost:
        print("| hover-bend, random actions | us per mj_step | Newton iterations (last substep) |")
        print("|---|---|---|")
        for name, (us, its) in solver_cost(seed=args.seed).items():
            print(f"| {name} | {us:.1f} | {its:.2f} |")
        return
    print(table(args.policies, args.steps, args.seed))


if __name__ == "__main__":
    main()
