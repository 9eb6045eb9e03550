"""DAgger on aerial-grasp: a network that grasps, taught by ``GraspTeacher``.

    python -m aecom_gym.baselines.dagger --seed 0 --out runs/grasp-dagger

Behaviour cloning of ``grasp-fsm`` fails on the set point: the state machine moves it a few
millimetres a step out of its own memory, and a clone copies the previous action (part of the
observation) instead. Here the teacher (``aecom_gym.baselines.grasp.GraspTeacher``) is a
function of the observation alone, and the network (``baselines.grasp_net.GraspNet``) outputs
the set point's change on top of the previous command, so the millimetres are what it learns.
DAgger (Ross et al., 2011) then corrects the network's own mistakes. The settings are
``hyperparams/dagger.yml``'s (those the results trained with); a flag overrides one:

1. iteration 0: ``--teacher-episodes`` episodes driven by the teacher, every step labelled
   with its action;
2. iteration i >= 1: ``--episodes`` episodes driven by the network (by the teacher at a step
   with probability ``0.5**i``), every visited step labelled by the teacher;
3. after each: the network fitted to all the labels so far (``--epochs`` passes), then
   ``--eval-episodes`` episodes of the network alone on the registered env (seeds from
   10000), success as the env's ``is_success``.

At the end, ``--final-eval-episodes`` episodes of the network alone (seeds from 20000, none
seen in training). An episode stops ``AFTER_SUCCESS`` steps after its success (training) or at
it (evaluation). The run folder ``<out>/s<seed>`` holds ``model.pt`` (``GraspNet.load``),
``dagger.npz`` (the labels), ``dagger.csv`` (one row per iteration) and ``config.json`` (the
commands, the rows, the final evaluation and the wall time; a finished run's also what
``benchmark --runs`` and ``LearnedPolicy`` read); a killed run resumes from its last whole
iteration with the same command.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

ENV_ID = "AeCoM/aerial-grasp-v0"
#: the shipped settings (``hyperparams/dagger.yml``), the flags' defaults
HYPERPARAMS = yaml.safe_load((Path(__file__).resolve().parent / "hyperparams" / "dagger.yml")
                             .read_text())[ENV_ID]
#: steps an episode runs on after its success (the hold is then shown, not relearned)
AFTER_SUCCESS = 50


def rollout(env, teacher, act, seed: int, teacher_prob: float, rng, max_steps: int = 750):
    """One episode: ``act(obs)`` drives (the teacher with probability ``teacher_prob`` per
    step); returns the observations, the teacher's labels, rewards and success."""
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    teacher.reset()
    observations, labels, rewards, success, after = [], [], [], False, 0
    for _ in range(max_steps):
        label = teacher.label(teacher.obs.validate(obs, "GraspTeacher"),
                              np.asarray(u.setpoint_offset[0], float))
        label = np.clip(label, -1.0, 1.0)
        a = label if rng.random() < teacher_prob else act(obs)
        observations.append(obs)
        labels.append(label)
        obs, reward, terminated, truncated, info = env.step(a)
        rewards.append(reward)
        success = success or bool(info["is_success"])
        after += success
        if terminated or truncated or after > AFTER_SUCCESS:
            break
    return np.array(observations), np.array(labels), np.array(rewards), success


def evaluate(act, episodes: int, seed0: int = 10_000, max_steps: int = 750) -> list[bool]:
    """``is_success`` of ``episodes`` episodes of ``act`` alone on the registered env, each
    stopped at its success."""
    return [r["success"] for r in score(act, episodes, seed0, max_steps, until_success=True)]


def score(act, episodes: int, seed0: int = 1000, max_steps: int = 750,
          until_success: bool = False) -> list[dict]:
    """Episodes of ``act`` on the registered env (its registered reward), whole or stopped at
    their success: each episode's seed, return and success, as ``docs/results.md``'s
    aerial-grasp table scores them."""
    env = gym.make(ENV_ID)
    rows = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed0 + k)
        total, ok = 0.0, False
        for _ in range(max_steps):
            obs, reward, terminated, truncated, info = env.step(act(obs))
            total += reward
            ok = ok or bool(info["is_success"])
            if terminated or truncated or (ok and until_success):
                break
        rows.append({"seed": seed0 + k, "return": round(total, 1), "success": ok})
    env.close()
    return rows


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/grasp-dagger"))
    p.add_argument("--iterations", type=int, help="DAgger iterations after the first")
    p.add_argument("--teacher-episodes", type=int)
    p.add_argument("--episodes", type=int, help="network episodes per iteration")
    p.add_argument("--epochs", type=int, help="fit passes after each iteration")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--final-eval-episodes", type=int, default=20)
    p.add_argument("--net", type=int, nargs="+", help="hidden layers")
    p.add_argument("--lr", type=float, help="the fit's Adam learning rate")
    p.add_argument("--batch-size", type=int, help="the fit's minibatch")
    p.add_argument("--no-skip", action="store_true",
                   help="ablation: a plain MLP onto the action (no set-point skip connection)")
    p.add_argument("--score", action="store_true",
                   help="score the trained <out>/s<seed>/model.pt: --final-eval-episodes "
                        "whole episodes from seed 1000, return and success")
    p.add_argument("--step-gain", type=float,
                   help="GraspTeacher's step_gain (its set-point step per step of error)")
    p.set_defaults(**HYPERPARAMS)  # the shipped file's; a flag given overrides its entry
    args = p.parse_args(argv)
    for name in ("iterations", "teacher_episodes", "episodes", "epochs", "eval_episodes",
                 "final_eval_episodes", "lr", "batch_size", "step_gain"):
        if getattr(args, name) <= 0:
            p.error(f"--{name.replace('_', '-')} must be positive")
    if args.seed < 0:
        p.error("--seed must be >= 0")
    return args


def _labels(obs_dim: int, action_dim: int) -> dict[str, np.ndarray]:
    return {"obs": np.zeros((0, obs_dim), np.float32), "actions": np.zeros((0, action_dim)),
            "rewards": np.zeros(0), "episode_ends": np.zeros(0, int)}


def _score_run(run_dir: Path, episodes: int) -> None:
    from aecom_gym.baselines.grasp_net import GraspNet

    rows = score(GraspNet.load(run_dir / "model.pt").act, episodes)
    (run_dir / "score.json").write_text(json.dumps(rows, indent=2))
    returns = [r["return"] for r in rows]
    print(json.dumps({"run": str(run_dir), "mean_return": round(float(np.mean(returns)), 1),
                      "std_return": round(float(np.std(returns)), 1),
                      "successes": sum(r["success"] for r in rows), "episodes": len(rows)}))


def _open_run(args, u, run_dir: Path):
    """(config, net, labels) of the run folder: resumed where it has a model, else new."""
    import torch

    from aecom_gym.baselines.grasp_net import GraspNet

    obs_dim, action_dim = u.observation_space.shape[0], u.action_space.shape[0]
    prev = u.obs_layout["previous_action"]
    torch.manual_seed(args.seed)
    if (run_dir / "config.json").is_file() and (run_dir / "model.pt").is_file():
        return (json.loads((run_dir / "config.json").read_text()),
                GraspNet.load(run_dir / "model.pt").train(),
                dict(np.load(run_dir / "dagger.npz")))
    config = {"env": ENV_ID, "seed": args.seed,
              "args": {k: str(v) for k, v in vars(args).items()},
              "commands": [], "iterations": [], "wall_s": 0.0}
    net = GraspNet(obs_dim, action_dim, list(range(prev.start, prev.start + 3)),
                   tuple(args.net), skip=not args.no_skip)
    return config, net, _labels(obs_dim, action_dim)


def _iteration(it: int, args, env, teacher, net, data: dict, rng) -> dict:
    """One DAgger iteration: rollouts labelled by the teacher, the fit, the evaluation."""
    t0 = time.perf_counter()
    net.eval()
    n = args.teacher_episodes if it == 0 else args.episodes
    prob = 1.0 if it == 0 else 0.5 ** it
    wins = 0
    for k in range(n):
        obs, labels, rewards, ok = rollout(env, teacher, net.act,
                                           1000 * args.seed + 100 * it + k, prob, rng)
        wins += ok
        data["obs"] = np.concatenate([data["obs"], obs.astype(np.float32)])
        data["actions"] = np.concatenate([data["actions"], labels])
        data["rewards"] = np.concatenate([data["rewards"], rewards])
        data["episode_ends"] = np.append(data["episode_ends"], len(data["obs"]))
    net.train()
    losses = net.fit(data["obs"], data["actions"], args.epochs, seed=args.seed + it,
                     lr=args.lr, batch=args.batch_size)
    net.eval()
    successes = evaluate(net.act, args.eval_episodes)
    return {"iteration": it, "teacher_prob": prob, "rollout_successes": int(wins),
            "rollouts": n, "pairs": int(len(data["obs"])), "loss": round(losses[-1], 6),
            "eval_success": float(np.mean(successes)),
            "wall_s": round(time.perf_counter() - t0, 1)}


def _save(run_dir: Path, config: dict, net, data: dict) -> None:
    # the labels under a temporary name, then renamed: a kill mid-save leaves the last whole
    # iteration's (``GraspNet.save`` does the same)
    np.savez(run_dir / "dagger.tmp.npz", **data)
    (run_dir / "dagger.tmp.npz").replace(run_dir / "dagger.npz")
    net.save(run_dir / "model.pt")
    (run_dir / "config.json").write_text(json.dumps(config, indent=2))
    rows = config["iterations"]
    with (run_dir / "dagger.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[-1]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    import shlex
    import sys

    import torch

    from aecom_gym.baselines.grasp import GraspTeacher

    torch.set_num_threads(1)
    args = parse_args(argv)
    run_dir = args.out / f"s{args.seed}"
    if args.score:
        _score_run(run_dir, args.final_eval_episodes)
        return 0
    run_dir.mkdir(parents=True, exist_ok=True)
    env = gym.make(ENV_ID)
    teacher = GraspTeacher(env, step_gain=args.step_gain)
    config, net, data = _open_run(args, env.unwrapped, run_dir)
    config["commands"].append(shlex.join([sys.executable, "-m", "aecom_gym.baselines.dagger",
                                          *(sys.argv[1:] if argv is None else argv)]))
    rng = np.random.default_rng([args.seed, len(config["iterations"])])
    for it in range(len(config["iterations"]), args.iterations + 1):
        row = _iteration(it, args, env, teacher, net, data, rng)
        config["iterations"].append(row)
        config["wall_s"] = round(config["wall_s"] + row["wall_s"], 1)
        print(json.dumps(row), flush=True)
        _save(run_dir, config, net, data)
    if "final_eval" not in config:
        t0 = time.perf_counter()
        final = evaluate(net.act, args.final_eval_episodes, seed0=20_000)
        config["final_eval"] = {"episodes": len(final), "successes": int(sum(final)),
                                "per_episode": [bool(f) for f in final],
                                "success_rate": float(np.mean(final)), "seed0": 20_000,
                                "wall_s": round(time.perf_counter() - t0, 1)}
    _finish(config, args.seed)
    (run_dir / "config.json").write_text(json.dumps(config, indent=2))
    print(json.dumps(config["final_eval"]), f"training wall {config['wall_s']:.0f} s", flush=True)
    return 0


def _finish(config: dict, seed: int) -> None:
    """What the benchmark reads of a finished run (``benchmark --runs``, ``LearnedPolicy``):
    its name, algorithm, env kwargs, status, and the env steps it labelled (every rollout step
    is labelled) over the training's wall time. Its budget is episodes, not env steps, so it
    has no ``timesteps``: the seeds, whose episodes end at different steps, are one row."""
    steps = int(config["iterations"][-1]["pairs"])
    config.update(name=f"aerial-grasp_dagger_s{seed}", algo="dagger", env=ENV_ID,
                  env_kwargs={}, status="finished",
                  throughput=[{"env_steps": steps, "wall_s": config["wall_s"]}])


if __name__ == "__main__":
    raise SystemExit(main())
