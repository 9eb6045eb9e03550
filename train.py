#!/usr/bin/env python
"""Train a Stable-Baselines3 agent on an AeCoM env, then compare it with the paper's baselines.

    python train.py --env AeCoM/hover-bend-v0                       # PPO, the tuned defaults
    python train.py --env AeCoM/circle-trace-v0 --algo sac --timesteps 50000 --seed 1
    python train.py --env AeCoM/hover-bend-v0 --env-kwargs action_mode=rotors sensor_noise=False
    python train.py --resume runs/hover-bend_ppo_s0                 # continue a run
    python train.py --env AeCoM/aerial-grasp-v0 --bc aecom/aerial-grasp/grasp-fsm-v0  # BC, then PPO

Hyperparameters come from ``aecom_gym/baselines/hyperparams/<algo>.yml``, keyed by env ID. A
run folder holds ``model.zip``, ``vecnormalize.pkl`` (observation normalisation),
``config.json`` (the exact config and command), ``eval.csv`` / ``eval.png`` (the evaluation
curve), ``checkpoints/``, ``tb/`` (TensorBoard), ``comparison.md`` and ``eval.mp4`` (one
evaluation episode of the final policy; ``--no-video`` skips it). Ctrl-C (or SIGTERM) saves the
model and leaves the folder consistent; ``--resume`` picks it up. A run killed outright
(SIGKILL, the machine gone) resumes from its newest checkpoint (``--checkpoint-freq``). The
machinery is
``aecom_gym.baselines.training`` (``run(TrainConfig(...))``), which ``python -m
aecom_gym.baselines.sweep`` shares.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import aecom_gym
from aecom_gym._cli_args import parse_key_values
from aecom_gym.baselines import training
from aecom_gym.baselines.training import (  # noqa: F401 (the names train.py has always had)
    HYPERPARAMS,
    RUN_KEYS,
    TrainConfig,
    algo_class,
    build_model,
    check_env_kwargs,
    check_hyperparams,
    load_hyperparams,
    make_callbacks,
    make_venv,
    new_run_dir,
    save_run,
    write_curve,
)
from aecom_gym.deployment.policy import ALGOS


def parse_env_kwargs(items: list[str]) -> dict:
    """``["action_mode=arm", "tip_mass=(0, 0.02)"]`` -> dict (values as Python literals)."""
    return parse_key_values(items, "--env-kwargs")


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", help=f"env ID, one of {list(aecom_gym.ENV_IDS)}")
    p.add_argument("--algo", default="ppo", help=f"one of {list(ALGOS)}")
    p.add_argument("--timesteps", type=int, help="total env steps (default: the tuned budget)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, help="parallel envs (default: the tuned value)")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                   help="override the tuned hyperparameters, e.g. learning_rate=1e-4")
    p.add_argument("--out", type=Path, default=Path("runs"), help="parent folder of run folders")
    p.add_argument("--resume", type=Path, metavar="RUN", help="continue this run folder")
    p.add_argument("--eval-freq", type=int, default=10000, help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--checkpoint-freq", type=int, default=50000,
                   help="env steps between checkpoints (where a killed run resumes)")
    p.add_argument("--compare-episodes", type=int, default=10,
                   help="episodes per policy in the final comparison (0 skips it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-video", action="store_true", help="do not write eval.mp4")
    p.add_argument("--torch-threads", type=int, default=1,
                   help="torch's threads (1: fastest for these small networks)")
    p.add_argument("--vec", choices=("native", "dummy"), default="native",
                   help="training envs: the native threaded vector env or SB3's DummyVecEnv")
    p.add_argument("--bc", metavar="DATASET",
                   help="a Minari dataset ID: fit a new PPO run to its demonstrations first "
                        "(python -m baselines.record makes one)")
    p.add_argument("--bc-epochs", type=int, default=30, help="passes of that fit")
    args = p.parse_args(argv)
    if args.resume is None:
        if args.env is None:
            p.error("--env is required (or --resume RUN)")
        if args.env not in aecom_gym.ENV_IDS:
            p.error(f"unknown env {args.env!r}; allowed: {', '.join(aecom_gym.ENV_IDS)}")
    if args.algo not in ALGOS:
        p.error(f"unknown algo {args.algo!r}; allowed: {', '.join(ALGOS)}")
    try:
        args.env_kwargs = parse_env_kwargs(args.env_kwargs)
        args.hyperparams = parse_key_values(args.hyperparams, "--hyperparams")
    except ValueError as err:
        p.error(str(err))
    if args.bc and args.resume is not None:
        p.error("--bc starts a new run: not with --resume")
    if args.bc and args.algo != "ppo":
        p.error(f"--bc fits PPO's actor-critic: not with --algo {args.algo}")
    for name in ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq",
                 "torch_threads", "bc_epochs"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            p.error(f"--{name.replace('_', '-')} must be positive, got {value}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0 (numpy seeds are non-negative), got {args.seed}")
    if args.resume is None:
        try:
            check_hyperparams(args.algo, load_hyperparams(args.algo, args.env), args.hyperparams)
            check_env_kwargs(args.env, args.env_kwargs)
        except ValueError as err:
            p.error(str(err))
    return args


def config_from_args(args, command: str) -> TrainConfig:
    return TrainConfig(env=args.env, algo=args.algo, timesteps=args.timesteps, seed=args.seed,
                       n_envs=args.n_envs, env_kwargs=args.env_kwargs,
                       hyperparams=args.hyperparams, out=args.out, resume=args.resume,
                       eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                       checkpoint_freq=args.checkpoint_freq,
                       compare_episodes=args.compare_episodes, progress=not args.no_progress,
                       vec=args.vec, video=not args.no_video, command=command,
                       torch_threads=args.torch_threads, bc_dataset=args.bc,
                       bc_epochs=args.bc_epochs)


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    command = shlex.join([sys.executable, *(sys.argv if argv is None else ["train.py", *argv])])
    try:
        result = training.run(config_from_args(args, command))
    except training.NotARunFolder as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        return 2
    if result.run_dir is None:
        print("train.py: interrupted during start-up; no run folder written", file=sys.stderr)
        return 130
    return 0 if result.status == "finished" else 130


if __name__ == "__main__":
    sys.exit(main())
