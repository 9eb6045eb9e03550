"""Recorded trajectories of every env ID and action mode: the behaviour contract of refactors.

``python -m tests.golden`` records ``tests/data/golden.npz`` from the current code;
``python -m tests.golden --compare 50`` prints how far the current code's first 50 steps are
from the recording (the largest difference relative to each column's largest magnitude);
``tests/test_golden.py`` replays the same seeds and actions and asserts the observations,
rewards, terminations and numeric infos equal the recording bit for bit. Re-record only in a
commit whose message says why the behaviour changed.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import aecom_gym

PATH = Path(__file__).parent / "data" / "golden.npz"
MODES = ("arm", "arm+setpoint", "rotors", "ctbr")
STEPS = 140  # past hover-bend's first target redraw (2.5 s = 125 steps)


def cases():
    """(key, env ID, kwargs) of every recorded rollout."""
    for env_id in aecom_gym.ENV_IDS:
        for mode in MODES:
            yield f"{env_id}|{mode}", env_id, {"action_mode": mode}
    # exact sensors and no randomisation: the deterministic path
    yield "hover-bend|exact", "AeCoM/hover-bend-v0", {"sensor_noise": False,
                                                      "domain_randomization": False}


def rollout(env_id: str, kwargs: dict, steps: int = STEPS, seed: int = 3) -> dict[str, np.ndarray]:
    """A seeded rollout under seeded random actions; arrays keyed by what they are."""
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(seed + 100)
    obs, info = env.reset(seed=seed)
    out: dict[str, list] = {"obs": [obs]}
    for k, v in info.items():
        if _numeric(v):
            out.setdefault(f"info0/{k}", []).append(np.asarray(v, float))
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out["obs"].append(obs)
        out.setdefault("reward", []).append(r)
        out.setdefault("terminated", []).append(term)
        for k, v in info.items():
            if _numeric(v):
                out.setdefault(f"info/{k}", []).append(np.asarray(v, float))
        if term or trunc:
            break
    env.close()
    return {k: np.asarray(v) for k, v in out.items()}


def _numeric(v) -> bool:
    return isinstance(v, (bool, int, float, np.ndarray, np.generic))


def record() -> None:
    arrays = {}
    for key, env_id, kwargs in cases():
        for name, arr in rollout(env_id, kwargs).items():
            arrays[f"{key}#{name}"] = arr
    PATH.parent.mkdir(exist_ok=True)
    np.savez_compressed(PATH, **arrays)
    print(f"recorded {len(arrays)} arrays to {PATH}")


def compare(steps: int) -> float:
    """Print and return the largest difference, over every case's first ``steps`` steps, of
    the current code from the recording, each column relative to its largest magnitude."""
    with np.load(PATH) as f:
        recorded = {k: f[k] for k in f.files}
    worst = 0.0
    for key, env_id, kwargs in cases():
        got = rollout(env_id, kwargs, steps=steps)
        case = 0.0
        for name, arr in got.items():
            want = recorded[f"{key}#{name}"][: len(arr)].astype(float)
            arr = arr.astype(float)[: len(want)]
            scale = np.maximum(np.abs(want).max(axis=0), 1e-12)
            case = max(case, float((np.abs(arr - want) / scale).max()))
        print(f"{key:45s} {case:.2e}")
        worst = max(worst, case)
    print(f"largest relative difference over {steps} steps: {worst:.2e}")
    return worst


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["--compare"]:
        compare(int(sys.argv[2]) if len(sys.argv) > 2 else 50)
    else:
        record()
