"""Side by side with another commit: steps/s of every env ID and of the 8-world vector env,
``env.step`` over the naive physics it runs, and the first use in a new process.

    python -m aecom_gym.bench --against 26aa9ca             # 5 rounds
    python -m aecom_gym.bench --against 26aa9ca --rounds 7 --steps 300
    python -m aecom_gym.bench --against 26aa9ca --env-kwargs hole_friction=0   # what-if
    python -m aecom_gym.bench --against 26aa9ca --rounds 10 --runs 6   # the goals over runs

The other commit is checked out into a temporary git worktree (so this must run from a git
checkout) and imported from there, with the same Python and packages as this checkout. A round
runs both commits in fresh single-threaded processes (``OMP_NUM_THREADS=1``, ``mujoco.batch``
with 1 thread) pinned to one core, taking turns: each runs one block of work (a setup, or
``BLOCK`` timed steps), then hands the core to the other through a pipe. On a shared host a
core's speed jumps by tens of percent and stays for hundreds of ms (a sibling hyperthread's
load), independently on each core: a block and the other's block of the next turn (~15 ms
later) see nearly the same core, where two processes on two cores at once, or taking turns
for whole runs, do not. A round's ratio is the median over its blocks of each block's ratio to
the other's block of the next turn; the table gives the median over rounds of that (with its
range), and the absolute figures as medians too. Two rounds run at a time, one per core, with
the other commit first on the second. Figures are CPU time (``time.process_time``) under random
actions after a 20-step warm-up; the first-use figures are wall time, as a user waits for
them, measured one process at a time.

- **steps/s**: ``env.step`` calls per CPU second, episodes reset as they end (in the time); a
  median over blocks.
- **vector env, per world-step**: ``gym.make_vec(id, 8, vectorization_mode="vector_entry_point")``
  world-steps per CPU second.
- **over naive physics**: ``env.step``'s time over ``mj_step(nstep=substeps)`` replaying the
  physics of the same steps, in blocks of ``BLOCK`` free steps, each block followed by the
  replays of its steps: each from the state the step started in, with the inputs it applied
  and the model as it left it (the hole friction's bounds and coefficients). What the env adds
  to MuJoCo. A replay between two timed steps would evict the env's caches and slow it. Only
  steps whose replays end in the env's state bit for bit count (``replay_exact``, their share:
  the rest are an earlier episode's of the block, whose drawn robot the model no longer holds;
  the env's physics skips work, never changes it). One turn per ID: the ratio is within one
  process, and a process that takes the core over runs cold at first. The naive replay is a plain
  ``mj_step``, MuJoCo's profiling timers included, as a user's loop runs it; the **untimed**
  rows replay each step a second time with the timers paused, as this checkout's physics step
  pauses them (``aecom_gym.envs.timers``, loaded into either tree by path).
- **the vector env's ceiling**: the CPU time of this checkout's MuJoCo stepping inside that
  vector env (its physics backend's ``step``, timed in the same run), as world-steps/s, over
  the other commit's whole vector-env world-step, block by block: the speed the vector env
  would reach with no Python at all. Below 1.0, no change outside MuJoCo's stepping can bring
  the vector env to the other's speed.
- **env kwargs** (``--env-kwargs``): this checkout's envs, single and vector, are made with
  them, the other commit's with its defaults (it may not know them): the price of an option,
  such as ``hole_friction=0``, against the other commit. The table's heading names them.
- **first use**: a new process's ``import aecom_gym``, ``gym.make``, ``reset`` and one
  ``step``, with an empty numba cache (cold: compiles every kernel) and again with the cache
  it wrote (warm: what every later process pays).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from aecom_gym.studies import speed_goals

ROOT = Path(__file__).resolve().parents[2]
#: the env ID of the vector-env rows
VECTOR_ID = "AeCoM/hover-bend-v0"

#: one tree's measurement (``speed_against_child``), run as ``python -c`` text in a fresh
#: process with the measured tree first on ``PYTHONPATH``; prints one JSON line
_MEASURE = Path(__file__).with_name("speed_against_child.py").read_text()

_FIRST_USE = r"""
import gymnasium as gym, numpy as np
import aecom_gym
env = gym.make("AeCoM/hover-bend-v0")
env.reset(seed=0)
env.step(np.zeros(env.action_space.shape, np.float32))
"""


#: env steps per timed block, one turn on the core (~15 ms at 2,000 steps/s)
BLOCK = 30


def measure_args(steps: int, turn_in: int, turn_out: int, cpu: str = "-",
                 block: int = BLOCK, kwargs: dict | None = None) -> list[str]:
    """``speed_against_child``'s command line: steps per ID, steps per block, the vector
    env's ID, this checkout's ``timers.py`` (the untimed naive replay's pause, for either
    tree), the file descriptors it takes and hands over its turn on, this checkout's env IDs,
    the CPU it runs on (as ``core_drift.pins`` gives it; "-": any), the env kwargs (a Python
    literal, as ``--env-kwargs`` parses them: a tuple stays a tuple)."""
    import aecom_gym

    return [str(steps), str(block), VECTOR_ID, str(ROOT / "aecom_gym" / "envs" / "timers.py"),
            str(turn_in), str(turn_out), ",".join(aecom_gym.ENV_IDS),
            cpu, repr(kwargs or {})]


def pair(trees: dict[str, Path], first: str, steps: int, cpu: str,
         block: int = BLOCK, kwargs: dict[str, dict] | None = None) -> dict[str, dict]:
    """Both trees' measurements (``_MEASURE``) taking turns on one CPU (``cpu``, as
    ``core_drift.pins`` gives it; "-": unpinned), ``first`` starting, each tree's envs made
    with its ``kwargs`` entry (none: defaults): each process's output by name."""
    (a, tree_a), (b, tree_b) = sorted(trees.items(), key=lambda kv: kv[0] != first)
    kw = kwargs or {}
    a_in, b_out = os.pipe()  # b hands the turn to a
    b_in, a_out = os.pipe()  # a hands the turn to b
    os.write(b_out, b".")  # a starts
    procs = {a: _start(_MEASURE, tree_a,
                       measure_args(steps, a_in, a_out, cpu, block, kw.get(a)), (a_in, a_out)),
             b: _start(_MEASURE, tree_b,
                       measure_args(steps, b_in, b_out, cpu, block, kw.get(b)), (b_in, b_out))}
    for fd in (a_in, b_out, b_in, a_out):  # the children's own: EOF when one of them exits
        os.close(fd)
    outs = {name: _finish(proc, trees[name]) for name, proc in procs.items()}
    return {name: json.loads(out) for name, out in outs.items()}


def _env(tree: Path, **extra: str) -> dict:
    # OMP_NUM_THREADS=1 also gives mujoco.batch one thread (aecom_gym.envs.threads)
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", **extra}
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def _start(code: str, tree: Path, args: list[str], fds: tuple[int, ...] = (),
           **extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code, *args], env=_env(tree, **extra),
                            cwd=tempfile.gettempdir(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, pass_fds=fds)


def _finish(proc: subprocess.Popen, tree: Path) -> str:
    out, err = proc.communicate()
    if proc.returncode:
        raise RuntimeError(f"measuring {tree} failed:\n{err[-3000:]}")
    return out


def _run(code: str, tree: Path, args: list[str], fds: tuple[int, ...] = (),
         **extra: str) -> str:
    return _finish(_start(code, tree, args, fds, **extra), tree)


def first_use(tree: Path) -> tuple[float, float]:
    """(cold, warm) s of wall time: a new process's import, make, reset and step, with an
    empty numba cache and then with the cache the first wrote."""
    import time

    with tempfile.TemporaryDirectory() as cache:
        times = []
        for _ in range(2):
            t = time.perf_counter()
            _run(_FIRST_USE, tree, [], NUMBA_CACHE_DIR=cache)
            times.append(time.perf_counter() - t)
    return times[0], times[1]


def checkout(rev: str, into: Path) -> Path:
    """A detached worktree of ``rev`` at ``into`` (git must know ``rev``)."""
    done = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f",
                           str(into), rev], capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"--against {rev}: cannot check it out next to {ROOT} (a git "
                         f"checkout is needed): {done.stderr.strip()}")
    return into


def compare(rev: str, rounds: int, steps: int, env_kwargs: dict | None = None) -> dict:
    """Figures of this checkout (its envs made with ``env_kwargs``) and of ``rev`` (its
    defaults) over ``rounds`` rounds, two at a time (one per core, the other commit starting
    on the second), each a ``pair`` on its core."""
    from aecom_gym.studies.core_drift import pinnable_cores, pins, raw_mj_step

    host = [1e6 * raw_mj_step(2000, 5)]  # how loaded the host is, before and after
    cpus = pins(2, pinnable_cores())
    with tempfile.TemporaryDirectory() as tmp:
        other = checkout(rev, Path(tmp) / "tree")
        try:
            trees = {"this": ROOT, rev: other}
            runs: dict[str, list[dict]] = {k: [] for k in trees}
            for r in range(0, rounds, 2):
                n = min(2, rounds - r)
                with ThreadPoolExecutor(n) as pool:
                    done = list(pool.map(
                        lambda k: pair(trees, ("this", rev)[k], steps, cpus[k],
                                       kwargs={"this": env_kwargs}),
                        range(n)))
                for outs in done:
                    for name in trees:
                        runs[name].append(outs[name])
                print(f"round {r + n}/{rounds} measured", file=sys.stderr)
            host.append(1e6 * raw_mj_step(2000, 5))
            starts = {name: first_use(tree) for name, tree in trees.items()}
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(other)], capture_output=True)
    return {"rev": rev, "rounds": rounds, "steps": steps, "runs": runs, "first_use": starts,
            "raw_mj_step_us": tuple(host), "env_kwargs": dict(env_kwargs or {})}


def _values(rows: list[dict], *keys: str) -> list[float]:
    values = []
    for row in rows:
        for k in keys:
            row = row[k]
        values.append(row)
    return values


def _median(rows: list[dict], *keys: str) -> tuple[float, float, float]:
    values = _values(rows, *keys)
    return statistics.median(values), min(values), max(values)


def round_ratios(ours: list[dict], theirs: list[dict], key: str, their_key: str | None = None,
                 env_id: str | None = None) -> list[float]:
    """Each round's ratio, ours / theirs: the median over its blocks of each block's over the
    other's block of the next turn (``key`` of ours, ``their_key`` of theirs: lists of rates
    per block; of ``env_id``'s row, or of the run's own where None)."""
    def blocks(rows, k):
        return [row["ids"][env_id][k] if env_id else row[k] for row in rows]
    return [statistics.median(a / b for a, b in zip(x, y, strict=True))
            for x, y in zip(blocks(ours, key), blocks(theirs, their_key or key), strict=True)]


def _ratio(*args, **kwargs) -> str:
    """``round_ratios``' median over rounds, with their range."""
    r = round_ratios(*args, **kwargs)
    return f"{statistics.median(r):.2f}x ({min(r):.2f}-{max(r):.2f})"


def format_table(m: dict) -> str:
    rev, runs = m["rev"], m["runs"]
    lines = [f"Side by side with `{rev}`: {m['rounds']} rounds, two at a time, each the two "
             f"commits taking turns on one core in blocks of {BLOCK} steps ({m['steps']} steps "
             "per ID), CPU time, one thread each; medians (range), and the median of the "
             "rounds' ratios (a round's ratio: the median of its blocks' ratios to the "
             "other's block of the next turn). The host: a raw `mj_step` of the hovering "
             "robot (`studies.core_drift.raw_mj_step`) took {:.1f} us before the rounds and {:.1f} "
             "us after.{}"
             .format(*m["raw_mj_step_us"], _kwargs_note(m.get("env_kwargs"), rev)), "",
             f"| figure | this checkout | {rev} | ratio |", "|---|---|---|---|"]
    for env_id in runs["this"][0]["ids"]:
        ours, theirs = (_median(runs[k], "ids", env_id, "steps_per_s") for k in ("this", rev))
        ratio = _ratio(runs["this"], runs[rev], "blocks", env_id=env_id)
        lines.append(f"| {env_id}, steps/s | {ours[0]:,.0f} ({ours[1]:,.0f}-{ours[2]:,.0f}) | "
                     f"{theirs[0]:,.0f} ({theirs[1]:,.0f}-{theirs[2]:,.0f}) | {ratio} |")
    ours, theirs = (_median(runs[k], "vector") for k in ("this", rev))
    ratio = _ratio(runs["this"], runs[rev], "vector_blocks")
    lines.append(f"| 8-world vector env, world-steps/s | {ours[0]:,.0f} | {theirs[0]:,.0f} | "
                 f"{ratio} |")
    # the vector env's ceiling: a world-step can be no faster than its physics alone
    ceiling = _ratio(runs["this"], runs[rev], "vector_physics_blocks", "vector_blocks")
    physics = _median(runs["this"], "vector_physics")
    lines.append(f"| 8-world vector env's ceiling: its MuJoCo stepping alone, world-steps/s "
                 f"(against the other's whole vector env) | {physics[0]:,.0f} | "
                 f"{theirs[0]:,.0f} | {ceiling} |")
    for env_id in runs["this"][0]["ids"]:
        ours, theirs = (_median(runs[k], "ids", env_id, "over_physics") for k in ("this", rev))
        # the replay is the physics the env ran only where it ends in the env's state
        exact = (min(_values(runs[k], "ids", env_id, "replay_exact")) for k in ("this", rev))
        lines.append(f"| {env_id}, env.step / naive physics (steps whose replays ended in "
                     "the env's state bit for bit, the rest left out: {:.0%} / {:.0%}) | "
                     .format(*exact)
                     + f"{ours[0]:.3f} ({ours[1]:.2f}-{ours[2]:.2f}) | "
                     f"{theirs[0]:.3f} ({theirs[1]:.2f}-{theirs[2]:.2f}) | |")
    for env_id in runs["this"][0]["ids"]:
        ours, theirs = (_median(runs[k], "ids", env_id, "over_untimed") for k in ("this", rev))
        lines.append(f"| {env_id}, env.step / untimed naive physics (MuJoCo's profiling "
                     f"timers paused, as the env's step pauses them) | {ours[0]:.3f} "
                     f"({ours[1]:.2f}-{ours[2]:.2f}) | "
                     f"{theirs[0]:.3f} ({theirs[1]:.2f}-{theirs[2]:.2f}) | |")
    for i, kind in enumerate(("cold cache", "warm cache")):
        lines.append(f"| first make + reset + step in a new process, {kind} (s, wall) | "
                     f"{m['first_use']['this'][i]:.2f} | {m['first_use'][rev][i]:.2f} | |")
    return "\n".join(lines)


def _kwargs_note(kwargs: dict | None, rev: str) -> str:
    if not kwargs:
        return ""
    given = ", ".join(f"`{k}={v!r}`" for k, v in kwargs.items())
    return (f" This checkout's envs are made with {given} (first use aside); `{rev}`'s with its "
            "defaults.")


def main(rev: str, rounds: int, steps: int, env_kwargs: dict | None = None,
         runs: int = 1) -> None:
    """Print ``runs`` comparisons' tables, each as it ends, then (several runs) the goals over
    them (``speed_goals``); interrupted, the goals over the runs that ended."""
    summary = []
    try:
        for k in range(runs):
            m = compare(rev, rounds, steps, env_kwargs)
            m["end"] = time.strftime("%H:%M UTC", time.gmtime())
            heading = f"Run {k + 1} of {runs}, ended {m['end']}. " if runs > 1 else ""
            print(heading + format_table(m) + ("\n" if runs > 1 else ""), flush=True)
            summary.append(speed_goals.figures(m, round_ratios))
    finally:  # an interrupt keeps what the finished runs measured
        if runs > 1 and summary:
            print(speed_goals.summary_table(summary), flush=True)
