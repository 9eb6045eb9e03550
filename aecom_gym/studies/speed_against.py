"""Side by side with another commit: steps/s of every env ID and of the 8-world vector env,
``env.step`` over the naive physics it runs, and the first use in a new process.

    python -m aecom_gym.bench --against 26aa9ca             # 5 rounds
    python -m aecom_gym.bench --against 26aa9ca --rounds 7 --steps 300

The other commit is checked out into a temporary git worktree (so this must run from a git
checkout) and imported from there, with the same Python and packages as this checkout. Each
round measures both commits at once, each in a fresh single-threaded process on its own core
(``OMP_NUM_THREADS=1``, ``mujoco.batch`` with 1 thread): on a shared host whose speed drifts
by tens of percent within seconds, two processes that run together see the same drift, and
two that take turns do not. Each ratio is the median over the rounds of that round's ratio;
the absolute figures are medians too (with their range). Figures are CPU time
(``time.process_time``) under random actions after a 20-step warm-up; the first-use figures
are wall time, as a user waits for them, measured one process at a time.

- **steps/s**: ``env.step`` calls per CPU second, episodes reset as they end (in the time).
- **vector env, per world-step**: ``gym.make_vec(id, 8, vectorization_mode="vector_entry_point")``
  world-steps per CPU second.
- **over naive physics**: ``env.step``'s time over ``mj_step(nstep=substeps)`` replaying the
  physics of the same steps, each step followed at once by its replay: from the state the step
  started in, with the inputs it applied and the model as it left it (the episode's drawn
  robot, the hole friction's bounds and coefficients). What the env adds to MuJoCo. In this
  checkout the replay ends in the env's state bit for bit (``replay_exact``, the share of
  steps that did; the env's physics skips work, never changes it). The naive replay is a plain
  ``mj_step``, MuJoCo's profiling timers included, as a user's loop runs it; the **untimed**
  rows replay each step a second time with the timers paused, as this checkout's physics step
  pauses them (``aecom_gym.envs.timers``, loaded into either tree by path).
- **the vector env's ceiling**: the CPU time of this checkout's MuJoCo stepping inside that
  vector env (its physics backend's ``step``, timed in the same run), as world-steps/s, over
  the other commit's whole vector-env world-step, round by round: the speed the vector env
  would reach with no Python at all. Below 1.0, no change outside MuJoCo's stepping can bring
  the vector env to the other's speed.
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: the env ID of the vector-env rows
VECTOR_ID = "AeCoM/hover-bend-v0"

#: run in a fresh process with the measured tree first on sys.path; prints one JSON line
_MEASURE = r"""
import json, sys, time
import gymnasium as gym, mujoco, numpy as np
import importlib.util
import aecom_gym

steps = int(sys.argv[1])
# this checkout's pause of MuJoCo's profiling timers, loaded by path: the other tree may lack it
spec = importlib.util.spec_from_file_location("timers", sys.argv[3])
timers = importlib.util.module_from_spec(spec)
spec.loader.exec_module(timers)

def act(env, rng):
    return rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)

def single(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(20):
        env.step(act(env, rng))
    t, n = time.process_time(), 0
    while n < steps:
        _, _, term, trunc, _ = env.step(act(env, rng))
        n += 1
        if term or trunc:
            env.reset()
    step_s = (time.process_time() - t) / n
    # the naive physics, step by step: each env.step of a second block is followed at once by
    # mj_step(nstep=substeps) from the state it started in, with the inputs it applied (ctrl,
    # applied forces) and the model as it left it (the episode's robot, the hole friction's
    # bounds and coefficients that step set): the physics that step ran, without the env's
    # skipped work. Back to back, so both see the same drift of the host.
    m, d = u.model, u.data
    substeps = int(round(u.dt / m.opt.timestep))
    whole, inputs = mujoco.mjtState.mjSTATE_INTEGRATION, mujoco.mjtState.mjSTATE_USER
    start = np.empty(mujoco.mj_stateSize(m, whole))
    applied = np.empty(mujoco.mj_stateSize(m, inputs))
    twin = mujoco.MjData(m)
    env_s = physics = untimed = 0.0
    exact = 0
    for _ in range(steps):
        mujoco.mj_getState(m, d, start, whole)
        t = time.process_time()
        _, _, term, trunc, _ = env.step(act(env, rng))
        env_s += time.process_time() - t
        mujoco.mj_getState(m, d, applied, inputs)
        ends = 0
        for paused in (False, True):  # as a plain loop runs it, then with the timers paused
            mujoco.mj_setState(m, twin, start, whole)
            mujoco.mj_setState(m, twin, applied, inputs)
            t = time.process_time()
            if paused:
                with timers.PAUSE:
                    mujoco.mj_step(m, twin, nstep=substeps)
                untimed += time.process_time() - t
            else:
                mujoco.mj_step(m, twin, nstep=substeps)
                physics += time.process_time() - t
            ends += np.array_equal(twin.qpos, d.qpos) and np.array_equal(twin.qvel, d.qvel)
        exact += ends == 2
        if term or trunc:
            env.reset()
    env.close()
    # replay_exact: the share of steps whose replay ended in the env's state bit for bit
    return {"steps_per_s": 1.0 / step_s, "over_physics": env_s / physics,
            "over_untimed": env_s / untimed, "replay_exact": exact / steps}

# a list whose one entry adds up the CPU time of this tree's MuJoCo stepping in a vector env
# (its plant's physics backend, under the hole friction's refresh, wrapped); None in a tree
# without that backend (another commit)
def physics_clock(envs):
    plant = getattr(getattr(envs.unwrapped, "env", None), "plant", None)
    if plant is None:
        return None
    backend = getattr(plant.physics, "inner", plant.physics)
    spent, step = [0.0], backend.step
    def timed(*args, **kwargs):
        t = time.process_time()
        step(*args, **kwargs)
        spent[0] += time.process_time() - t
    backend.step = timed
    return spent

def vector(env_id, n_envs=8, vsteps=None):
    vsteps = vsteps or max(steps // 3, 30)
    envs = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    shape = envs.action_space.shape
    for _ in range(10):
        envs.step(rng.uniform(-1, 1, shape).astype(np.float32))
    clock = physics_clock(envs)
    t = time.process_time()
    for _ in range(vsteps):
        envs.step(rng.uniform(-1, 1, shape).astype(np.float32))
    dt = time.process_time() - t
    envs.close()
    return n_envs * vsteps / dt, None if clock is None else n_envs * vsteps / clock[0]

world_steps, physics_steps = vector(sys.argv[2])
out = {"ids": {i: single(i) for i in aecom_gym.ENV_IDS},
       "vector": world_steps, "vector_physics": physics_steps}
print(json.dumps(out))
"""

_FIRST_USE = r"""
import gymnasium as gym, numpy as np
import aecom_gym
env = gym.make("AeCoM/hover-bend-v0")
env.reset(seed=0)
env.step(np.zeros(env.action_space.shape, np.float32))
"""


def measure_args(steps: int) -> list[str]:
    """``_MEASURE``'s command line: steps per ID, the vector env's ID, this checkout's
    ``timers.py`` (the untimed naive replay's pause, for either tree)."""
    return [str(steps), VECTOR_ID, str(ROOT / "aecom_gym" / "envs" / "timers.py")]


def _env(tree: Path, **extra: str) -> dict:
    # OMP_NUM_THREADS=1 also gives mujoco.batch one thread (aecom_gym.envs.threads)
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", **extra}
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def _start(code: str, tree: Path, args: list[str], **extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code, *args], env=_env(tree, **extra),
                            cwd=tempfile.gettempdir(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen, tree: Path) -> str:
    out, err = proc.communicate()
    if proc.returncode:
        raise RuntimeError(f"measuring {tree} failed:\n{err[-3000:]}")
    return out


def _run(code: str, tree: Path, args: list[str], **extra: str) -> str:
    return _finish(_start(code, tree, args, **extra), tree)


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


def compare(rev: str, rounds: int, steps: int) -> dict:
    """Median figures of this checkout and of ``rev`` over ``rounds`` alternating rounds."""
    with tempfile.TemporaryDirectory() as tmp:
        other = checkout(rev, Path(tmp) / "tree")
        try:
            trees = {"this": ROOT, rev: other}
            runs: dict[str, list[dict]] = {k: [] for k in trees}
            for r in range(rounds):  # both at once: the same drift of the host for both
                procs = {name: _start(_MEASURE, tree, measure_args(steps))
                         for name, tree in trees.items()}
                for name, proc in procs.items():
                    runs[name].append(json.loads(_finish(proc, trees[name])))
                print(f"round {r + 1}/{rounds} measured", file=sys.stderr)
            starts = {name: first_use(tree) for name, tree in trees.items()}
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(other)], capture_output=True)
    return {"rev": rev, "rounds": rounds, "steps": steps, "runs": runs, "first_use": starts}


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


def _ratio(ours: list[dict], theirs: list[dict], *keys: str) -> str:
    """The median over rounds of each round's ratio, ours / theirs, with their range."""
    r = [a / b for a, b in zip(_values(ours, *keys), _values(theirs, *keys), strict=True)]
    return f"{statistics.median(r):.2f}x ({min(r):.2f}-{max(r):.2f})"


def format_table(m: dict) -> str:
    rev, runs = m["rev"], m["runs"]
    lines = [f"Side by side with `{rev}`: {m['rounds']} rounds, both commits at once "
             f"({m['steps']} steps per ID), CPU time, one thread each; medians (range), and "
             "the median of the rounds' ratios.", "",
             f"| figure | this checkout | {rev} | ratio |", "|---|---|---|---|"]
    for env_id in runs["this"][0]["ids"]:
        ours, theirs = (_median(runs[k], "ids", env_id, "steps_per_s") for k in ("this", rev))
        ratio = _ratio(runs["this"], runs[rev], "ids", env_id, "steps_per_s")
        lines.append(f"| {env_id}, steps/s | {ours[0]:,.0f} ({ours[1]:,.0f}-{ours[2]:,.0f}) | "
                     f"{theirs[0]:,.0f} ({theirs[1]:,.0f}-{theirs[2]:,.0f}) | {ratio} |")
    ours, theirs = (_median(runs[k], "vector") for k in ("this", rev))
    ratio = _ratio(runs["this"], runs[rev], "vector")
    lines.append(f"| 8-world vector env, world-steps/s | {ours[0]:,.0f} | {theirs[0]:,.0f} | "
                 f"{ratio} |")
    # the vector env's ceiling: a world-step can be no faster than its physics alone
    ceiling = [a["vector_physics"] / b["vector"]
               for a, b in zip(runs["this"], runs[rev], strict=True)]
    physics = _median(runs["this"], "vector_physics")
    lines.append(f"| 8-world vector env's ceiling: its MuJoCo stepping alone, world-steps/s "
                 f"(against the other's whole vector env) | {physics[0]:,.0f} | "
                 f"{theirs[0]:,.0f} | {statistics.median(ceiling):.2f}x "
                 f"({min(ceiling):.2f}-{max(ceiling):.2f}) |")
    for env_id in runs["this"][0]["ids"]:
        ours, theirs = (_median(runs[k], "ids", env_id, "over_physics") for k in ("this", rev))
        # the replay is the physics the env ran only where it ends in the env's state
        exact = (min(_values(runs[k], "ids", env_id, "replay_exact")) for k in ("this", rev))
        lines.append(f"| {env_id}, env.step / naive physics (replays ending in the env's "
                     "state bit for bit: {:.0%} / {:.0%}) | ".format(*exact)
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


def main(rev: str, rounds: int, steps: int) -> None:
    print(format_table(compare(rev, rounds, steps)))
