"""The benchmark over training seeds (``python -m aecom_gym.baselines.benchmark --runs ...``).

The runs of one (env ID, algorithm) are its training seeds: each run's final policy and the
env's baselines play the same evaluation episodes, and per (env ID, policy) ``seeds.md`` and
``seeds.csv`` give the IQM of the return, the task metric and the slack time with 95 %
intervals, and for each learned algorithm its probability of improvement over the env's best
baseline; ``performance_profiles.png`` the runs' normalised returns as performance profiles.
A learned algorithm's intervals are over its training seeds (a run's score: its mean over
the episodes); a baseline's, the random policy's and a single policy's (``--policies``) are
over the evaluation episodes, as they have no training seed; every row says which. The
statistics are ``aecom_gym.baselines.statistics``'s (Agarwal et al., NeurIPS 2021).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aecom_gym.baselines.budget import budget_label, budget_points, budget_table, plot_budget
from aecom_gym.baselines.statistics import (
    LIBRARY,
    format_interval,
    improvement_interval,
    iqm_interval,
    normalise,
    plot_profiles,
    stratified_interval,
    write_report,
)

#: columns of seeds.csv
FIELDS = ("env", "policy", "kind", "interval_over", "n", "seeds", "episodes",
          "return_iqm", "return_ci_low", "return_ci_high",
          "metric", "metric_iqm", "metric_ci_low", "metric_ci_high",
          "slack_time_iqm", "slack_time_ci_low", "slack_time_ci_high",
          "normalised_iqm", "normalised_ci_low", "normalised_ci_high",
          "improvement_over", "improvement", "improvement_ci_low", "improvement_ci_high")
#: (column prefix, ``Result`` attribute) of the scores with an IQM and interval
SCORES = (("return", "returns"), ("metric", "metric"), ("slack_time", "slack_time"))
ALL_ENVS = "all envs"
#: env kwargs that shape only the training reward: a run trained with them plays the
#: registered env, next to its baselines, as a policy named after them (``ppo reward=staged``)
TRAINING_KWARGS = ("reward",)


def split_kwargs(env_kwargs: dict | None) -> tuple[dict, dict]:
    """``(the env kwargs a run is evaluated with, the training-only ones)``."""
    kwargs = dict(env_kwargs or {})
    training = {k: kwargs.pop(k) for k in TRAINING_KWARGS if k in kwargs}
    return kwargs, training


def learned_name(algo: str, training: dict) -> str:
    """A learned row's name: the algorithm and its training-only kwargs (``ppo reward=staged``)."""
    return " ".join([algo, *(f"{k}={v}" for k, v in training.items())])


def _is_run(path: Path) -> bool:
    """A train.py run folder (``model.zip``) or a DAgger one (``model.pt``,
    ``aecom_gym.baselines.dagger``)."""
    return (path / "config.json").is_file() and any(
        (path / model).is_file() for model in ("model.zip", "model.pt"))


def find_runs(paths) -> tuple[list[Path], list[Path]]:
    """``(finished, unfinished)`` run folders among ``paths``: each a run folder
    (``config.json`` and ``model.zip``, or a DAgger run's ``model.pt``) or a folder whose
    sub-folders are.

    Raises:
        ValueError: a path that is neither.
    """
    finished, unfinished = [], []
    for path in map(Path, paths):
        if _is_run(path):
            found = [path]
        else:
            found = sorted(d for d in path.iterdir() if _is_run(d)) if path.is_dir() else []
        if not found:
            raise ValueError(f"--runs {path}: neither a train.py run folder nor a folder of "
                             "run folders")
        for run in found:
            status = json.loads((run / "config.json").read_text()).get("status")
            (finished if status == "finished" else unfinished).append(run.resolve())
    return list(dict.fromkeys(finished)), list(dict.fromkeys(unfinished))


@dataclass
class Group:
    """One row's episodes: a learned algorithm's runs (one ``Result`` per training seed) or
    one other policy's ``Result``."""

    env: str  # env ID
    label: str  # the env ID, with the env kwargs of runs trained on a variant
    policy: str  # the algorithm of learned runs, else the policy's name
    kind: str  # learned, baseline, random or policy (a --policies one)
    results: list = field(default_factory=list)
    seeds: list = field(default_factory=list)
    algorithm: str = ""  # a learned row's algorithm name, without its budget
    steps: int | None = None  # a learned row's training budget (env steps), if known

    def scores(self, attr: str) -> np.ndarray:
        """One value per training seed (the run's mean over the episodes), else per episode."""
        if self.kind == "learned":
            return np.array([np.mean(getattr(r, attr)) for r in self.results])
        return np.asarray(getattr(self.results[0], attr), dtype=float)

    @property
    def interval_over(self) -> str:
        n = len(self.scores("returns"))
        what = "training seed" if self.kind == "learned" else "evaluation episode"
        return f"{n} {what}{'s' if n != 1 else ''}"

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.scores("returns")))


def group(results: list, runs: dict[str, dict]) -> list[Group]:
    """``results`` (``benchmark.Result``) as rows: the results of ``runs`` (name -> ``algo``,
    ``seed``, ``env_kwargs``) by (env, env kwargs, algorithm), the others one a row; per env
    the learned rows first."""
    from aecom_gym.baselines import BASELINES

    groups: dict[tuple, Group] = {}
    budgets: dict[tuple, set] = {}  # (label, name) -> the budgets of its runs
    for res in results:
        run = runs.get(res.policy)
        if run is not None:
            kwargs, training = split_kwargs(run.get("env_kwargs"))
            label = res.env + (f" {json.dumps(kwargs, sort_keys=True)}" if kwargs else "")
            name = learned_name(run["algo"], training)
            steps = run.get("timesteps")
            g = groups.setdefault((label, "learned", name, steps), Group(
                res.env, label, name, "learned", algorithm=name, steps=steps))
            budgets.setdefault((label, name), set()).add(steps)
            g.results.append(res)
            g.seeds.append(run.get("seed"))
            continue
        kind = ("random" if res.policy == "random" else
                "baseline" if res.policy in BASELINES.get(res.env, {}) else "policy")
        groups.setdefault((res.env, kind, res.policy, None),
                          Group(res.env, res.env, res.policy, kind, [res]))
    for (label, _, name, steps), g in groups.items():  # one algorithm at several budgets
        if g.kind == "learned" and len(budgets[label, name]) > 1 and steps:
            g.policy = f"{name} @{budget_label(steps)}"
    for g in (g for g in groups.values() if g.kind == "learned"):  # runs by seed
        order = sorted(range(len(g.seeds)), key=lambda i: (g.seeds[i] is None, g.seeds[i]))
        g.results, g.seeds = [g.results[i] for i in order], [g.seeds[i] for i in order]
    labels = list(dict.fromkeys(g.label for g in groups.values()))
    algorithms = list(dict.fromkeys(g.algorithm for g in groups.values() if g.kind == "learned"))

    def key(g: Group):  # learned rows by algorithm, an algorithm's budgets smallest first
        if g.kind != "learned":
            return labels.index(g.label), True, 0, 0
        return labels.index(g.label), False, algorithms.index(g.algorithm), g.steps or 0

    return sorted(groups.values(), key=key)


def references(groups: list[Group]) -> dict[str, tuple[Group | None, tuple | None]]:
    """env label -> (the reference of the probability of improvement: the baseline of the
    highest mean return, else the random policy; ``(random, best baseline)`` mean returns, the
    normalisation, where both are there and differ)."""
    out = {}
    for label in dict.fromkeys(g.label for g in groups):
        baselines = [g for g in groups if g.label == label and g.kind == "baseline"]
        random = next((g for g in groups if g.label == label and g.kind == "random"), None)
        best = max(baselines, key=lambda g: g.mean_return) if baselines else None
        norm = None
        if best is not None and random is not None and best.mean_return != random.mean_return:
            norm = (random.mean_return, best.mean_return)
        out[label] = (best or random, norm)
    return out


def row(g: Group, reference: Group | None, norm: tuple | None, metric: str) -> dict:
    """seeds.csv's row of ``g``."""
    out = dict.fromkeys(FIELDS, "")
    out |= {"env": g.label, "policy": g.policy, "kind": g.kind,
            "interval_over": g.interval_over, "n": len(g.scores("returns")),
            "seeds": " ".join(str(s) for s in g.seeds), "episodes": len(g.results[0].returns),
            "metric": metric}
    for key, attr in SCORES:
        out[f"{key}_iqm"], out[f"{key}_ci_low"], out[f"{key}_ci_high"] = (
            iqm_interval(g.scores(attr)))
    if norm is not None:
        out["normalised_iqm"], out["normalised_ci_low"], out["normalised_ci_high"] = (
            iqm_interval(normalise(g.scores("returns"), *norm)))
    if g.kind == "learned" and reference is not None:
        out["improvement_over"] = reference.policy
        out["improvement"], out["improvement_ci_low"], out["improvement_ci_high"] = (
            improvement_interval([r.returns for r in g.results], reference.results[0].returns))
    return out


def normalised_runs(groups: list[Group], refs: dict) -> dict[str, dict[str, np.ndarray]]:
    """env label -> algorithm -> its runs' normalised returns (envs that have a
    normalisation)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for g in groups:
        norm = refs[g.label][1]
        if g.kind == "learned" and norm is not None:
            out.setdefault(g.label, {})[g.policy] = normalise(g.scores("returns"), *norm)
    return out


def across_envs(profiles: dict[str, dict[str, np.ndarray]]) -> list[dict]:
    """Per algorithm with runs in 2 or more envs (on their default kwargs): the IQM of the
    runs' normalised returns over all those envs, its interval a stratified bootstrap (runs
    resampled within each env)."""
    by_algo: dict[str, list[np.ndarray]] = {}
    for label, algos in profiles.items():
        if " " not in label:  # not a variant with env kwargs
            for algo, scores in algos.items():
                by_algo.setdefault(algo, []).append(scores)
    out = []
    for algo, strata in by_algo.items():
        if len(strata) < 2:
            continue
        n = sum(len(s) for s in strata)
        r = dict.fromkeys(FIELDS, "")
        r |= {"env": ALL_ENVS, "policy": algo, "kind": "learned", "n": n,
              "interval_over": f"{n} training runs in {len(strata)} envs, stratified by env"}
        r["normalised_iqm"], r["normalised_ci_low"], r["normalised_ci_high"] = (
            stratified_interval(strata))
        out.append(r)
    return out


def _cell(r: dict, key: str, spec: str) -> str:
    return format_interval(r[f"{key}_iqm"], r[f"{key}_ci_low"], r[f"{key}_ci_high"], spec)


def markdown(rows: list[dict]) -> str:
    """One table per env (its task metric's column), then the across-envs table."""
    parts = []
    for label in dict.fromkeys(r["env"] for r in rows if r["env"] != ALL_ENVS):
        of_env = [r for r in rows if r["env"] == label]
        over = ("random" if any(r["improvement_over"] == "random" for r in of_env)
                else "best baseline")
        lines = [f"## {label.removeprefix('AeCoM/')}", "",
                 "| policy | kind | interval over | return IQM [95 % CI] | "
                 f"{of_env[0]['metric']} IQM [95 % CI] | slack time (s) IQM [95 % CI] | "
                 f"P(improvement over {over}) [95 % CI] |", "|---|---|---|---|---|---|---|"]
        for r in of_env:
            poi = "-"
            if r["improvement"] != "":
                poi = (_cell({**r, "improvement_iqm": r["improvement"]}, "improvement", ".2f")
                       + f" vs {r['improvement_over']}")
            name = f"**{r['policy']}**" if r["kind"] == "learned" else r["policy"]
            lines.append(f"| {name} | {r['kind']} | {r['interval_over']} | "
                         f"{_cell(r, 'return', '.1f')} | {_cell(r, 'metric', '.3g')} | "
                         f"{_cell(r, 'slack_time', '.2f')} | {poi} |")
        parts.append("\n".join(lines))
    overall = [r for r in rows if r["env"] == ALL_ENVS]
    if overall:
        lines = ["## All envs", "", "| algorithm | interval over | normalised return IQM "
                 "[95 % CI] |", "|---|---|---|"]
        lines += [f"| **{r['policy']}** | {r['interval_over']} | "
                  f"{_cell(r, 'normalised', '.2f')} |" for r in overall]
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def training_table(runs: dict[str, dict]) -> str:
    """Each run's budget and training wall time (``config.json``'s ``throughput``, summed over
    the sessions that trained it: a resumed run has several). A run without a step budget (a
    DAgger run's is its episodes) shows the env steps it trained on. A run's checkpoints
    scored as budgets (``benchmark --budgets``) are the run's own training, not rows."""
    lines = ["## Training runs", "", "| run | budget (env steps) | training wall time | "
             "env steps/s |", "|---|---|---|---|"]
    for name, run in sorted((n, r) for n, r in runs.items() if not r.get("checkpoint")):
        sessions = run.get("throughput") or []
        wall = sum(t["wall_s"] for t in sessions)
        steps = sum(t["env_steps"] for t in sessions)
        rate = f"{steps / wall:.0f}" if wall > 0 else "-"
        lines.append(f"| {name} | {run.get('timesteps') or steps or '-'} | "
                     f"{wall / 60:.1f} min | {rate} |" if sessions else f"| {name} | - | - | - |")
    return "\n".join(lines)


NOTES = """\
- IQM: the interquartile mean, the mean of the middle 50 % of the values (Agarwal et al.,
  *Deep RL at the Edge of the Statistical Precipice*, NeurIPS 2021).
- Intervals: 95 % percentile bootstrap ({library}). A learned algorithm's are over its
  training seeds (a run's score: its mean over the episodes); a baseline's and the random
  policy's are over the evaluation episodes (no training seed); the "interval over" column
  says which.
- P(improvement): P(X > Y) + P(X = Y) / 2, X the learned runs' episode returns (runs x
  episodes), Y the episode returns of the env's best baseline (the highest mean return; the
  random policy where there is none); its interval resamples the runs and the baseline's
  episodes independently.
- performance_profiles.png: per env, the fraction of runs whose normalised return, (return -
  random) / (best baseline - random) with means over the episodes, is above tau, with 95 %
  bands over the runs. "All envs": the IQM of the normalised returns of an algorithm's runs
  in all envs, a stratified bootstrap (runs resampled within each env)."""


def write_seeds(results: list, runs: dict[str, dict], out: Path, metrics: dict[str, str],
                seed: int | None = None) -> str:
    """Write ``seeds.md``, ``seeds.csv`` and ``performance_profiles.png`` into ``out``, and
    ``budget_curve.png`` where an algorithm has runs at several budgets
    (``aecom_gym.baselines.budget``).

    Args:
        results: the benchmark's ``Result`` per (env, policy), the runs' among them.
        runs: run name -> ``algo``, ``seed``, ``env_kwargs`` (its ``config.json``'s).
        metrics: env ID -> the label of its task metric.
        seed: the first evaluation episode's env seed (for the text).

    Returns: the markdown.
    """
    groups = group(results, runs)
    refs = references(groups)
    rows = [row(g, *refs[g.label], metrics[g.env]) for g in groups]
    profiles = normalised_runs(groups, refs)
    rows += across_envs(profiles)
    episodes = len(results[0].returns)
    seeds = f" (env seeds {seed} to {seed + episodes - 1})" if seed is not None else ""
    algos = ", ".join(dict.fromkeys(g.policy for g in groups if g.kind == "learned"))
    budgets = budget_points(groups)
    curve = f"{budget_table(budgets, refs, metrics)}\n\n" if budgets else ""
    n_runs = sum(not r.get("checkpoint") for r in runs.values())
    at = len(runs) - n_runs
    scored = f" and {at} of their checkpoints as budgets" if at else ""
    text = (f"# Benchmark over training seeds\n\n{n_runs} runs{scored} ({algos}); every policy on "
            f"the same {episodes} evaluation episodes{seeds}.\n\n"
            f"{NOTES.format(library=LIBRARY)}\n\n{markdown(rows)}\n\n{curve}"
            f"{training_table(runs)}\n")
    write_report(out, "seeds", text, rows, FIELDS)
    plot_profiles(profiles, out / "performance_profiles.png",
                  xlabel="(return - random) / (best baseline - random)")
    if budgets:
        plot_budget(budgets, refs, out / "budget_curve.png")
    return text
