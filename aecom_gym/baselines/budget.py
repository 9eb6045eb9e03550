"""The budget curve of ``benchmark --runs``: final return against training budget.

Written where one learned algorithm has runs at two or more budgets on one env (the runs'
``config.json`` ``timesteps``): ``budget_curve.png`` and the ``## Budget curve`` table of
``seeds.md``. It answers the question a gap to a baseline raises: does more training close
it, or has the curve flattened below it.

- A point: the runs at one budget, each scored by its mean return over the benchmark's
  evaluation episodes (the same episodes as every other row); the IQM over the runs, with a
  95 % percentile-bootstrap interval over them (``statistics.iqm_interval``) as error bars.
- Per env a panel, x the budget in env steps (log scale); the best baseline's and the random
  policy's mean return over the episodes as horizontal lines (the normalisation's references).
- The table gives each point's return and task metric with intervals and its normalised
  return, (return - random) / (best baseline - random), with the same intervals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aecom_gym.baselines.statistics import format_interval, iqm_interval, normalise


def budget_label(steps: int) -> str:
    """``300k``, ``1M``: a budget in env steps, short."""
    if steps >= 1_000_000:
        return f"{steps / 1e6:g}M"
    return f"{steps / 1e3:g}k" if steps >= 1_000 else str(steps)


def budget_points(groups: list) -> dict[str, dict[str, list]]:
    """env label -> algorithm -> its learned ``seeds.Group``s sorted by budget, for the
    algorithms with runs at two or more budgets on that env."""
    out: dict[str, dict[str, list]] = {}
    for g in groups:
        if g.kind == "learned" and g.steps:
            out.setdefault(g.label, {}).setdefault(g.algorithm, []).append(g)
    return {label: {algo: sorted(gs, key=lambda g: g.steps) for algo, gs in by_algo.items()
                    if len(gs) > 1}
            for label, by_algo in out.items()
            if any(len(gs) > 1 for gs in by_algo.values())}


def budget_table(points: dict[str, dict[str, list]], refs: dict, metrics: dict[str, str]) -> str:
    """The markdown ``## Budget curve`` table of ``points`` (``refs``: ``seeds.references``)."""
    lines = ["## Budget curve", "",
             "| env | algorithm | budget (env steps) | seeds | return IQM [95 % CI] | task metric "
             "IQM [95 % CI] | normalised return IQM [95 % CI] |", "|---|---|---|---|---|---|---|"]
    for label, by_algo in points.items():
        norm = refs[label][1]
        for algo, gs in by_algo.items():
            for g in gs:
                metric = format_interval(*iqm_interval(g.scores("metric")), ".3g")
                normalised = "-" if norm is None else format_interval(
                    *iqm_interval(normalise(g.scores("returns"), *norm)), ".2f")
                lines.append(f"| {label.removeprefix('AeCoM/')} | {algo} | {g.steps:,} | "
                             f"{' '.join(str(s) for s in g.seeds)} | "
                             f"{format_interval(*iqm_interval(g.scores('returns')))} | "
                             f"{metrics[g.env]}: {metric} | {normalised} |")
    return "\n".join(lines)


def plot_budget(points: dict[str, dict[str, list]], refs: dict, path: Path) -> None:
    """``budget_curve.png``: a panel per env of ``points``, each algorithm's IQM return with
    its interval against the budget, the best baseline and the random policy as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(points), figsize=(4.6 * len(points), 3.6), squeeze=False)
    for ax, (label, by_algo) in zip(axes[0], points.items(), strict=True):
        for algo, gs in by_algo.items():
            steps = np.array([g.steps for g in gs], dtype=float)
            centre, low, high = np.array([iqm_interval(g.scores("returns")) for g in gs],
                                         dtype=float).T
            errors = np.nan_to_num(np.stack([centre - low, high - centre]))
            n = "/".join(str(len(g.seeds)) for g in gs)
            ax.errorbar(steps, centre, yerr=errors, marker="o", capsize=3,
                        label=f"{algo} ({n} seeds)")
        best, norm = refs[label]
        if norm is not None:
            for value, name in ((norm[1], f"best baseline ({best.policy})"),
                                (norm[0], "random")):
                ax.axhline(value, color="grey", linestyle="--", linewidth=0.8)
                ax.text(0.01, value, name, fontsize=7, color="grey", va="bottom",
                        transform=ax.get_yaxis_transform())  # x in axes units, y in data
        ax.set_xscale("log")
        budgets = sorted({g.steps for gs in by_algo.values() for g in gs})
        ax.set_xticks(budgets, [budget_label(s) for s in budgets])
        ax.minorticks_off()
        ax.set_xlim(budgets[0] / 1.6, budgets[-1] * 1.6)
        ax.set_title(label.removeprefix("AeCoM/"), fontsize=9)
        ax.set_xlabel("training budget (env steps)")
        ax.set_ylabel("return, IQM over runs")
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)

