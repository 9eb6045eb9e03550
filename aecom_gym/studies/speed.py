"""The speed benchmark: env cost against raw MuJoCo, vector env scaling, PPO throughput
(``python -m aecom_gym.bench`` is the same command).

    python -m aecom_gym.studies.speed                              # full tables (a few minutes)
    python -m aecom_gym.studies.speed --quick                      # every row, short measurements
    python -m aecom_gym.studies.speed --write docs/performance.md  # also write them into that page
    python -m aecom_gym.studies.speed --against 26aa9ca            # side by side with a commit

Every figure is measured in this one run, and ratios compare measurements taken side by side
(interleaved blocks, median of repeats), because the machine is shared and noisy. Nothing here
asserts a time. ``--write`` replaces what sits between the page's ``<!-- bench:begin -->`` and
``<!-- bench:end -->`` lines and leaves the rest of the page as it is.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import aecom_gym
from aecom_gym.studies import speed_against, speed_split
from aecom_gym.studies.core_drift import raw_mj_step
from aecom_gym.studies.speed_replay import env_vs_physics
from aecom_gym.tasks.actions import ACTION_MODES

BLOCK_BEGIN, BLOCK_END = "<!-- bench:begin -->", "<!-- bench:end -->"


def median_time(fn, repeats: int) -> float:
    """The median of ``repeats`` wall times of ``fn()`` (s, ``time.perf_counter``)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def construction_and_reset(repeats: int) -> dict:
    gym.make("AeCoM/hover-bend-v0")  # first make compiles the model once per process
    make_s = median_time(lambda: gym.make("AeCoM/hover-bend-v0"), repeats)
    env = gym.make("AeCoM/hover-bend-v0")
    env.reset(seed=0)
    reset_s = median_time(lambda: env.reset(), repeats * 10)
    return {"make_ms": 1e3 * make_s, "reset_ms": 1e3 * reset_s}


def vector_rates(counts: tuple[int, ...], steps: int, repeats: int) -> dict[int, tuple]:
    """Native vector env at each world count: (env steps/s of all worlds, physics-only steps/s
    of the same worlds on the same threads), in interleaved blocks of ``steps`` steps (median of
    ``repeats``). The physics-only rate shows how well the machine's cores scaled in this run."""
    venvs = {}
    for n in counts:
        venvs[n] = gym.make_vec("AeCoM/hover-bend-v0", num_envs=n,
                                vectorization_mode="vector_entry_point")
        venvs[n].reset(seed=0)
        venvs[n].step(np.zeros((n, 4), np.float32))
    times = {(n, kind): [] for n in counts for kind in ("env", "physics")}
    for _ in range(repeats):
        for n, venv in venvs.items():
            actions = np.zeros((n, 4), np.float32)
            t = time.perf_counter()
            for _ in range(steps):
                venv.step(actions)
            times[n, "env"].append(time.perf_counter() - t)
            env = venv.unwrapped.env
            t = time.perf_counter()
            for _ in range(steps):
                env.step_physics()
            times[n, "physics"].append(time.perf_counter() - t)
    for venv in venvs.values():
        venv.close()
    return {n: tuple(n * steps / statistics.median(times[n, kind]) for kind in ("env", "physics"))
            for n in counts}


def batch_scaling(nstep: int, gap_s: float, calls: int, repeats: int) -> dict[str, float]:
    """What the machine lets 2 worlds gain over 1 on ``mujoco.batch`` alone, without the env:
    2-world over 1-world steps/s of hover-bend's physics in flight (the env's own physics
    step of ``nstep`` substeps, collision detection off as the floor gate does), for calls back
    to back and for calls ``gap_s`` apart. The gap is busy Python holding the GIL, like the
    env's own work between its physics calls: while it runs, the pool's second thread has
    nothing to do. Each figure is the median over ``repeats`` interleaved blocks of ``calls``
    calls; the gap is not counted in the time."""
    from aecom_gym.envs.physics import BatchedWorlds
    from aecom_gym.model import load_model

    models = {n: [load_model() for _ in range(n)] for n in (1, 2)}
    worlds = {n: BatchedWorlds(models[n], nthread=n) for n in models}
    hover = models[1][0].key("hover").id

    def block(physics: BatchedWorlds, gap: float) -> float:
        physics.batch.reset(keyframe=hover)
        ids, clear = np.arange(physics.num_worlds), np.ones(physics.num_worlds, dtype=bool)
        stepping = 0.0
        for _ in range(calls):
            end = time.perf_counter() + gap
            while time.perf_counter() < end:  # the env's Python, on the caller's core
                pass
            t = time.perf_counter()
            physics.step(ids, nstep, clear)
            stepping += time.perf_counter() - t
        return stepping / physics.num_worlds

    out = {}
    for name, gap in (("back_to_back", 0.0), ("with_gap", gap_s)):
        ratios = [block(worlds[1], gap) / block(worlds[2], gap) for _ in range(repeats)]
        out[name] = statistics.median(ratios)
    return out


def ppo_throughput(env_ids: tuple[str, ...], timesteps: int, num_envs: int = 1,
                   rounds: int = 1) -> list[dict]:
    """PPO env steps/s of each ID, and the share of wall time spent stepping its env(s), with
    one torch thread (train.py's setting) and the same PPO settings for every ID.

    The IDs train side by side: in each of ``rounds`` rounds every ID's PPO learns
    ``timesteps / rounds`` more steps, so a slow spell of the machine slows all of them. One
    env: the plain ``gym.make`` env. Several: AeCoM's native vector env through
    ``aecom_gym.sb3.SB3VecEnv``, and any other ID in SB3's ``DummyVecEnv`` (its usual vector
    env). An ID that cannot be made (gymnasium's MuJoCo envs missing) gets NaN figures.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

    from aecom_gym.sb3 import SB3VecEnv

    class TimedVecEnv(VecEnvWrapper):
        """Accumulates the wall time spent stepping the wrapped vector env."""

        seconds = 0.0

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            t = time.perf_counter()
            out = self.venv.step_wait()
            self.seconds += time.perf_counter() - t
            return out

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as train.py: a 64x64 MLP gains nothing from more, and torch's
    # idle threads would spin against MuJoCo's physics threads (measured: -20 % steps/s)
    runs = []
    for env_id in env_ids:
        try:
            if num_envs > 1 and env_id.startswith("AeCoM/"):
                venv = SB3VecEnv(env_id, num_envs=num_envs)
            else:
                venv = DummyVecEnv([lambda env_id=env_id: gym.make(env_id)] * num_envs)
        except Exception as err:  # noqa: BLE001  (reported in the table instead)
            runs.append({"env": f"{env_id} (unavailable: {type(err).__name__})"})
            continue
        venv = TimedVecEnv(venv)
        model = PPO("MlpPolicy", venv, n_steps=1024 // num_envs, batch_size=256, n_epochs=10,
                    seed=0, device="cpu", verbose=0)
        runs.append({"env": env_id, "model": model, "venv": venv, "wall": 0.0})
    try:
        for _ in range(rounds):
            for run in runs:
                if "model" in run:
                    t = time.perf_counter()
                    run["model"].learn(timesteps // rounds, reset_num_timesteps=False)
                    run["wall"] += time.perf_counter() - t
    finally:
        torch.set_num_threads(threads)
        for run in runs:
            if "venv" in run:
                run["venv"].close()
    return [{"env": r["env"], "steps_per_s": r["model"].num_timesteps / r["wall"],
             "env_share": r["venv"].seconds / r["wall"]} if "model" in r else
            {"env": r["env"], "steps_per_s": float("nan"), "env_share": float("nan")}
            for r in runs]


def env_rows() -> list[tuple[str, str]]:
    """The (env ID, action mode) rows: every mode of every ID; aerial-grasp in its two set-point
    modes only (without a set point the UAV cannot reach its object, so the task has no use for
    ``rotors`` or ``ctbr``)."""
    return [(env_id, mode) for env_id in aecom_gym.ENV_IDS
            for mode in (ACTION_MODES if env_id != "AeCoM/aerial-grasp-v0"
                         else ("arm+setpoint", "arm"))]


def machine() -> str:
    """A short description of this machine: CPU count and model."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} CPUs ({model})"


def measure(quick: bool) -> dict:
    """Every figure of the tables, measured in this one run (``quick``: short blocks).

    Returns a dict: ``raw_s`` (s per mj_step), ``env`` (``env_vs_physics`` rows), ``make``
    (``construction_and_reset``), ``first_use`` ((cold, warm) s), ``split`` (env ID ->
    ``speed_split.cost_split``), ``vector`` (world count -> (env steps/s, physics-only
    steps/s)), ``gap_us`` and ``scaling`` (``batch_scaling``), ``ppo`` (env count -> (AeCoM
    row, Hopper row) of ``ppo_throughput``), and ``quick``, ``date``, ``machine``.
    """
    steps, repeats = (50, 3) if quick else (300, 7)
    out = {"quick": quick, "date": time.strftime("%Y-%m-%d"), "machine": machine()}
    out["raw_s"] = raw_mj_step(steps * 10, repeats)
    out["env"] = env_vs_physics(env_rows(), steps, repeats)
    out["make"] = construction_and_reset(3 if quick else 10)
    out["first_use"] = speed_against.first_use(speed_against.ROOT)
    out["split"] = {env_id: speed_split.cost_split(env_id, 2 * steps)
                    for env_id in aecom_gym.ENV_IDS}
    out["vector"] = vector_rates((1, 2, 8), max(steps // 8, 12), 2 * repeats)
    hover = next(r for r in out["env"] if (r["env"], r["mode"]) == ("AeCoM/hover-bend-v0", "arm"))
    out["one_world_physics_us"] = hover["physics_us"]
    out["gap_us"] = hover["overhead_us"]
    substeps = gym.make("AeCoM/hover-bend-v0").unwrapped.substeps  # per env.step
    out["scaling"] = batch_scaling(substeps, 1e-6 * out["gap_us"], max(steps // 2, 25),
                                   2 * repeats)
    out["ppo"] = {n: tuple(ppo_throughput(("AeCoM/hover-bend-v0", "Hopper-v5"),
                                          2048 if quick else 20480, n, rounds=2 if quick else 4))
                  for n in (1, 8)}
    return out


def _env_tables(m: dict) -> list[str]:
    lines = ["| raw physics | value |", "|---|---|",
             f"| mj_step in flight, noisy controls | {1e6 * m['raw_s']:.1f} us "
             f"({1 / m['raw_s']:,.0f} steps/s) |", ""]
    lines += ["| env ID | action mode | env.step (us) | its physics (us) | ratio | overhead (us) "
              "| naive physics (us) | env.step / naive | real-time factor |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['env']} | {r['mode']} | {r['step_us']:.0f} | {r['physics_us']:.0f} | "
              f"{r['ratio']:.2f} | {r['overhead_us']:.0f} | {r['naive_us']:.0f} | "
              f"{r['over_naive']:.2f} | {r['rtf']:.0f}x |" for r in m["env"]]
    c = m["make"]
    lines += ["", "| construction and reset | value |", "|---|---|",
              f"| gym.make (model compiled once per process) | {c['make_ms']:.1f} ms |",
              f"| reset | {c['reset_ms']:.2f} ms |",
              "| a new process's import, make, reset and step: numba cache cold / warm (wall) | "
              f"{m['first_use'][0]:.1f} s / {m['first_use'][1]:.2f} s |", ""]
    lines += ["Where one step goes (us per step, `aecom_gym.studies.speed_split`):", ""]
    return lines + speed_split.split_table(m["split"])


def _vector_tables(m: dict) -> list[str]:
    rates, one_world_physics = m["vector"], m["one_world_physics_us"]
    lines = ["| native vector env (hover-bend, arm) | env steps/s, all worlds | us per world-step "
             "| vs 1 world | physics alone, vs 1 world | per world-step / one world's physics |",
             "|---|---|---|---|---|---|"]
    for n, (rate, physics_rate) in rates.items():
        lines.append(f"| {n} world{'s' if n > 1 else ''} | {rate:,.0f} | {1e6 / rate:,.0f} | "
                     f"{rate / rates[1][0]:.2f}x | {physics_rate / rates[1][1]:.2f}x | "
                     f"{1e6 / rate / one_world_physics:.2f} |")
    s = m["scaling"]
    lines += ["", "| mujoco.batch alone, hover-bend's physics in flight | 2 worlds vs 1 |",
              "|---|---|", f"| calls back to back | {s['back_to_back']:.2f}x |",
              f"| calls {m['gap_us']:.0f} us apart (busy Python, as the env's overhead) | "
              f"{s['with_gap']:.2f}x |", ""]
    return lines


def _ppo_tables(m: dict) -> list[str]:
    lines = []
    for n, (ours, hopper) in m["ppo"].items():
        kind = "1 env" if n == 1 else f"{n} envs (AeCoM: native vector env; Hopper: DummyVecEnv)"
        lines += [f"| PPO, {kind}, same settings | env steps/s | env share of wall time |",
                  "|---|---|---|"]
        lines += [f"| {r['env']} | {r['steps_per_s']:,.0f} | {100 * r['env_share']:.0f} % |"
                  for r in (ours, hopper)]
        ratio = ours["steps_per_s"] / hopper["steps_per_s"]
        lines += [f"| ratio hover-bend / Hopper-v5 | {ratio:.2f} | |", ""]
    return lines


def format_tables(m: dict) -> str:
    """The markdown tables of one ``measure`` result, headed by the command, date and machine."""
    command = f"python -m aecom_gym.studies.speed{' --quick' if m['quick'] else ''}"
    lines = [f"Measured by `{command}` on {m['date']}, {m['machine']}, one run.", ""]
    lines += _env_tables(m) + _vector_tables(m) + _ppo_tables(m)
    return "\n".join(lines).rstrip("\n")


def run(quick: bool) -> str:
    """Measure and format: the tables as markdown."""
    return format_tables(measure(quick))


def block_span(text: str, name: str = "the page") -> tuple[int, int]:
    """(start, stop) of what lies between the text's ``BLOCK_BEGIN`` and ``BLOCK_END`` markers.
    Raises ``ValueError`` unless there is exactly one of each, in that order."""
    begins, ends = text.count(BLOCK_BEGIN), text.count(BLOCK_END)
    if begins != 1 or ends != 1:
        raise ValueError(f"{name}: expected one {BLOCK_BEGIN} and one {BLOCK_END}, found "
                         f"{begins} and {ends}")
    start, stop = text.index(BLOCK_BEGIN) + len(BLOCK_BEGIN), text.index(BLOCK_END)
    if stop < start:
        raise ValueError(f"{name}: {BLOCK_END} comes before {BLOCK_BEGIN}")
    return start, stop


def write_page(path: Path, tables: str) -> None:
    """Replace what lies between the page's markers with ``tables``; every other byte of the
    page stays as it was. A page without exactly one marker pair raises ``ValueError`` and is
    left untouched."""
    text = Path(path).read_text()
    start, stop = block_span(text, str(path))
    Path(path).write_text(f"{text[:start]}\n{tables.strip()}\n{text[stop:]}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="short measurements, every row")
    p.add_argument("--write", type=Path, metavar="PAGE",
                   help="also write the tables into PAGE, between its bench:begin/end markers "
                        "(e.g. docs/performance.md)")
    p.add_argument("--against", metavar="REV",
                   help="instead: this checkout side by side with git revision REV "
                        "(aecom_gym.studies.speed_against)")
    p.add_argument("--rounds", type=int, default=5, help="with --against: rounds")
    p.add_argument("--steps", type=int, default=300, help="with --against: steps per ID")
    p.add_argument("--runs", type=int, default=1,
                   help="with --against: whole comparisons, one after another, then the goals "
                        "over them (aecom_gym.studies.speed_goals)")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="with --against: kwargs for this checkout's envs (e.g. hole_friction=0); "
                        "the other commit's keep their defaults")
    args = p.parse_args(argv)
    if args.env_kwargs and args.against is None:
        p.error("--env-kwargs needs --against")
    if args.runs != 1 and args.against is None:
        p.error("--runs needs --against")
    if args.against is not None:
        from aecom_gym._cli_args import parse_key_values

        if args.rounds < 1 or args.steps < 1 or args.runs < 1:
            p.error("--rounds, --steps and --runs must be positive integers")
        try:
            env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
            for env_id in aecom_gym.ENV_IDS:  # a bad kwarg fails here, not in a child
                gym.make(env_id, **env_kwargs).close()
        except (TypeError, ValueError) as err:
            p.error(f"--env-kwargs: {err}")
        speed_against.main(args.against, args.rounds, args.steps, env_kwargs, args.runs)
        return
    if args.write is not None:  # fail before minutes of measuring, not after
        try:
            block_span(args.write.read_text(), str(args.write))
        except (OSError, ValueError) as err:
            p.error(f"--write: {err}")
    tables = run(args.quick)
    print(tables)
    if args.write is not None:
        write_page(args.write, tables)


if __name__ == "__main__":
    main()
