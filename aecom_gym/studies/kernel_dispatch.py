"""What calling the compiled kernels costs one ``env.step``, apart from the work they do.

Every call from Python into a numba kernel types its arguments, picks the compiled version for
them and unboxes each array into a native struct before the kernel runs: a fixed price per
call and per argument, paid whatever the kernel computes. This study measures that price on
the calls one step really makes:

- it runs the env under random actions until its kernels are loaded, then records one step's
  calls from Python into kernels (a kernel calling another inside compiled code dispatches
  nothing, and is not recorded);
- for each kernel it compiles a kernel that does nothing, with the same parameters, and times
  calls to it with the recorded arguments (the same types, shapes and layouts): that is the
  dispatch alone.

    python -m aecom_gym.studies.kernel_dispatch AeCoM/aerial-grasp-v0

prints, per kernel, its calls per step, their arguments and array arguments, and the
dispatch's us per step, biggest first, with the totals, then the dispatch's share of an
``env.step`` timed in the same process. Times are ``time.perf_counter`` over ``REPEATS``
calls (``STEP_BLOCK`` steps), the median of ``ROUNDS`` rounds.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import gymnasium as gym
import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

import aecom_gym  # noqa: F401  (registers the IDs)
from aecom_gym.studies.speed import median_time

WARM_STEPS = 30  # steps before the recorded one: every kernel on the path has been loaded
REPEATS = 2000
ROUNDS = 5
STEP_BLOCK = 100  # env steps per timed block of the step the dispatch is set against


@dataclass(frozen=True)
class KernelCalls:
    """One kernel's calls from Python in the recorded step."""

    name: str  # module.function, the name the caller reaches it by
    calls: int  # in the step
    arguments: int  # per call
    arrays: int  # of them numpy arrays
    dispatch_us: float  # per step: the calls' dispatch, the kernel's work excluded


def dispatch_cost(env_id: str, action_mode: str = "arm") -> tuple[list[KernelCalls], float]:
    """Each kernel ``env_id``'s step calls from Python, with what dispatching those calls
    costs (biggest first), and the us of one ``env.step`` in the same process (the median of
    ``ROUNDS`` blocks of ``STEP_BLOCK`` steps under random actions), to set the dispatch
    against. Raises ``RuntimeError`` where numba's JIT is off (``NUMBA_DISABLE_JIT=1``:
    nothing is dispatched)."""
    env = gym.make(env_id, action_mode=action_mode)
    env.reset(seed=0)
    for _ in range(WARM_STEPS):
        env.step(env.action_space.sample())
    step_us = _step_us(env)
    recorded = _record_step(env)
    env.close()
    if not recorded:
        raise RuntimeError("no kernel was dispatched: is numba's JIT disabled?")
    rows = sorted((_priced(name, calls, args) for name, (calls, args) in recorded.items()),
                  key=lambda k: -k.dispatch_us)
    return rows, step_us


def _step_us(env) -> float:
    actions = iter([env.action_space.sample() for _ in range(ROUNDS * STEP_BLOCK)])

    def block():
        for _ in range(STEP_BLOCK):
            _, _, term, trunc, _ = env.step(next(actions))
            if term or trunc:
                env.reset()

    return 1e6 * median_time(block, ROUNDS) / STEP_BLOCK


def _record_step(env) -> dict[str, tuple[int, tuple]]:
    """One ``env.step``'s kernel calls from Python: name -> (calls, the first call's
    arguments). Every module of the package that holds a kernel gets a recording stand-in
    for the step, and the kernel back after it."""
    recorded, swapped = {}, []

    def stand_in(name, kernel):
        def record(*args):
            calls, first = recorded.get(name, (0, args))
            recorded[name] = (calls + 1, first)
            return kernel(*args)
        return record

    for module_name, module in list(sys.modules.items()):
        if module_name.split(".")[0] != "aecom_gym" or module is None:
            continue
        for attr, value in list(vars(module).items()):
            if isinstance(value, Dispatcher):
                swapped.append((module, attr, value))
                setattr(module, attr, stand_in(f"{module_name.split('.', 1)[-1]}.{attr}",
                                                value))
    try:
        env.step(env.action_space.sample())
    finally:
        for module, attr, value in swapped:
            setattr(module, attr, value)
    return recorded


def _priced(name: str, calls: int, args: tuple) -> KernelCalls:
    # a no-op of the same arity: generated source, because numba compiles a fixed parameter
    # list differently from *args (which it would pack into one tuple argument)
    params = ", ".join(f"a{i}" for i in range(len(args)))
    scope: dict = {}
    exec(f"def noop({params}):\n    return 0", scope)  # noqa: S102  (fixed text, no input)
    noop = numba.njit(scope["noop"])
    noop(*args)  # compiles for these types

    def repeated():
        for _ in range(REPEATS):
            noop(*args)

    per_call = median_time(repeated, ROUNDS) / REPEATS
    arrays = sum(isinstance(a, np.ndarray) for a in args)
    return KernelCalls(name, calls, len(args), arrays, 1e6 * per_call * calls)


def table(rows: list[KernelCalls]) -> list[str]:
    """The Markdown table of ``dispatch_cost``'s rows, with the totals."""
    out = ["| kernel | calls per step | arguments | arrays | dispatch, us per step |",
           "|---|---|---|---|---|"]
    out += [f"| {k.name} | {k.calls} | {k.arguments} | {k.arrays} | {k.dispatch_us:.2f} |"
            for k in rows]
    calls, arguments = sum(k.calls for k in rows), sum(k.calls * k.arguments for k in rows)
    arrays, us = sum(k.calls * k.arrays for k in rows), sum(k.dispatch_us for k in rows)
    out.append(f"| total | {calls} | {arguments} | {arrays} | {us:.2f} |")
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description="what dispatching its kernels costs one env.step")
    p.add_argument("env_id", nargs="?", default="AeCoM/hover-bend-v0")
    p.add_argument("--action-mode", default="arm")
    args = p.parse_args(argv)
    print(f"{args.env_id} ({args.action_mode}): one step's kernel calls from Python, timed as "
          f"no-op kernels of the same parameters ({REPEATS} calls, median of {ROUNDS} rounds)\n")
    rows, step_us = dispatch_cost(args.env_id, args.action_mode)
    print("\n".join(table(rows)))
    total = sum(k.dispatch_us for k in rows)
    print(f"\ndispatch: {total:.1f} us of a {step_us:.0f} us env.step ({total / step_us:.1%})")


if __name__ == "__main__":
    main()
