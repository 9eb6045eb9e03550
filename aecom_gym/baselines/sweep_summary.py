"""The sweep's summary: per (env ID, algorithm), the interquartile mean (IQM) of the runs' final
evaluation return over seeds with a 95 % percentile-bootstrap interval, next to the baselines.

The IQM is the mean of the middle 50 % of the values (``scipy.stats.trim_mean(x, 0.25)``, the
statistic of Agarwal et al., *Deep RL at the Edge of the Statistical Precipice*, NeurIPS 2021,
and of their ``rliable``); its interval resamples the seeds with replacement (percentile
method, 10,000 resamples, a fixed generator, so a summary is reproducible). Both come from
``aecom_gym.baselines.statistics``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from aecom_gym.baselines.statistics import (  # noqa: F401 (iqm: re-exported)
    format_interval,
    iqm,
    iqm_interval,
    write_report,
)

#: columns of summary.csv
FIELDS = ("env", "policy", "kind", "seeds", "final_eval_iqm", "final_eval_ci_low",
          "final_eval_ci_high", "comparison_iqm", "comparison_ci_low", "comparison_ci_high",
          "comparison_std", "comparison_episodes")


def read_run(run_dir: Path) -> dict | None:
    """A finished run's env, algo, seed, final evaluation return (last row of ``eval.csv``)
    and its comparison table (``comparison/benchmark.csv``, rows per policy); None if the
    folder holds no finished run."""
    config = run_dir / "config.json"
    if not config.is_file():
        return None
    cfg = json.loads(config.read_text())
    if cfg.get("status") != "finished" or not (run_dir / "eval.csv").is_file():
        return None
    with (run_dir / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    comparison = {}
    table = run_dir / "comparison" / "benchmark.csv"
    if table.is_file():
        with table.open() as f:
            comparison = {r["policy"]: r for r in csv.DictReader(f)}
    return {"env": cfg["env"], "algo": cfg["algo"], "seed": cfg["seed"], "name": cfg["name"],
            "final_eval": float(rows[-1]["mean_return"]),
            "comparison": comparison.pop(cfg["name"], None), "others": comparison}


def summarize(runs: list[dict]) -> list[dict]:
    """summary.csv's rows: one per (env, algo) over its seeds, then the env's baselines (and
    the random policy) from the runs' comparisons, mean and std over their episodes."""
    out = []
    for env in dict.fromkeys(r["env"] for r in runs):
        of_env = [r for r in runs if r["env"] == env]
        for algo in dict.fromkeys(r["algo"] for r in of_env):
            group = sorted((r for r in of_env if r["algo"] == algo), key=lambda r: r["seed"])
            row = dict.fromkeys(FIELDS, "")
            row |= {"env": env, "policy": algo, "kind": "learned",
                    "seeds": " ".join(str(r["seed"]) for r in group)}
            row["final_eval_iqm"], row["final_eval_ci_low"], row["final_eval_ci_high"] = (
                iqm_interval([r["final_eval"] for r in group]))
            compared = [float(r["comparison"]["return_mean"]) for r in group if r["comparison"]]
            if compared:
                row["comparison_iqm"], row["comparison_ci_low"], row["comparison_ci_high"] = (
                    iqm_interval(compared))
                row["comparison_episodes"] = group[0]["comparison"]["episodes"]
            out.append(row)
        # the baselines are deterministic controllers on the comparison's fixed seeds: every
        # run of an env holds the same rows; the first run's stand for all
        others = next((r["others"] for r in of_env if r["others"]), {})
        for name, other in others.items():
            row = dict.fromkeys(FIELDS, "")
            row |= {"env": env, "policy": name,
                    "kind": "random" if name == "random" else "baseline",
                    "comparison_iqm": float(other["return_mean"]),
                    "comparison_std": float(other["return_std"]),
                    "comparison_episodes": other["episodes"]}
            out.append(row)
    return out


def _interval(value, low, high) -> str:
    return format_interval(value, low, high, alone="")


def markdown(rows: list[dict]) -> str:
    lines = ["| env | policy | seeds | final evaluation return, IQM [95 % CI] | "
             "comparison return, IQM [95 % CI] (baselines: mean +- std) |",
             "|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "learned":
            comparison = _interval(r["comparison_iqm"], r["comparison_ci_low"],
                                   r["comparison_ci_high"])
            name = f"**{r['policy']}**"
        else:
            comparison = f"{r['comparison_iqm']:.1f} +- {r['comparison_std']:.1f}"
            name = r["policy"]
        final = _interval(r["final_eval_iqm"], r["final_eval_ci_low"], r["final_eval_ci_high"])
        task = r["env"].removeprefix("AeCoM/").removesuffix("-v0")
        lines.append(f"| {task} | {name} | {r['seeds'] or '-'} | {final} | {comparison} |")
    return "\n".join(lines)


def write_summary(run_dirs: list[Path], out: Path) -> str:
    """Write ``summary.md`` and ``summary.csv`` into ``out`` over the finished runs among
    ``run_dirs``; returns the markdown."""
    runs = [r for r in (read_run(d) for d in run_dirs) if r is not None]
    rows = summarize(runs)
    episodes = next((r["comparison_episodes"] for r in rows if r["comparison_episodes"]), None)
    compared = (f"the final policy and the baselines on the same {episodes} episodes per "
                "policy after training (seeds from 1000)" if episodes else
                "none (the runs skipped it, --compare-episodes 0)")
    note = ("Final evaluation: the last evaluation during training (train.py's eval.csv). "
            f"Comparison: {compared}. IQM over the runs' seeds with a 95 % percentile-bootstrap "
            "interval.")
    text = f"# Sweep summary\n\n{len(runs)} finished runs under {out}.\n\n{note}\n\n" \
           f"{markdown(rows)}\n"
    write_report(out, "summary", text, rows, FIELDS)
    return text
