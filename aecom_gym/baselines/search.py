"""Hyperparameter search for one (env ID, algorithm): random search with ASHA early stopping, as
Ray Tune trials of ``train.py``'s run.

    python -m aecom_gym.baselines.search --env AeCoM/hover-bend-v0 --algo sac --samples 8 \\
        --timesteps 40000 --grace 10000 --out runs/search-sac

=================  =========================================================================
part               what it is
=================  =========================================================================
space              ``SPACES[algo]``: each entry a ``("choice", values)`` or a
                   ``("loguniform", low, high)`` over one hyperparameter of
                   ``hyperparams/<algo>.yml``; ``net_width`` is the width of the two hidden
                   layers of ``policy_kwargs["net_arch"]`` (PPO's actor's and critic's alike);
                   every other hyperparameter keeps its shipped value
trials             ``--samples`` of them; the first is the shipped setting, the others random
                   draws (Tune's ``BasicVariantGenerator``, seeded by ``--search-seed``); all
                   train with the same ``--seed``, so they differ by their settings only
trial              ``training.run`` to ``--timesteps`` env steps in ``<out>/t<k>`` (the same
                   folder ``train.py`` writes: ``config.json`` with the settings, ``eval.csv``),
                   reporting each evaluation (``--eval-episodes`` episodes every
                   ``--eval-freq`` env steps) to Tune
metric             ``recent_return``: the mean of the last three evaluations' mean returns (fewer
                   before the third), less noisy than one evaluation of a few episodes
early stopping     ASHA (``ray.tune.schedulers.ASHAScheduler``, time in env steps): at rungs of
                   ``--grace`` x ``--reduction``\\ :sup:`k` env steps, a trial that is not in the
                   top 1/``--reduction`` of the trials that reached the rung stops there
result             ``<out>/search.md`` and ``search.csv``: every trial's settings, the env steps
                   it reached and its metric, best first (those that reached ``--timesteps``
                   rank before those stopped early); ``<out>/best.yml``: the best trial's whole
                   hyperparameter table in ``hyperparams/<algo>.yml``'s format
=================  =========================================================================

Trials compare settings at equal env steps, not at equal wall time: a setting that updates more
per env step costs more per trial. Ray starts locally by default (one CPU per trial);
``--address`` joins a cluster, as the sweep's does. Needs the ``sweep`` extra.
"""

from __future__ import annotations

import argparse
import csv
import math
import shlex
import sys
import time
from pathlib import Path

import yaml

import aecom_gym
from aecom_gym.baselines import training

#: algo -> hyperparameter -> ("choice", values) or ("loguniform", low, high). Each range holds
#: the shipped value, and the discrete values are the usual ones of rl-baselines3-zoo's samplers
#: that this 2-core machine can afford (no 400-300 or wider networks, no 512+ batches).
SPACES: dict[str, dict[str, tuple]] = {
    "sac": {
        "learning_rate": ("loguniform", 1e-4, 2e-3),
        "batch_size": ("choice", [128, 256]),
        "gamma": ("choice", [0.95, 0.98, 0.99]),
        "tau": ("choice", [0.005, 0.01, 0.02]),
        "train_freq": ("choice", [1, 2]),  # gradient_steps 1: one or half an update a step
        "net_width": ("choice", [128, 256]),
    },
    "td3": {
        "learning_rate": ("loguniform", 1e-4, 2e-3),
        "batch_size": ("choice", [128, 256]),
        "gamma": ("choice", [0.95, 0.98, 0.99]),
        "train_freq": ("choice", [1, 2]),
        "noise_std": ("choice", [0.1, 0.2, 0.3]),
        "net_width": ("choice", [128, 256]),
    },
    "ppo": {
        "learning_rate": ("loguniform", 1e-4, 1e-3),
        "n_steps": ("choice", [256, 512, 1024]),
        "batch_size": ("choice", [128, 256]),
        "n_epochs": ("choice", [5, 10]),
        "gamma": ("choice", [0.98, 0.99]),
        "gae_lambda": ("choice", [0.9, 0.95]),
        "clip_range": ("choice", [0.1, 0.2]),
        "net_width": ("choice", [64, 128]),
    },
}
#: evaluations averaged into ``recent_return``
RECENT = 3
#: columns of search.csv before the hyperparameters (``timesteps``: the last evaluation's)
FIELDS = ("rank", "trial", "timesteps", "recent_return", "last_return", "wall_s", "status")


def _net_arch(algo: str, width: int):
    layers = [width, width]
    return {"pi": layers, "vf": list(layers)} if algo == "ppo" else layers


def shipped_point(algo: str, env_id: str) -> dict:
    """The shipped values of ``SPACES[algo]``'s hyperparameters for ``env_id``.

    Raises:
        ValueError: the shipped network is not two hidden layers of one width.
    """
    hp = training.load_hyperparams(algo, env_id)
    point = {k: hp[k] for k in SPACES[algo] if k != "net_width"}
    arch = hp["policy_kwargs"]["net_arch"]
    width = (arch["pi"] if isinstance(arch, dict) else arch)[0]
    if arch != _net_arch(algo, width):
        raise ValueError(f"{algo}.yml's net_arch {arch} is not two hidden layers of one width")
    return point | {"net_width": width}


def to_overrides(algo: str, env_id: str, point: dict) -> dict:
    """A point of the space as ``TrainConfig.hyperparams`` overrides of the shipped table."""
    hp = training.load_hyperparams(algo, env_id)
    out = {k: v for k, v in point.items() if k != "net_width"}
    out["policy_kwargs"] = {**hp.get("policy_kwargs", {}),
                            "net_arch": _net_arch(algo, point["net_width"])}
    return out


def tune_space(algo: str) -> dict:
    """``SPACES[algo]`` as Tune's sampling domains."""
    from ray import tune

    def domain(entry):
        kind, *args = entry
        return tune.choice(args[0]) if kind == "choice" else tune.loguniform(*args)

    return {k: domain(v) for k, v in SPACES[algo].items()}


def recent_return(rows: list[dict]) -> float:
    """The mean of the last ``RECENT`` evaluations' mean returns."""
    last = rows[-RECENT:]
    return sum(r["mean_return"] for r in last) / len(last)


def search_trial(point: dict, spec: dict) -> None:
    """Tune's function trainable: one run of ``spec``'s env and algorithm with ``point``'s
    settings, reporting ``recent_return`` with each evaluation row."""
    from ray import tune

    name = tune.get_context().get_trial_name()
    rows: list[dict] = []

    def report(row: dict) -> None:
        rows.append(row)
        tune.report({**row, "recent_return": recent_return(rows)})

    cfg = training.TrainConfig(
        env=spec["env"], algo=spec["algo"], seed=spec["seed"], timesteps=spec["timesteps"],
        n_envs=spec["n_envs"], hyperparams=to_overrides(spec["algo"], spec["env"], point),
        run_dir=Path(spec["out"]) / name, eval_freq=spec["eval_freq"],
        eval_episodes=spec["eval_episodes"], compare_episodes=0, progress=False, video=False,
        command=spec["command"])
    result = training.run(cfg, report=report)
    if result.status != "finished":
        raise RuntimeError(f"{name}: {result.status}")


def _trial_name(trial) -> str:
    return f"t{trial.trial_id.rsplit('_', 1)[-1]}"


def run_search(args) -> list[dict]:
    """The trials, as Tune ran them: one dict per trial (``FIELDS`` less the rank, plus the
    point under ``point``), in trial order."""
    import ray
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search.basic_variant import BasicVariantGenerator

    spec = {"env": args.env, "algo": args.algo, "seed": args.seed, "timesteps": args.timesteps,
            "n_envs": args.n_envs, "eval_freq": args.eval_freq,
            "eval_episodes": args.eval_episodes, "out": str(args.out.resolve()),
            "command": shlex.join([sys.executable, "-m", "aecom_gym.baselines.search",
                                   *args.argv])}
    ray.init(address=args.address, include_dashboard=False, configure_logging=False,
             log_to_driver=not args.quiet)
    try:
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(search_trial, spec=spec), {"cpu": 1}),
            param_space=tune_space(args.algo),
            tune_config=tune.TuneConfig(
                metric="recent_return", mode="max", num_samples=args.samples,
                search_alg=BasicVariantGenerator(
                    points_to_evaluate=[shipped_point(args.algo, args.env)],
                    random_state=args.search_seed),
                # stop_last_trials=False: a trial that reports at the budget ends by itself,
                # after its run folder is saved (a stop there would kill it before that)
                scheduler=ASHAScheduler(time_attr="timesteps", max_t=args.timesteps,
                                        grace_period=args.grace,
                                        reduction_factor=args.reduction,
                                        stop_last_trials=False),
                trial_name_creator=_trial_name, trial_dirname_creator=_trial_name),
            run_config=tune.RunConfig(name=f"search-{time.strftime('%Y%m%d-%H%M%S')}",
                                      storage_path=str(args.out.resolve() / ".tune"),
                                      verbose=0 if args.quiet else 1))
        grid = tuner.fit()
    finally:
        ray.shutdown()
    trials = []
    for result in grid:
        # what a trial did is read from its run folder: ASHA's stop reaches a trial some time
        # after the report it judged, so Tune's last metrics can lag the folder's evaluations
        name = Path(result.path).name
        rows = training.read_rows(args.out / name / "eval.csv")
        status = ("errored" if result.error else "finished"
                  if training.is_finished(args.out / name, args.timesteps) else "stopped early")
        nan = float("nan")
        trials.append({"trial": name, "timesteps": int(rows[-1]["timesteps"]) if rows else 0,
                       "recent_return": recent_return(rows) if rows else nan,
                       "last_return": rows[-1]["mean_return"] if rows else nan,
                       "wall_s": rows[-1]["wall_s"] if rows else nan, "status": status,
                       "point": {k: result.config[k] for k in SPACES[args.algo]}})
    return sorted(trials, key=lambda t: t["trial"])


def ranked(trials: list[dict], timesteps: int) -> list[dict]:
    """Best first: the trials that reached ``timesteps`` by ``recent_return``, then the others
    by the env steps they reached and their ``recent_return``; errored trials last."""
    def key(t):
        ok = t["status"] != "errored" and not math.isnan(t["recent_return"])
        return (not ok, t["timesteps"] < timesteps, -t["timesteps"],
                -(t["recent_return"] if ok else 0.0))

    return [{"rank": i + 1, **t} for i, t in enumerate(sorted(trials, key=key))]


def write_results(rows: list[dict], args) -> str:
    """``search.csv``, ``search.md`` and (if a trial finished) ``best.yml`` in ``args.out``;
    returns the markdown."""
    names = list(SPACES[args.algo])
    with (args.out / "search.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*FIELDS, *names])
        for r in rows:
            w.writerow([*(r[k] for k in FIELDS), *(r["point"][k] for k in names)])
    lines = [f"# Hyperparameter search: {args.algo} on {args.env}", "",
             f"{len(rows)} trials (the first the shipped setting), seed {args.seed}, up to "
             f"{args.timesteps:,} env steps; ASHA rungs from {args.grace:,} env steps, "
             f"reduction {args.reduction}; metric: the mean return of the last {RECENT} "
             f"evaluations (each of {args.eval_episodes} episode(s), every {args.eval_freq:,} env "
             "steps).",
             "", f"`{shlex.join(['python', '-m', 'aecom_gym.baselines.search', *args.argv])}`",
             "", "| rank | trial | last evaluation (env steps) | recent return | last return "
             "| wall (s) | status | " + " | ".join(names) + " |",
             "|" + "---|" * (len(FIELDS) + len(names))]
    for r in rows:
        cells = [r["rank"], r["trial"], f"{r['timesteps']:,}", f"{r['recent_return']:.1f}",
                 f"{r['last_return']:.1f}", f"{r['wall_s']:.0f}", r["status"],
                 *(f"{v:.3g}" if isinstance(v, float) else v
                   for v in (r["point"][k] for k in names))]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    best = rows[0] if rows and rows[0]["status"] == "finished" else None
    if best is not None:
        table = training.load_hyperparams(args.algo, args.env) | to_overrides(
            args.algo, args.env, best["point"])
        (args.out / "best.yml").write_text(yaml.safe_dump({args.env: table}, sort_keys=False))
        lines += ["", f"Best: {best['trial']}, written to `best.yml`."]
    md = "\n".join(lines) + "\n"
    (args.out / "search.md").write_text(md)
    return md


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, metavar="ID")
    p.add_argument("--algo", default="sac", help=f"one of {', '.join(SPACES)}")
    p.add_argument("--samples", type=int, default=8, help="trials, the shipped setting first")
    p.add_argument("--timesteps", type=int, help="env steps of a trial that is never stopped "
                   "(default: the shipped budget)")
    p.add_argument("--grace", type=int, help="env steps before ASHA's first rung "
                   "(default: about a third of --timesteps)")
    p.add_argument("--reduction", type=float, default=3.0, help="ASHA's reduction factor")
    p.add_argument("--seed", type=int, default=0, help="every trial's training seed")
    p.add_argument("--search-seed", type=int, default=0, help="the random draws' seed")
    p.add_argument("--n-envs", type=int, help="parallel envs per trial (default: the shipped)")
    p.add_argument("--eval-freq", type=int, default=10000)
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--out", type=Path, default=Path("runs/search"))
    p.add_argument("--address", help="join this Ray cluster (default: start Ray locally)")
    p.add_argument("--quiet", action="store_true", help="no Tune progress, no worker output")
    args = p.parse_args(argv)
    args.argv = list(argv)
    if args.env not in aecom_gym.ENV_IDS:
        p.error(f"unknown env {args.env!r}; allowed: {', '.join(aecom_gym.ENV_IDS)}")
    if args.algo not in SPACES:
        p.error(f"unknown algo {args.algo!r}; allowed: {', '.join(SPACES)}")
    args.timesteps = args.timesteps or training.load_hyperparams(args.algo,
                                                                 args.env)["n_timesteps"]
    if args.grace is None and args.eval_freq > 0:  # a third of the budget, on an evaluation
        args.grace = max(args.timesteps // 3 // args.eval_freq, 1) * args.eval_freq
    for name in ("samples", "timesteps", "grace", "n_envs", "eval_freq", "eval_episodes"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            p.error(f"--{name.replace('_', '-')} must be positive, got {value}")
    if args.reduction <= 1:
        p.error(f"--reduction must be > 1, got {args.reduction}")
    if not args.eval_freq <= args.grace <= args.timesteps:
        p.error(f"need --eval-freq <= --grace <= --timesteps (an evaluation before the first "
                f"rung), got {args.eval_freq}, {args.grace}, {args.timesteps}")
    if args.timesteps % args.eval_freq or args.grace % args.eval_freq:
        p.error(f"--timesteps and --grace must be multiples of --eval-freq, so that the last "
                f"evaluation is at the budget and the first rung meets one; got "
                f"{args.timesteps}, {args.grace}, {args.eval_freq}")
    if args.seed < 0 or args.search_seed < 0:
        p.error("--seed and --search-seed must be >= 0")
    return args


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = ranked(run_search(args), args.timesteps)
    print(write_results(rows, args))
    print(f"aecom_gym.baselines.search: wrote {args.out / 'search.md'}")
    return 0 if rows and rows[0]["status"] == "finished" else 1


if __name__ == "__main__":
    sys.exit(main())
