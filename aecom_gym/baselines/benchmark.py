"""Benchmark: the paper's baselines and learned policies on every env ID they fit.

    python -m aecom_gym.baselines.benchmark                # baselines + random, all IDs
    python -m aecom_gym.baselines.benchmark --policies runs/hover-bend_ppo_s0 --episodes 20
    python -m aecom_gym.baselines.benchmark --envs AeCoM/hover-bend-v0 --out out/benchmark
    python -m aecom_gym.baselines.benchmark --runs runs/bench/*_ppo_s* --episodes 10

Every policy runs through one loop (``reset()``, ``predict(obs)``) on the same seeds. Per
policy and env: mean +- std return, the task metric, slack time and control cost. Writes
``benchmark.md``, ``benchmark.csv`` and ``benchmark.png`` into ``--out``.

``--runs`` takes train.py run folders (or folders holding them) as training seeds: the runs of
one (env ID, algorithm) and their env's baselines play the same episodes, and ``seeds.md`` and
``seeds.csv`` give per (env ID, policy) the IQM of the return, task metric and slack time with
95 % bootstrap intervals (over the training seeds for a learned algorithm, over the evaluation
episodes for a baseline) and the probability of improvement over the best baseline
(``aecom_gym.baselines.seeds``); ``performance_profiles.png`` the runs' normalised returns and
``learning_curves.png`` their evaluation curves (``aecom_gym.baselines.curves``);
``budget_curve.png`` and seeds.md's budget table, where one algorithm has runs at several
budgets, the final return against the budget (``aecom_gym.baselines.budget``). The
statistics (``aecom_gym.baselines.statistics``) use scipy's bootstrap.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import aecom_gym

#: env ID -> (info key of the task metric, how it is aggregated over an episode, label)
TASK_METRICS = {
    "AeCoM/hover-bend-v0": ("tip_orientation_error_deg", "mean", "tip orientation error (deg)"),
    "AeCoM/circle-trace-v0": ("tip_rms_mm", "last", "tip RMS (mm)"),
    "AeCoM/aerial-grasp-v0": ("is_success", "last", "success rate"),
    "AeCoM/varying-tip-load-v0": ("tip_error_mm", "mean", "tip error (mm)"),
}


class RandomPolicy:
    """Uniform random actions (seeded), the floor every learned policy must clear."""

    name = "random"

    def __init__(self, env, seed: int = 0):
        self.space = env.action_space
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.space.seed(self.seed)
        self.seed += 1

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.space.sample(), None


@dataclass
class Result:
    policy: str
    env: str
    returns: list[float] = field(default_factory=list)
    metric: list[float] = field(default_factory=list)
    slack_time: list[float] = field(default_factory=list)
    control_cost: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    diverged: int = 0  # episodes that ended because the physics diverged
    step_us: float = 0.0

    def row(self) -> dict:
        def ms(x):
            return float(np.mean(x)), float(np.std(x))

        r, m, s, c = ms(self.returns), ms(self.metric), ms(self.slack_time), ms(self.control_cost)
        return {"env": self.env, "policy": self.policy, "episodes": len(self.returns),
                "return_mean": r[0], "return_std": r[1], "metric": TASK_METRICS[self.env][2],
                "metric_mean": m[0], "metric_std": m[1], "slack_time_s": s[0],
                "control_cost": c[0], "mean_length": float(np.mean(self.lengths)),
                "diverged_episodes": self.diverged, "policy_step_us": self.step_us}


def evaluate(policy, env: gym.Env, env_id: str, seeds, name: str) -> Result:
    """Run ``policy`` for one episode per seed; collect return and task metrics."""
    key, how, _ = TASK_METRICS[env_id]
    result = Result(name, env_id)
    policy_time, policy_calls = 0.0, 0
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        policy.reset()
        done, ret, values, cost, n = False, 0.0, [], 0.0, 0
        while not done:
            t = time.perf_counter()
            action, _ = policy.predict(obs, deterministic=True)
            policy_time += time.perf_counter() - t
            policy_calls += 1
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            ret += reward
            cost += float(np.mean(np.square(np.clip(action, -1, 1))))
            n += 1
            if key in info:
                values.append(float(info[key]))
        result.returns.append(ret)
        result.metric.append(values[-1] if how == "last" else float(np.mean(values)))
        result.slack_time.append(float(np.sum(info.get("slack_time", 0.0))))
        result.control_cost.append(cost / n)
        result.lengths.append(n)
        result.diverged += bool(info.get("diverged", False))
    result.step_us = 1e6 * policy_time / max(policy_calls, 1)
    return result


def baseline_policies(env: gym.Env, env_id: str) -> dict:
    """The paper's baselines registered for ``env_id`` that apply to this env's action mode."""
    from aecom_gym.baselines import BASELINES, make_baseline

    out = {}
    for name in BASELINES.get(env_id, {}):
        try:
            out[name] = make_baseline(env, name)
        except ValueError:  # e.g. a rotors-mode baseline on an arm-mode env
            continue
    return out


def run(env_id: str, policies: dict, episodes: int, seed: int, env_kwargs=None) -> list[Result]:
    env = gym.make(env_id, **(env_kwargs or {}))
    seeds = seed + np.arange(episodes)
    results = [evaluate(p, env, env_id, seeds, name) for name, p in policies.items()]
    env.close()
    return results


def markdown(results: list[Result]) -> str:
    lines = ["| env | policy | return | task metric | slack time (s) | control cost |",
             "|---|---|---|---|---|---|"]
    for res in results:
        r = res.row()
        lines.append(
            f"| {r['env'].removeprefix('AeCoM/')} | {r['policy']} | "
            f"{r['return_mean']:.1f} +- {r['return_std']:.1f} | {r['metric']}: "
            f"{r['metric_mean']:.3g} +- {r['metric_std']:.2g} | {r['slack_time_s']:.2f} | "
            f"{r['control_cost']:.3f} |")
    diverged = [f"{r.policy} on {r.env}: {r.diverged} of {len(r.returns)}"
                for r in results if r.diverged]
    if diverged:  # their returns are of episodes cut short: say so under the table
        lines.append("\n**Episodes that diverged** (the physics went unstable; "
                     "`python -m aecom_gym.studies.stability`): " + "; ".join(diverged))
    return "\n".join(lines)


def write_outputs(results: list[Result], out: Path) -> str:
    out.mkdir(parents=True, exist_ok=True)
    table = markdown(results)
    (out / "benchmark.md").write_text(table + "\n")
    rows = [r.row() for r in results]
    with (out / "benchmark.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    _plot(results, out / "benchmark.png")
    return table


def _plot(results: list[Result], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = list(dict.fromkeys(r.env for r in results))
    fig, axes = plt.subplots(1, len(envs), figsize=(4 * len(envs), 3.2), squeeze=False)
    for ax, env_id in zip(axes[0], envs, strict=True):
        rs = [r for r in results if r.env == env_id]
        ax.bar([r.policy for r in rs], [np.mean(r.returns) for r in rs],
               yerr=[np.std(r.returns) for r in rs], capsize=3)
        ax.set_title(env_id.removeprefix("AeCoM/"))
        ax.set_ylabel("return")
        ax.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def compare_run(run_dir: Path, episodes: int = 10, seed: int = 1000) -> str:
    """A train.py run against the random policy and its env's baselines, same seeds."""
    from aecom_gym.baselines.seeds import split_kwargs
    from aecom_gym.deployment.policy import LearnedPolicy

    learned = LearnedPolicy(run_dir)
    kwargs, _ = split_kwargs(learned.config.get("env_kwargs"))
    env = gym.make(learned.env_id, **kwargs)
    policies = {learned.name: learned, "random": RandomPolicy(env, seed),
                **baseline_policies(env, learned.env_id)}
    env.close()
    results = run(learned.env_id, policies, episodes, seed, kwargs)
    return write_outputs(results, Path(run_dir) / "comparison")


def unique_name(policy, path: Path, taken: dict, option: str, noun: str = "policies"):
    """``policy`` renamed ``<name> (<parent folder>)`` if ``taken`` (name -> path) has its name:
    the same run name in two sweeps (a budget curve's folders, a search's and a benchmark's).

    Raises:
        ValueError: that name is taken too.
    """
    if policy.name in taken:
        policy.name = f"{policy.name} ({Path(path).resolve().parent.name})"
    if policy.name in taken:
        raise ValueError(f"{option}: two {noun} named {policy.name}: {taken[policy.name]} "
                         f"and {path}")
    return policy


def load_runs(paths) -> tuple[dict, dict]:
    """The finished train.py runs among ``paths`` (run folders, or folders holding them):
    ``(LearnedPolicy by run name, run folder by run name)``; unfinished ones are left out with
    a note on stderr.

    Raises:
        ValueError: a path that holds no run, no finished run, or two runs of one name in
            folders of one name (runs of one name in differently named folders are told
            apart by the folder: ``hover-bend_ppo_s0 (budget-1m)``).
    """
    from aecom_gym.baselines.seeds import find_runs
    from aecom_gym.deployment.policy import LearnedPolicy

    finished, unfinished = find_runs(paths)
    for run_dir in unfinished:
        print(f"--runs: {run_dir} left out: the run has not finished", file=sys.stderr)
    runs, where = {}, {}
    for run_dir in finished:
        policy = unique_name(LearnedPolicy(run_dir), run_dir, where, "--runs", "runs")
        runs[policy.name], where[policy.name] = policy, run_dir
    if not runs:
        raise ValueError("--runs: no finished run among " + " ".join(map(str, paths)))
    return runs, where


def checkpoint_runs(runs: dict, folders: dict, budgets) -> dict[str, tuple]:
    """Each run's checkpoint at each of ``budgets`` below the run's own budget, as a run of
    that budget: ``{name: (LearnedPolicy, env steps, run name)}``, named ``<run> @<budget>``.

    With constant hyperparameters (no schedule over the budget) a run's checkpoint at ``B``
    is where a run trained to ``B`` with the same seed would stand, but for the last update:
    the checkpoint falls inside a rollout, so it is at most one update (``n_steps x n_envs``
    env steps for PPO) behind. So one long run per seed gives every point of a budget curve.

    Args:
        runs, folders: ``benchmark.load_runs``' policies and folders by run name.
        budgets: env steps, each a multiple of the runs' ``checkpoint_freq``.

    Raises:
        ValueError: a budget above a run's own, or one it has no checkpoint at.
    """
    from aecom_gym.baselines.budget import budget_label
    from aecom_gym.deployment.checkpoints import checkpoint_path
    from aecom_gym.deployment.policy import LearnedPolicy

    out = {}
    for name, policy in runs.items():
        total = policy.config.get("timesteps")
        for steps in budgets:
            if total is None or steps > total:
                raise ValueError(f"--budgets {steps}: {name} has no checkpoints up to it "
                                 f"(trained for {total} env steps)")
            if steps == total:  # the run itself
                continue
            path = checkpoint_path(folders[name], steps)
            if not path.is_file():
                every = policy.config.get("checkpoint_freq", 50000)
                raise ValueError(f"--budgets {steps}: {name} has no checkpoint at {steps} env "
                                 f"steps (it saves one every {every})")
            checkpoint = LearnedPolicy(path)
            checkpoint.name = f"{name} @{budget_label(steps)}"
            out[checkpoint.name] = (checkpoint, steps, name)
    return out


def _eval_kwargs(policy) -> dict:
    """The env kwargs a learned policy plays with: its training's, less those that only
    shaped the reward (``seeds.TRAINING_KWARGS``)."""
    from aecom_gym.baselines.seeds import split_kwargs

    return split_kwargs(policy.config.get("env_kwargs"))[0]


def main(argv=None) -> None:
    from aecom_gym.deployment.policy import LearnedPolicy

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", nargs="*", default=list(aecom_gym.ENV_IDS))
    p.add_argument("--policies", nargs="*", default=[], help="train.py run folders or .zip files")
    p.add_argument("--runs", nargs="*", default=[], type=Path,
                   help="train.py run folders, or folders holding them: the training seeds of "
                        "seeds.md (IQM over seeds, probability of improvement)")
    p.add_argument("--budgets", nargs="+", type=int, default=[], metavar="STEPS",
                   help="with --runs: also score each run's checkpoint at these env steps, as a "
                        "run of that budget (the budget curve from one long run per seed)")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--out", type=Path, default=Path("out/benchmark"))
    p.add_argument("--no-baselines", action="store_true")
    args = p.parse_args(argv)
    unknown = [e for e in args.envs if e not in aecom_gym.ENV_IDS]
    if unknown:
        p.error(f"unknown env(s) {unknown}; allowed: {', '.join(aecom_gym.ENV_IDS)}")
    if args.episodes <= 0:
        p.error("--episodes must be positive")
    if args.budgets and not args.runs:
        p.error("--budgets scores the checkpoints of --runs: give --runs")
    if any(b <= 0 for b in args.budgets):
        p.error("--budgets must be positive env steps")
    learned, named = [], {}
    try:
        for path in args.policies:
            learned.append(unique_name(LearnedPolicy(path), path, named, "--policies"))
            named[learned[-1].name] = path
        runs, folders = load_runs(args.runs) if args.runs else ({}, {})
        checkpoints = checkpoint_runs(runs, folders, args.budgets)
    except (FileNotFoundError, ValueError) as err:
        p.error(str(err))
    if runs:  # the envs of the runs only
        args.envs = [e for e in args.envs if any(lp.env_id == e for lp in runs.values())]
        if not args.envs:
            p.error("--runs: no run is of the --envs given")
        learned += list(runs.values()) + [policy for policy, _, _ in checkpoints.values()]
    results = []
    for env_id in args.envs:
        env = gym.make(env_id)
        policies = {"random": RandomPolicy(env, args.seed)}
        if not args.no_baselines:
            policies.update(baseline_policies(env, env_id))
        size = env.observation_space.shape[0]
        env.close()
        fitting = [lp for lp in learned if lp.env_id in (None, env_id)
                   and lp.observation_size == size and not _eval_kwargs(lp)]
        policies.update({lp.name: lp for lp in fitting})
        results += run(env_id, policies, args.episodes, args.seed)
        # learned policies trained with non-default env kwargs run on their own env variant
        # (those that only shaped the training reward play the registered env, above)
        for lp in learned:
            if lp.env_id == env_id and _eval_kwargs(lp):
                results += run(env_id, {lp.name: lp}, args.episodes, args.seed,
                               _eval_kwargs(lp))
    print(write_outputs(results, args.out))
    if runs:
        from aecom_gym.baselines.seeds import write_seeds

        meta = {name: {"algo": lp.algo, "seed": lp.config.get("seed"),
                       "env_kwargs": lp.config.get("env_kwargs") or {},
                       "timesteps": lp.config.get("timesteps"),
                       "throughput": lp.config.get("throughput", [])}
                for name, lp in runs.items()}
        at = {name: meta[run] | {"timesteps": steps, "checkpoint": True}
              for name, (_, steps, run) in checkpoints.items()}
        labels = {env_id: label for env_id, (_, _, label) in TASK_METRICS.items()}
        print(write_seeds(results, meta | at, args.out, labels, args.seed))
        from aecom_gym.baselines.curves import plot_curves

        plot_curves({name: m | {"env": runs[name].env_id, "run_dir": folders[name]}
                     for name, m in meta.items()}, args.out / "learning_curves.png")


if __name__ == "__main__":
    main()
