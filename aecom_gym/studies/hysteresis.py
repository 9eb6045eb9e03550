"""Tendon friction on the bench: tension against spool position, loading and unloading.

On the bench mount one tendon is wound in slowly and paid out again while the others hold
their pretension goal; the load cell at its spool (the rope's spring tension) is recorded
against the spool position. With the capstan friction in the holes the loading curve lies
above the unloading one; without it they coincide. ``python -m aecom_gym.studies.hysteresis`` prints
the widths and writes ``docs/images/hysteresis.png``; ``--solver-iterations 2 3`` adds rows with
MuJoCo's Newton solver stopped after that many iterations (which would make the rows cheaper,
``python -m aecom_gym.studies.friction_sticking --cost``) to show what such a cap does to the
friction.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from aecom_gym.friction import COEFFICIENT, CapstanFriction
from aecom_gym.model import Robot, load_model

PRETENSION_GOAL = 0.0007  # m, the keyframes' servo goal
STROKE = 0.008  # m of extra take-up at the top of the cycle
SPEED = 0.002  # m/s: slow (the servo's limit is 60 mm/s), so the cycle is quasi-static


@dataclass(frozen=True)
class Cycle:
    """One wind-in / pay-out cycle of one tendon: arrays sampled every ``sample_dt`` s."""

    spool: np.ndarray  # m, spool take-up (the servo encoder, before quantisation)
    tension: np.ndarray  # N, the load cell at the spool
    loading: np.ndarray  # bool, True while the goal rises
    bend: np.ndarray  # rad, the tip's bending angle (the angle between base and tip axes)

    def curves(self, points: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(spool grid, loading tension, unloading tension) on a common grid of spool positions
        inside both branches' range."""
        up, down = self.loading, ~self.loading
        lo = max(self.spool[up].min(), self.spool[down].min())
        hi = min(self.spool[up].max(), self.spool[down].max())
        grid = np.linspace(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), points)
        order = np.argsort(self.spool[down])
        t_up = np.interp(grid, self.spool[up], self.tension[up])
        t_down = np.interp(grid, self.spool[down][order], self.tension[down][order])
        return grid, t_up, t_down

    def bend_gap(self) -> float:
        """rad, the largest difference in bend between the branches at the same spool
        tension (paying out bends further than winding in)."""
        up, down = self.loading, ~self.loading
        lo = max(self.tension[up].min(), self.tension[down].min())
        hi = min(self.tension[up].max(), self.tension[down].max())
        grid = np.linspace(lo, hi, 60)[3:-3]
        order = np.argsort(self.tension[down])
        b_up = np.interp(grid, self.tension[up], self.bend[up])
        b_down = np.interp(grid, self.tension[down][order], self.bend[down][order])
        return float(np.max(b_down - b_up))

    def width(self) -> tuple[float, float]:
        """(max, mean) N of loading minus unloading tension over the common spool range."""
        _, t_up, t_down = self.curves()
        gap = t_up - t_down
        return float(gap.max()), float(gap.mean())


def cycle(mu: float | None = None, tendon: int = 0, refresh_steps: int = 1,
          sample_dt: float = 0.01, tip_mass: float = 0.0,
          solver_iterations: int | None = None, model: mujoco.MjModel | None = None,
          refresh: Refresh | None = None) -> Cycle:
    """Wind ``tendon`` (0-3) in by ``STROKE`` at ``SPEED`` and out again, on the bench.

    Args:
        mu: friction coefficient in the holes; None = the model's, 0 = frictionless.
        tendon: which tendon is cycled.
        refresh_steps: physics steps between refreshes of the capstan bounds (1: every step;
            the env refreshes once per flight tick, 20 steps at its defaults).
        sample_dt: s between recorded samples.
        tip_mass: kg of payload.
        solver_iterations: a cap on the Newton solver's iterations (None: the model's 100,
            which it never reaches: it stops at MuJoCo's tolerance).
        model: a bench model to cycle instead of ``load_model(tip_mass, mount="bench")``.
        refresh: ``refresh(model, data)`` applies the friction (default: the capstan bounds
            as the hole tendons' friction loss, ``CapstanFriction.apply``).
    """
    model = load_model(tip_mass, mount="bench") if model is None else model
    if solver_iterations is not None:
        model.opt.iterations = solver_iterations
    if mu is not None:
        model.numeric(COEFFICIENT).data[0] = mu
    dt = model.opt.timestep
    profile, settle, ramp = cycle_profile(dt)
    steps, spool, tension, bend = drive(model, tendon, profile, refresh, refresh_steps,
                                        every=int(round(sample_dt / dt)), start=settle)
    return Cycle(spool, tension, steps < settle + ramp, bend)


def cycle_profile(dt: float) -> tuple[np.ndarray, int, int]:
    """(profile, settle, ramp) of the cycle at physics step ``dt`` s: 1 s at rest (``settle``
    steps), then ``ramp`` steps up to the full stroke and ``ramp`` back (``drive``'s
    profile)."""
    ramp, settle = int(round(STROKE / SPEED / dt)), int(round(1.0 / dt))
    profile = np.concatenate([np.zeros(settle), np.arange(1, ramp + 1) / ramp,
                              np.arange(ramp - 1, -1, -1) / ramp])
    return profile, settle, ramp


#: ``refresh(model, data)``: apply the hole friction before a physics step
Refresh = Callable[[mujoco.MjModel, mujoco.MjData], None]


def rows_refresh(model: mujoco.MjModel) -> Refresh | None:
    """The model's own hole friction as a ``Refresh``: the capstan bounds as the hole
    tendons' friction loss (``CapstanFriction.apply``); None where its coefficient is 0."""
    capstan = CapstanFriction(model)
    if capstan.coefficient(model) == 0:
        return None

    def refresh(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        capstan.apply([m], d.site_xpos[None], d.ten_length[None], d.ten_velocity[None],
                      np.array([0]))

    return refresh


def drive(model: mujoco.MjModel, tendon: int, profile: np.ndarray, refresh: Refresh | None = None,
          refresh_steps: int = 1, every: int = 10, start: int = 0,
          clock: list[float] | None = None, data: mujoco.MjData | None = None):
    """Step the bench ``model`` from its ``hover`` keyframe, ``tendon``'s servo goal at
    ``PRETENSION_GOAL + STROKE * profile[n]`` in physics step ``n`` and the others' at
    ``PRETENSION_GOAL``, the friction applied by ``refresh`` every ``refresh_steps`` steps
    (default: ``rows_refresh``). ``clock``, a one-entry list, gains the CPU seconds of the
    ``mj_step`` calls; ``data`` (reset to the keyframe here) is the one stepped, left as the
    last step left it.

    Returns:
        (steps, spool m, tension N, bend rad): ``tendon``'s spool take-up and load cell, and
        the tip's bending angle (between the base and tip axes), after every ``every``-th
        step from ``start`` on (``steps`` the step indices).
    """
    data = mujoco.MjData(model) if data is None else data
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    robot = Robot(model)
    refresh = rows_refresh(model) if refresh is None else refresh
    goal = np.full(4, PRETENSION_GOAL)
    steps, spool, tension, bend = [], [], [], []
    mujoco.mj_forward(model, data)
    for n, x in enumerate(profile):
        if refresh is not None and n % refresh_steps == 0:
            refresh(model, data)
        goal[tendon] = PRETENSION_GOAL + STROKE * x
        data.ctrl[robot.ids.servo_actuators] = goal
        if clock is None:
            mujoco.mj_step(model, data)
        else:
            t = time.process_time()
            mujoco.mj_step(model, data)
            clock[0] += time.process_time() - t
        if n >= start and n % every == 0:
            steps.append(n)
            spool.append(robot.spool_positions(data)[tendon])
            tension.append(robot.tensions(data)[tendon])
            _, rb = robot.arm_base_pose(data)
            tip_axis = robot.tip_pose(data)[1][:, 2]
            bend.append(np.arccos(np.clip(rb[:, 2] @ tip_axis, -1.0, 1.0)))
    return np.array(steps), np.array(spool), np.array(tension), np.array(bend)


def plot(cycles: dict[str, Cycle], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    for (label, c), colour in zip(cycles.items(), ("tab:red", "tab:blue"), strict=False):
        for branch, ls, name in ((c.loading, "-", "winding in"), (~c.loading, "--", "paying out")):
            ax.plot(1e3 * c.spool[branch], c.tension[branch], color=colour, ls=ls,
                    label=f"{label}, {name}")
            bx.plot(c.tension[branch], np.degrees(c.bend[branch]), color=colour, ls=ls)
    ax.set_xlabel("spool take-up (mm)")
    ax.set_ylabel("tendon 1 tension at the spool (N)")
    ax.set_title("Bench: tendon 1 wound in and out at 2 mm/s")
    ax.legend(fontsize=8)
    bx.set_xlabel("tendon 1 tension at the spool (N)")
    bx.set_ylabel("tip bending angle (deg)")
    bx.set_title("What a tension-based estimate sees")
    for a in (ax, bx):
        a.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


COST_SPANS = ((0, 20), (20, 200), (200, 500))  # steps since the reset, as --cost prints them


def step_cost(blocks: int = 8, steps: int = 500) -> dict[str, np.ndarray]:
    """s per ``env.step`` of hover-bend with the friction on (the default) and off, by step
    since the reset: (steps,) medians over interleaved blocks of ``steps`` random actions
    from a reset (by default a whole episode), so load on the machine hits both. The friction
    costs most while the arm first bends."""
    import gymnasium as gym

    import aecom_gym  # noqa: F401  (registers the IDs)

    envs = {"on": gym.make("AeCoM/hover-bend-v0").unwrapped,
            "off": gym.make("AeCoM/hover-bend-v0", hole_friction=0.0).unwrapped}
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 4)).astype(np.float32)
    times: dict[str, list[np.ndarray]] = {k: [] for k in envs}
    for block in range(blocks):
        for name, env in envs.items():
            env.reset(seed=block)
            spent = np.empty(steps)
            for i, a in enumerate(actions):
                start = time.perf_counter()
                env.step(a)
                spent[i] = time.perf_counter() - start
            times[name].append(spent)
    return {k: np.median(np.array(v), axis=0) for k, v in times.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images/hysteresis.png"))
    parser.add_argument("--cost", action="store_true",
                        help="instead: time env.step with the friction on and off")
    parser.add_argument("--solver-iterations", type=int, nargs="*", default=[],
                        help="also cycle with the Newton solver capped at these iterations")
    args = parser.parse_args(argv)
    if any(n < 1 for n in args.solver_iterations):
        parser.error("--solver-iterations must be whole numbers >= 1")
    if args.cost:
        t = step_cost()
        on, off = t["on"].mean(), t["off"].mean()
        print(f"env.step over an episode: friction on {1e6 * on:.0f} us, off {1e6 * off:.0f} "
              f"us, +{100 * (on / off - 1):.0f} %")
        for lo, hi in COST_SPANS:
            on, off = t["on"][lo:hi].mean(), t["off"][lo:hi].mean()
            print(f"  steps {lo}-{hi - 1} after the reset: on {1e6 * on:.0f} us, off "
                  f"{1e6 * off:.0f} us, +{100 * (on / off - 1):.0f} %")
        return
    mu = float(load_model().numeric(COEFFICIENT).data[0])
    cycles = {f"friction mu = {mu:g}": cycle(), "no friction": cycle(mu=0.0)}
    capped = {f"friction mu = {mu:g}, Newton capped at {n}": cycle(solver_iterations=n)
              for n in args.solver_iterations}
    print("| model | width max (N) | width mean (N) | peak tension (N) | bend gap max (deg) |")
    print("|---|---|---|---|---|")
    for label, c in {**cycles, **capped}.items():
        top, mean = c.width()
        print(f"| {label} | {top:.2f} | {mean:.2f} | {c.tension.max():.1f} "
              f"| {np.degrees(c.bend_gap()):.2f} |")
    env_rate = cycle(refresh_steps=20).width()[0]
    print(f"\nbounds refreshed every 20 ms (the env's flight tick): width max {env_rate:.2f} N")
    plot(cycles, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
