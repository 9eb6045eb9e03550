"""How fast each core runs MuJoCo over time: why ``bench --against`` takes turns on one core.

    python -m aecom_gym.studies.core_drift               # 20 s on every core at once
    python -m aecom_gym.studies.core_drift --seconds 5

One process per core (pinned where the platform allows), all at once, steps the robot from its
hover keyframe ``SAMPLE_STEPS`` times per sample (~15 ms), over and over, and records the CPU
time of each sample. It prints, per core, the percentiles of us per ``mj_step`` and the
correlation of a sample with the one ``lag`` samples later, and the correlation of the cores'
samples taken at the same time. On a host that shares its cores, a core's speed jumps by tens
of percent and holds for hundreds of ms, independently per core: high correlation at short
lags, low between cores. Two processes compared on two cores at once then differ by their
cores, and two compared in long turns by the drift; short turns on one core see the same core.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import mujoco
import numpy as np

SAMPLE_STEPS = 1000
LAGS = (1, 2, 5, 10, 20, 50)

_SAMPLER = r"""
import json, os, sys, time
import mujoco
from aecom_gym.model import load_model
if sys.argv[2] != "-" and hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {int(sys.argv[2])})
m = load_model(); d = mujoco.MjData(m)
key, n, out = m.key("hover").id, int(sys.argv[3]), []
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    mujoco.mj_resetDataKeyframe(m, d, key)
    t, c = time.monotonic(), time.process_time()
    mujoco.mj_step(m, d, nstep=n)
    out.append((t, 1e6 * (time.process_time() - c) / n))
print(json.dumps(out))
"""


def raw_mj_step(steps: int, repeats: int) -> float:
    """Seconds per ``mj_step`` of this process in hover with noisy controls (MuJoCo
    testspeed's method): from the hover keyframe, warm up, then time ``steps`` steps with
    small random control noise; the median of ``repeats`` blocks. How loaded the host is:
    11.7 us on the 2-core VM with a quiet host, 14-23 us on a contended one."""
    from aecom_gym.model import load_model

    model = load_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    key = model.key("hover").id
    span = model.actuator_ctrlrange[:, 1] - model.actuator_ctrlrange[:, 0]
    noise = rng.normal(0.0, 0.002, (steps, model.nu)) * span

    def block():
        mujoco.mj_resetDataKeyframe(model, data, key)
        ctrl0 = data.ctrl.copy()
        mujoco.mj_step(model, data, nstep=200)  # warm up
        t = time.perf_counter()
        for k in range(steps):
            data.ctrl[:] = ctrl0 + noise[k]
            mujoco.mj_step(model, data)
        return time.perf_counter() - t

    return statistics.median(block() for _ in range(repeats)) / steps


def pinnable_cores() -> list[int] | None:
    """The CPUs this process may run on (its affinity mask: a container, ``taskset`` or a Ray
    worker gives fewer than the machine has), to pin measuring processes to; None where the
    platform cannot pin."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    return sorted(os.sched_getaffinity(0))


def pins(n: int, allowed: list[int] | None) -> list[str]:
    """The CPU each of ``n`` processes is pinned to, from the ``allowed`` ones in turn ("-":
    unpinned, where fewer than two are allowed or the platform cannot pin)."""
    if not allowed or len(allowed) < 2:
        return ["-"] * n
    return [str(allowed[k % len(allowed)]) for k in range(n)]


def sample(seconds: float, cores: int | None = None) -> list[np.ndarray]:
    """Per process, an (n, 2) array of (monotonic start s, us per ``mj_step``) samples: one
    process on each of ``cores`` of the ``pinnable_cores`` (default: all of them), unpinned
    where fewer than two can be pinned to."""
    allowed = pinnable_cores()
    cores = cores or (len(allowed) if allowed else os.cpu_count() or 1)
    procs = [subprocess.Popen([sys.executable, "-c", _SAMPLER, str(seconds), cpu,
                               str(SAMPLE_STEPS)], stdout=subprocess.PIPE, text=True)
             for cpu in pins(cores, allowed)]
    outs = [p.communicate()[0] for p in procs]
    if any(p.returncode for p in procs):
        raise RuntimeError("a sampling process failed")
    return [np.array(json.loads(o)) for o in outs]


def autocorrelation(x: np.ndarray, lag: int) -> float:
    """Correlation of ``x[i]`` with ``x[i + lag]`` (nan where too short or constant)."""
    if len(x) <= lag + 2 or np.std(x) == 0:
        return float("nan")
    return float(np.corrcoef(x[:-lag], x[lag:])[0, 1])


def cross_correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Correlation of two cores' us per step at the same times (b interpolated at a's)."""
    if len(a) < 3 or len(b) < 3:
        return float("nan")
    return float(np.corrcoef(a[:, 1], np.interp(a[:, 0], b[:, 0], b[:, 1]))[0, 1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description="each core's MuJoCo speed over time")
    p.add_argument("--seconds", type=float, default=20.0)
    args = p.parse_args(argv)
    if args.seconds <= 0:
        p.error("--seconds must be positive")
    runs = sample(args.seconds)
    print(f"{SAMPLE_STEPS} mj_step of the hover keyframe per sample, {args.seconds:g} s on "
          f"{len(runs)} core(s) at once\n")
    print("| core | samples | us per mj_step, 5 / 50 / 95 % | "
          + " | ".join(f"corr. at lag {k}" for k in LAGS) + " |")
    print("|---|---|---|" + "---|" * len(LAGS))
    for c, run in enumerate(runs):
        q = np.percentile(run[:, 1], [5, 50, 95])
        lags = " | ".join(f"{autocorrelation(run[:, 1], k):.2f}" for k in LAGS)
        print(f"| {c} | {len(run)} | {q[0]:.1f} / {q[1]:.1f} / {q[2]:.1f} | {lags} |")
    if len(runs) > 1:
        print(f"\ncorrelation of core 0 and core 1 at the same times: "
              f"{cross_correlation(runs[0], runs[1]):.2f}")


if __name__ == "__main__":
    main()
