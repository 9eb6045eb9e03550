"""Where one ``env.step`` goes: physics, friction, sensing, flight control, task and the rest.

Part of ``python -m aecom_gym.studies.speed``. The env's own methods are wrapped with counters
(``time.perf_counter``: a CPU-time clock costs a system call per reading, more than some of
the calls it would time) that charge each call's time, less that of the wrapped calls inside
it, to a part:

==================  ========================================================================
part                what it times
==================  ========================================================================
physics             the substeps in MuJoCo (``mj_step``), friction rows included
friction rows       of physics: the same substeps replayed on the visited states with the
                    friction bounds zeroed, subtracted from them (what the rows cost MuJoCo)
friction bounds     the capstan bounds written into the models before each tick's substeps
sensing             the true signals, the sensor model's readings and the flight-tick inputs
flight control      the flight controller's tick (or the rate loop's)
task                the episode core: set points, commands, slack, estimates, observation,
                    reward, info and termination
plant checks        tensions, divergence and crash checks
rest                ``env.step``'s remainder: the Gymnasium wrappers, the one-world API, the
                    control-tick loop, wind and contact gating
==================  ========================================================================

The wrappers add ~0.2 us per wrapped call, charged to the part of their caller ("rest" for
the outermost); the totals are per step.

``python -m aecom_gym.studies.speed_split [ID]`` prints the finer split the parts add up from:
every method on the step's path (``STEP_METHODS``), each charged its time less that of the
wrapped methods it calls, biggest first; "outside" is ``env.step``'s remainder. With
``--physics`` it prints the env's own ``mj_step`` calls against the naive replay of their
states (``physics_in_env``); with ``--timers``, what MuJoCo's profiling timers cost a plain
``mj_step`` on the states the env visits (``timer_cost``; the env's steps pause them).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from contextlib import nullcontext

import gymnasium as gym
import mujoco
import numpy as np

# free env steps between replays, as --against runs them: a replay between two timed steps
# would slow the env
from aecom_gym.studies.speed_against import BLOCK

PARTS = ("physics", "friction rows", "friction bounds", "sensing", "flight control", "task",
         "plant checks", "rest")


class _Exclusive:
    """Time of wrapped calls, each charged to its part less its wrapped callees."""

    def __init__(self):
        self.parts: Counter = Counter()
        self._stack: list[float] = []  # the callees' time of each open call

    def wrap(self, obj, name: str, part: str) -> None:
        inner = getattr(obj, name)

        def timed(*args, **kwargs):
            self._stack.append(0.0)
            t = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                spent = time.perf_counter() - t
                callees = self._stack.pop()
                self.parts[part] += spent - callees
                if self._stack:
                    self._stack[-1] += spent

        object.__setattr__(obj, name, timed)  # an instance attribute, frozen dataclasses too


def _random_action(env, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)


def _timed_steps(env, ex: _Exclusive, rng: np.random.Generator, steps: int) -> float:
    """Seconds of ``steps`` calls of ``env.step`` under random actions (episodes reset as they
    end, in the time), after a warm-up that the wrapped methods' counters ``ex`` forget."""
    for _ in range(20):  # the first calls compile or load the kernels
        env.step(_random_action(env, rng))
    ex.parts.clear()
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(_random_action(env, rng))
        if term or trunc:
            env.reset()
    return time.perf_counter() - t


def _instrument(env) -> _Exclusive:
    u = env.unwrapped
    plant, episode, ex = u.plant, u.episode, _Exclusive()
    physics = plant.physics
    if hasattr(physics, "capstan"):  # the friction bounds run inside the physics' step
        ex.wrap(physics, "step", "friction bounds")
        ex.wrap(physics.inner, "step", "physics")
    else:
        ex.wrap(physics, "step", "physics")
    ex.wrap(plant, "true_signals", "sensing")
    for name in ("read", "flight_inputs"):
        ex.wrap(plant.sensors, name, "sensing")
    ex.wrap(plant, "_rotor_command", "flight control")
    for name in ("tensions", "diverged", "crashed"):
        ex.wrap(plant, name, "plant checks")
    for name in ("begin_step", "end_step", "observation", "reward_terms", "info",
                 "spool_goals", "gripper_opening"):
        ex.wrap(episode, name, "task")
    ex.wrap(u.observer, "estimate", "task")
    ex.wrap(u.task, "terminated", "task")
    return ex


#: the methods ``method_split`` times: (path of their owner from the unwrapped env, names)
STEP_METHODS = (
    ("", ("begin_step", "control_tick", "step_physics", "end_step", "_read_sensors",
          "_true_signals", "_view", "_info")),
    ("actions", ("validate", "spool_goals", "gripper_opening")),
    ("episode", ("begin_step", "update_task", "end_step", "observation", "reward_terms",
                 "info")),
    ("observer", ("estimate", "build")),
    ("task", ("update", "observation", "reward", "info", "terminated")),
    ("plant", ("queue_servo_goals", "set_gripper", "control_tick", "_rotor_command",
               "step_physics", "tensions", "diverged", "crashed", "true_signals")),
    ("plant.sensors", ("read", "flight_inputs")),
    ("plant.physics", ("step",)),
    ("plant.physics.inner", ("step", "_mj_step")),
    ("plant.physics.capstan", ("apply_world",)),
)


def method_split(env_id: str, steps: int, action_mode: str = "arm") -> dict[str, float]:
    """us per ``env.step`` in each of ``STEP_METHODS`` (as ``"Class.method"``, exclusive of
    the wrapped methods it calls) and ``"outside"`` (``env.step``'s remainder: the Gymnasium
    wrappers, the one-world API, the info row), under random actions."""
    env = gym.make(env_id, action_mode=action_mode)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    ex = _Exclusive()
    for path, names in STEP_METHODS:
        owner = env.unwrapped
        for attr in filter(None, path.split(".")):
            owner = getattr(owner, attr, None)
        for name in names if owner is not None else ():
            if callable(getattr(owner, name, None)):
                ex.wrap(owner, name, f"{type(owner).__name__}.{name}")
    total = 1e6 * _timed_steps(env, ex, rng, steps) / steps
    env.close()
    out = {k: 1e6 * v / steps for k, v in sorted(ex.parts.items(), key=lambda kv: -kv[1])}
    out["outside"] = total - sum(out.values())
    out["total"] = total
    return out


def physics_in_env(env_id: str, steps: int, action_mode: str = "arm") -> tuple[float, float]:
    """(us per control step of the env's own ``mj_step`` calls, us of ``mj_step(nstep=
    substeps)`` replayed from the state each step's physics started in), in one process under
    random actions: what the env's physics costs against the naive physics ``python -m
    aecom_gym.bench`` divides by.

    The env runs ``BLOCK`` steps freely, then each is replayed on a scratch ``MjData`` with
    the inputs and hole-friction fields (``tendon_frictionloss``, ``wrap_prm``) it stepped
    with. Only steps whose replay ends in the env's integration state bit for bit count (a
    reset within the block draws a new robot into the model, so the steps of the episode
    before it drop out); ``steps`` counted steps are measured."""
    env = gym.make(env_id, action_mode=action_mode)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    world = getattr(u.physics, "inner", u.physics)  # the SingleWorld under the friction
    m, d, n = u.model, u.data, u.frame_skip
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    size = mujoco.mj_stateSize(m, kind)
    spent, record, mj_step, inner_step = [0.0], [], world._mj_step, world.step

    def timed(nstep: int) -> None:
        t = time.perf_counter()
        mj_step(nstep)
        spent[0] += time.perf_counter() - t

    def recorded(*args, **kwargs) -> None:
        start, end = np.empty(size), np.empty(size)
        mujoco.mj_getState(m, d, start, kind)
        fields = (m.tendon_frictionloss.copy(), m.wrap_prm.copy())
        spent[0] = 0.0
        inner_step(*args, **kwargs)
        mujoco.mj_getState(m, d, end, kind)
        record.append((start, end, fields, spent[0]))

    world._mj_step, world.step = timed, recorded  # instance attributes shadow the methods
    scratch, end = mujoco.MjData(m), np.empty(size)
    in_env = replay = 0.0
    counted, warm = 0, 20  # the first steps load the kernels
    for _ in range(20 * (1 + steps // BLOCK)):  # far more blocks than a normal run needs
        if counted == steps:
            break
        record.clear()
        for _ in range(BLOCK):
            _, _, term, trunc, _ = env.step(_random_action(env, rng))
            if term or trunc:
                env.reset()
        saved = m.tendon_frictionloss.copy(), m.wrap_prm.copy()
        for start, final, (bounds, wrap), ours in record[warm:]:
            m.wrap_prm[:] = wrap
            naive = replayed(m, scratch, start, bounds, n)
            mujoco.mj_getState(m, scratch, end, kind)
            if np.array_equal(end, final) and counted < steps:
                in_env, replay, counted = in_env + ours, replay + naive, counted + 1
        m.tendon_frictionloss[:], m.wrap_prm[:] = saved
        warm = 0
    del world._mj_step, world.step
    env.close()
    if counted < steps:
        raise RuntimeError(f"{env_id}: {counted} of {steps} replays ended in the env's state")
    return 1e6 * in_env / steps, 1e6 * replay / steps


def replayed(model: mujoco.MjModel, scratch: mujoco.MjData, state: np.ndarray,
             bounds: np.ndarray | float, nstep: int, clock=time.perf_counter) -> float:
    """Seconds of ``mj_step(nstep)`` from the ``mjSTATE_INTEGRATION`` ``state`` on ``scratch``,
    with the hole-friction ``bounds`` in the model (left there), timed by ``clock`` (wall time;
    ``time.process_time`` for CPU time)."""
    mujoco.mj_setState(model, scratch, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    model.tendon_frictionloss[:] = bounds
    t = clock()
    mujoco.mj_step(model, scratch, nstep=nstep)
    return clock() - t


def timer_cost(env_id: str, steps: int, rounds: int = 5,
               action_mode: str = "arm") -> tuple[float, float]:
    """(us per ``mj_step`` with MuJoCo's profiling timers on, us with them paused as the env's
    physics step pauses them): one control step of ``mj_step(nstep=substeps)`` replayed from
    each of ``steps`` states the env visits under random actions, in ``rounds`` interleaved
    rounds (``replayed``'s times, medians), each state with the friction bounds its step set
    (the hole tendons' coefficients stay the last step's)."""
    from aecom_gym.envs.timers import PAUSE

    if not PAUSE.active:
        raise RuntimeError("this MuJoCo library does not export mjcb_time: nothing to pause")
    env = gym.make(env_id, action_mode=action_mode)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    states = visited_states(env, lambda: _random_action(env, rng), steps)
    m, scratch, n = u.model, mujoco.MjData(u.model), u.frame_skip

    def block(paused: bool) -> float:
        spent = 0.0
        for s, bounds in states:
            with PAUSE if paused else nullcontext():
                spent += replayed(m, scratch, s, bounds, n)
        return 1e6 * spent / (len(states) * n)

    times = [(block(False), block(True)) for _ in range(rounds)]
    env.close()
    return tuple(float(np.median([t[i] for t in times])) for i in (0, 1))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description="us per env.step in each method of its path")
    p.add_argument("env_id", nargs="?", default="AeCoM/hover-bend-v0")
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--action-mode", default="arm")
    p.add_argument("--physics", action="store_true",
                   help="the env's own mj_step calls against the naive replay of their states")
    p.add_argument("--timers", action="store_true",
                   help="what MuJoCo's profiling timers cost a plain mj_step, on and paused")
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error("--steps must be a positive integer")
    if args.timers:
        on, off = timer_cost(args.env_id, min(args.steps, 200))
        print(f"{args.env_id} ({args.action_mode}): mj_step {on:.2f} us with MuJoCo's timers, "
              f"{off:.2f} us paused, ratio {off / on:.3f}")
        return
    if args.physics:
        ours, naive = physics_in_env(args.env_id, args.steps, args.action_mode)
        print(f"{args.env_id} ({args.action_mode}), {args.steps} steps: the env's mj_step "
              f"{ours:.0f} us per step, the naive replay {naive:.0f} us, ratio {ours / naive:.2f}")
        return
    split = method_split(args.env_id, args.steps, args.action_mode)
    print(f"{args.env_id} ({args.action_mode}), {args.steps} steps under random actions, "
          "one process; us per step, each method less the wrapped methods it calls\n")
    print("| method | us per step |\n|---|---|")
    for name, us in split.items():
        print(f"| {name} | {us:.1f} |")


def visited_states(env, act, steps: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """After each of ``steps`` steps of ``env`` (one world) under the actions ``act()``
    returns: (the ``mjSTATE_INTEGRATION`` state, the hole-friction bounds the env set), where a
    replay of the env's physics starts (``mj_setState``, then ``mj_step(nstep=substeps)``)."""
    u = env.unwrapped
    m, d = u.model, u.data
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    states = []
    for _ in range(steps):
        env.step(act())
        s = np.empty(mujoco.mj_stateSize(m, kind))
        mujoco.mj_getState(m, d, s, kind)
        states.append((s, m.tendon_frictionloss.copy()))
    return states


def random_states(env_id: str, steps: int, seed: int):
    """``visited_states`` of ``steps`` random-action steps of a new ``env_id`` env from
    ``seed``: (the env's model, which the replays may edit; substeps per control step; the
    states)."""
    env = gym.make(env_id)
    model = env.unwrapped.model
    substeps = int(round(env.unwrapped.dt / model.opt.timestep))
    env.action_space.seed(seed)
    env.reset(seed=seed)
    states = visited_states(env, env.action_space.sample, steps)
    env.close()
    return model, substeps, states


def _friction_rows(env, rng: np.random.Generator, steps: int) -> tuple[float, float]:
    """(s per step of the substeps with the friction bounds the env set, s per step with them
    zeroed), on states the env visits (one world)."""
    u = env.unwrapped
    m = u.model
    states = visited_states(env, lambda: _random_action(env, rng), steps)
    scratch, times = mujoco.MjData(m), [0.0, 0.0]
    saved = m.tendon_frictionloss.copy()
    for s, loss in states:
        for i, bounds in enumerate((loss, np.zeros_like(loss))):
            times[i] += replayed(m, scratch, s, bounds, u.frame_skip)
    m.tendon_frictionloss[:] = saved
    return times[0] / steps, times[1] / steps


def cost_split(env_id: str, steps: int, action_mode: str = "arm") -> dict[str, float]:
    """us per ``env.step`` of each part (``PARTS``) and ``"total"``, under random actions."""
    env = gym.make(env_id, action_mode=action_mode)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    ex = _instrument(env)
    total = _timed_steps(env, ex, rng, steps)
    out = {k: 1e6 * v / steps for k, v in ex.parts.items()}
    with_rows, without = _friction_rows(env, rng, min(steps, 60))
    env.close()
    rows = max(0.0, with_rows - without) / with_rows * out.get("physics", 0.0)
    out["friction rows"] = rows
    out["physics"] = out.get("physics", 0.0) - rows
    out["total"] = 1e6 * total / steps
    out["rest"] = out["total"] - sum(out.get(k, 0.0) for k in PARTS if k != "rest")
    return {k: out.get(k, 0.0) for k in (*PARTS, "total")}


def split_table(rows: dict[str, dict[str, float]]) -> list[str]:
    """Markdown: one row per env ID, us per step of each part and the total."""
    lines = ["| env (arm) | " + " | ".join(PARTS) + " | total (us) |",
             "|---|" + "---|" * (len(PARTS) + 1)]
    for env_id, parts in rows.items():
        cells = [f"{parts[k]:.0f}" for k in PARTS]
        name = env_id.split("/", 1)[-1]  # the short name: the full ID heads other tables' rows
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {parts['total']:.0f} |")
    return lines + [""]


if __name__ == "__main__":
    main()
