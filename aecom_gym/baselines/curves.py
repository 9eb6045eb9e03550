"""Learning curves: one run's ``eval.csv`` and ``eval.png`` (``write_curve``, after each of its
evaluations), and over training seeds ``learning_curves.png`` of ``benchmark --runs``.

Per env ID a panel, per (algorithm, training-only kwargs) a line: at each evaluation of
``train.py`` (its ``eval.csv``: ``timesteps``, ``mean_return`` over ``--eval-episodes``
episodes on the evaluation envs, with the training's env kwargs) the IQM over the runs that
reached it, and a band from the lowest to the highest run. Runs at several budgets of one
algorithm share a line: a longer run's first evaluations are those of a shorter one with the
same settings, so the line extends as far as the longest run.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from aecom_gym.baselines.seeds import learned_name, split_kwargs
from aecom_gym.baselines.statistics import iqm


def pyplot():
    """matplotlib's pyplot on the Agg backend (files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_curve(run_dir: Path, rows: list[dict]) -> None:
    """A run's evaluations so far: ``rows`` (``timesteps``, ``mean_return``, ``std_return``,
    ``mean_length``, ``wall_s``) to ``eval.csv``, and its curve to ``eval.png``."""
    with (run_dir / "eval.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["timesteps", "mean_return", "std_return",
                                               "mean_length", "wall_s"])
        writer.writeheader()
        writer.writerows(rows)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.2))
    t = [r["timesteps"] for r in rows]
    m = np.array([r["mean_return"] for r in rows])
    s = np.array([r["std_return"] for r in rows])
    ax.plot(t, m, marker="o")
    ax.fill_between(t, m - s, m + s, alpha=0.2)
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation return")
    ax.set_title(run_dir.name)
    fig.tight_layout()
    fig.savefig(run_dir / "eval.png", dpi=100)
    plt.close(fig)


def read_curve(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(timesteps, mean_return)`` of a run's ``eval.csv`` (empty arrays if it has none)."""
    path = Path(run_dir) / "eval.csv"
    if not path.is_file():
        return np.zeros(0), np.zeros(0)
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r["timesteps"]) for r in rows]),
            np.array([float(r["mean_return"]) for r in rows]))


def curve_lines(runs: dict[str, dict]) -> dict[str, dict[str, list[tuple]]]:
    """env ID -> line name -> the curves ``(timesteps, returns)`` of its runs.

    Args:
        runs: run name -> ``env``, ``algo``, ``env_kwargs`` and ``run_dir``.
    """
    out: dict[str, dict[str, list[tuple]]] = {}
    for run in runs.values():
        kwargs, training = split_kwargs(run.get("env_kwargs"))
        if kwargs:  # a variant of the env: not on the env's panel
            continue
        name = learned_name(run["algo"], training)
        curve = read_curve(run["run_dir"])
        if len(curve[0]):
            out.setdefault(run["env"], {}).setdefault(name, []).append(curve)
    return out


def aggregate(curves: list[tuple]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(timesteps, IQM, low, high)`` over the runs at each evaluation step that any run
    reached (runs are evaluated at the same steps: ``--eval-freq`` times the update size)."""
    steps = np.unique(np.concatenate([t for t, _ in curves]))
    centre, low, high = (np.empty(len(steps)) for _ in range(3))
    for i, step in enumerate(steps):
        values = np.array([r[t == step][0] for t, r in curves if np.any(t == step)])
        centre[i], low[i], high[i] = iqm(values), values.min(), values.max()
    return steps, centre, low, high


def plot_curves(runs: dict[str, dict], path: Path) -> Path | None:
    """Write the learning curves of ``runs`` (see ``curve_lines``) to ``path``; None if no run
    has an evaluation."""
    lines = curve_lines(runs)
    if not lines:
        return None
    from matplotlib.ticker import FuncFormatter

    plt = pyplot()

    fig, axes = plt.subplots(1, len(lines), figsize=(4.2 * len(lines), 3.2), squeeze=False)
    for ax, (env, by_name) in zip(axes[0], lines.items(), strict=True):
        for name, curves in by_name.items():
            t, centre, low, high = aggregate(curves)
            ax.plot(t, centre, label=f"{name} ({len(curves)} runs)")
            ax.fill_between(t, low, high, alpha=0.2)
        ax.set_title(env.removeprefix("AeCoM/"))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1e3:g}k"))
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return (IQM, band: min-max)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
