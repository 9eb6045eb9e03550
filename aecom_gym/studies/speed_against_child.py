"""One commit's side of ``bench --against``: a script, run in a fresh process per tree.

``speed_against`` runs this file's text with ``python -c`` and the measured tree first on
``PYTHONPATH``, so ``import aecom_gym`` is that tree's, whichever commit it is. It therefore
imports nothing else of the package it sits in; this checkout's pause of MuJoCo's profiling
timers (``aecom_gym/envs/timers.py``), which another commit may lack, is loaded by path.

Command line (``speed_against.measure_args``): steps per ID, steps per block, the vector env's
ID, the path of ``timers.py``, the pipe ends it takes and hands over its turns on, the env IDs
(this checkout's, so both processes run the same turns), the core to run on ("-": any), the
env kwargs as a Python literal (this checkout's ``--env-kwargs``; ``{}`` for the other
commit). It prints one JSON line: per ID the blocks' steps/s, their median, ``env.step`` over
the naive and the untimed naive physics and the share of exact replays; the vector env's
blocks of world-steps/s, their median, and the same of its MuJoCo stepping alone (None in a
tree without the physics backend it wraps); the monotonic time of each turn's start; the env
kwargs.
"""

from __future__ import annotations

import ast
import contextlib
import importlib.util
import json
import os
import sys
import time

import gymnasium as gym
import mujoco
import numpy as np

import aecom_gym  # noqa: F401  (the measured tree's: registers its IDs)

WARM_STEPS = 20  # steps before the timed ones: the kernels load, the flight settles


class Turns:
    """The turns this process takes on its core with the other commit's process.

    A turn is one ``with`` block: it waits for the other's byte on ``turn_in``, runs, then
    hands the core back with a byte on ``turn_out``. A timed block of one and the other's
    next block see the same contention of the core, which on a shared host changes over
    hundreds of ms. The other's exit (EOF, a closed pipe) ends the turns."""

    def __init__(self, turn_in: int, turn_out: int):
        self.turn_in, self.turn_out = turn_in, turn_out
        self.starts: list[float] = []  # CLOCK_MONOTONIC, one clock for both processes

    def __enter__(self) -> Turns:
        os.read(self.turn_in, 1)
        self.starts.append(time.monotonic())
        return self

    def __exit__(self, *exc) -> None:
        with contextlib.suppress(BrokenPipeError):
            os.write(self.turn_out, b".")


def act(env, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)


def single(env_id: str, steps: int, block: int, turn: Turns, timers,
           kwargs: dict | None = None) -> dict:
    """One ID's blocks of free steps/s, taking turns, then its ratios to naive physics; the
    env made with ``kwargs``."""
    with turn:
        env = gym.make(env_id, **(kwargs or {}))
        rng = np.random.default_rng(0)
        env.reset(seed=0)
        for _ in range(WARM_STEPS):
            env.step(act(env, rng))
    rates = []
    for _ in range(steps // block):
        with turn:
            t = time.process_time()
            for _ in range(block):
                _, _, term, trunc, _ = env.step(act(env, rng))
                if term or trunc:
                    env.reset()
            rates.append(block / (time.process_time() - t))
    with turn:  # one turn: a process that takes the core over runs cold for its first steps
        ratios = over_naive(env, rng, steps, block, timers)
    env.close()
    return {"blocks": rates, "steps_per_s": float(np.median(rates)), **ratios}


def over_naive(env, rng: np.random.Generator, steps: int, block: int, timers) -> dict:
    """``env.step`` over the naive physics of the same steps, plain and with MuJoCo's timers
    paused, and the share of steps whose replays ended in the env's state bit for bit.

    The naive physics of a step is ``mj_step(nstep=substeps)`` from the state it started in,
    with the inputs it applied (``mjSTATE_USER``) and the model as it left it (the hole
    friction's bounds and coefficients that step set), replayed after each block of free
    steps: work between two timed steps would evict the env's caches and slow it (measured
    +10-18 %). A step whose replay does not end in its end state (one of an earlier episode of
    the block, whose drawn robot the model no longer holds) is left out."""
    u = env.unwrapped
    m, d = u.model, u.data
    substeps = int(round(u.dt / m.opt.timestep))
    whole, inputs = mujoco.mjtState.mjSTATE_INTEGRATION, mujoco.mjtState.mjSTATE_USER
    size = mujoco.mj_stateSize(m, whole)
    start, end = np.empty((block, size)), np.empty((block, size))
    applied = np.empty((block, mujoco.mj_stateSize(m, inputs)))
    bounds, wraps = np.empty((block, m.ntendon)), np.empty((block, m.nwrap))
    step_s, reached = np.empty(block), np.empty(size)
    twin = mujoco.MjData(m)
    env_s = physics = untimed = 0.0
    exact = 0
    for _ in range(steps // block):
        for k in range(block):
            mujoco.mj_getState(m, d, start[k], whole)
            t = time.process_time()
            _, _, term, trunc, _ = env.step(act(env, rng))
            step_s[k] = time.process_time() - t
            mujoco.mj_getState(m, d, end[k], whole)
            mujoco.mj_getState(m, d, applied[k], inputs)
            bounds[k], wraps[k] = m.tendon_frictionloss, m.wrap_prm
            if term or trunc:
                env.reset()
        kept = m.tendon_frictionloss.copy(), m.wrap_prm.copy()
        for k in range(block):
            m.tendon_frictionloss[:], m.wrap_prm[:] = bounds[k], wraps[k]
            ends, spent = 0, [0.0, 0.0]
            for paused in (False, True):  # as a plain loop runs it, then untimed
                mujoco.mj_setState(m, twin, start[k], whole)
                mujoco.mj_setState(m, twin, applied[k], inputs)
                t = time.process_time()
                with timers.PAUSE if paused else contextlib.nullcontext():
                    mujoco.mj_step(m, twin, nstep=substeps)
                spent[paused] = time.process_time() - t
                mujoco.mj_getState(m, twin, reached, whole)
                ends += np.array_equal(reached, end[k])
            if ends == 2:
                exact += 1
                env_s, physics, untimed = env_s + step_s[k], physics + spent[0], \
                    untimed + spent[1]
        m.tendon_frictionloss[:], m.wrap_prm[:] = kept  # the model as the env left it
    return {"over_physics": env_s / physics, "over_untimed": env_s / untimed,
            "replay_exact": exact / (steps // block * block)}


def physics_clock(envs) -> list[float] | None:
    """A one-entry list that adds up the CPU time of this tree's MuJoCo stepping in the vector
    env ``envs`` (its plant's physics backend, under the hole friction's refresh, wrapped);
    None in a tree without that backend (another commit)."""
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


def vector(env_id: str, steps: int, block: int, turn: Turns, n_envs: int = 8,
           kwargs: dict | None = None) -> tuple[list[float], list[float] | None]:
    """The ``n_envs``-world vector env's blocks of world-steps/s, and of its MuJoCo stepping
    alone (None where the tree has no backend to time); the env made with ``kwargs``."""
    vblock = max(block // n_envs, 1)
    with turn:
        envs = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                            **(kwargs or {}))
        rng = np.random.default_rng(0)
        envs.reset(seed=0)
        shape = envs.action_space.shape
        for _ in range(10):
            envs.step(rng.uniform(-1, 1, shape).astype(np.float32))
        clock = physics_clock(envs)
    rates, physics = [], []
    for _ in range(max(steps // 3 // vblock, 4)):
        with turn:
            spent = 0.0 if clock is None else clock[0]
            t = time.process_time()
            for _ in range(vblock):
                envs.step(rng.uniform(-1, 1, shape).astype(np.float32))
            rates.append(n_envs * vblock / (time.process_time() - t))
            if clock is not None:
                physics.append(n_envs * vblock / (clock[0] - spent))
    envs.close()
    return rates, physics or None


def _timers(path: str):
    spec = importlib.util.spec_from_file_location("timers", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str]) -> None:
    steps, block, vector_id, timers_path, turn_in, turn_out, env_ids, cpu, kwargs = argv
    steps, block, kwargs = int(steps), int(block), ast.literal_eval(kwargs)
    if cpu != "-" and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {int(cpu)})  # the core both processes take turns on
    timers = _timers(timers_path)
    turn = Turns(int(turn_in), int(turn_out))
    ids = {i: single(i, steps, block, turn, timers, kwargs) for i in env_ids.split(",")}
    rates, physics = vector(vector_id, steps, block, turn, kwargs=kwargs)
    print(json.dumps({"ids": ids, "vector_blocks": rates, "vector": float(np.median(rates)),
                      "vector_physics_blocks": physics,
                      "vector_physics": None if physics is None else float(np.median(physics)),
                      "turn_starts": turn.starts, "env_kwargs": kwargs}))


if __name__ == "__main__":
    main(sys.argv[1:])
