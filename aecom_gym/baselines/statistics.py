"""Statistics over training seeds, after Agarwal et al., *Deep Reinforcement Learning at the Edge
of the Statistical Precipice*, NeurIPS 2021 (the statistics of their ``rliable`` library).

Spec sheet:

- **IQM** (interquartile mean): the mean of the middle 50 % of the values,
  ``scipy.stats.trim_mean(x, 0.25)``: ``int(0.25 n)`` values cut off each end (none of 2 or 3
  values, so there it is the mean).
- **Intervals**: 95 % percentile-bootstrap intervals, 10,000 resamples from a fixed generator
  (seed 0), so a report is reproducible. A score with fewer than 2 values has no interval
  (``nan``); one whose values are all equal has that value as its interval.
- **What an interval is over** is the caller's: a learned algorithm's scores are one per
  training seed (the run's mean over the evaluation episodes), so its interval resamples seeds;
  a baseline has no training seed, its scores are the evaluation episodes, so its interval
  resamples episodes (``aecom_gym.baselines.seeds`` labels each row with which).
- **Stratified bootstrap** (``stratified_interval``): several samples (strata, e.g. the runs of
  each task) are resampled each within itself, independently, every resample keeping each
  stratum's size; the statistic (by default the IQM of all values pooled) is computed on the
  union. With one stratum it is the plain bootstrap over its values.
- **Probability of improvement** ``P(X > Y) + P(X = Y) / 2`` (the Mann-Whitney U over
  ``n m``; 1: every X beats every Y, 0.5: no difference). X: the learned policy's episode
  returns of all its runs (runs x episodes), Y: the reference policy's episode returns. Its
  interval resamples X's runs (each with its episodes) and Y's episodes independently.
- **Performance profile**: the fraction of scores above ``tau`` for each threshold ``tau``
  (rliable's score distribution), with a pointwise interval over the scores.

Library: ``scipy.stats.bootstrap`` (it resamples several samples independently: the
stratified bootstrap), not ``rliable``: rliable 1.2.0, the newest, needs ``arch < 8``, and
arch 7.2.0 fails to import with pandas 3.1 (``TypeError: deprecate_kwarg() missing 1
required positional argument: 'new_arg_name'``).
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 10_000
#: the elements of a probability-of-improvement batch (resamples x X values x Y values) at most
_POI_ELEMENTS = 20_000_000
LIBRARY = "scipy.stats.bootstrap, 10,000 resamples"


def iqm(values, axis: int = -1):
    """Interquartile mean along ``axis``: 25 % cut off each end (``int(0.25 n)`` values)."""
    from scipy.stats import trim_mean

    return trim_mean(values, 0.25, axis=axis)


def pooled_iqm(*strata, axis: int = -1):
    """The IQM of all strata's values together (along the last axis)."""
    return iqm(np.concatenate(strata, axis=-1))


def stratified_interval(strata: Sequence, statistic: Callable | None = None,
                        confidence: float = CONFIDENCE, n_resamples: int = RESAMPLES,
                        seed: int = 0, batch: int | None = None) -> tuple[float, float, float]:
    """``(statistic, low, high)`` with a stratified percentile-bootstrap interval.

    Args:
        strata: 1-D samples, each resampled within itself (e.g. one per task: its runs'
            scores). One stratum: the plain bootstrap.
        statistic: ``statistic(*strata, axis=-1)``, vectorised over leading axes; by default
            ``pooled_iqm``.
        batch: resamples per vectorised call (``scipy.stats.bootstrap``'s memory bound).
    """
    from scipy.stats import bootstrap

    samples = tuple(np.asarray(s, dtype=float).ravel() for s in strata)
    statistic = statistic or pooled_iqm
    centre = float(statistic(*samples, axis=-1))
    if min(len(s) for s in samples) < 2:
        return centre, float("nan"), float("nan")
    if all(np.all(s == samples[0][0]) for s in samples):  # every resample is the same
        return centre, centre, centre
    res = bootstrap(samples, statistic, vectorized=True, paired=False,
                    confidence_level=confidence, n_resamples=n_resamples, batch=batch,
                    method="percentile", rng=np.random.default_rng(seed))
    return centre, float(res.confidence_interval.low), float(res.confidence_interval.high)


def iqm_interval(values, confidence: float = CONFIDENCE, n_resamples: int = RESAMPLES,
                 seed: int = 0) -> tuple[float, float, float]:
    """``(IQM, low, high)`` of ``values`` with a percentile-bootstrap interval over them.

    One value: no interval (``nan``); equal values: the interval is that value.
    """
    return stratified_interval([values], None, confidence, n_resamples, seed)


def probability_of_improvement(x, y):
    """``P(X > Y) + P(X = Y) / 2`` over all pairs of ``x`` (..., n) and ``y`` (..., m), per
    leading index (the Mann-Whitney U over ``n m``, rliable's ``probability_of_improvement``
    for one task)."""
    x = np.asarray(x, dtype=float)[..., :, None]
    y = np.asarray(y, dtype=float)[..., None, :]
    return (x > y).mean(axis=(-2, -1)) + 0.5 * (x == y).mean(axis=(-2, -1))


def improvement_interval(x_runs, y, confidence: float = CONFIDENCE,
                         n_resamples: int = RESAMPLES, seed: int = 0):
    """``(P(X > Y), low, high)``: X the values of ``x_runs`` (runs x episodes), Y those of
    ``y`` (episodes). The interval resamples X's runs, each with all its episodes, and Y's
    values, independently (rliable's ``StratifiedIndependentBootstrap``)."""
    x = np.asarray(x_runs, dtype=float)
    x = x.reshape(len(x), -1)
    y = np.asarray(y, dtype=float).ravel()

    def statistic(runs, ys, axis=-1):
        xs = x[runs.astype(int)]  # (..., runs, episodes)
        return probability_of_improvement(xs.reshape(*xs.shape[:-2], -1), ys)

    batch = max(1, _POI_ELEMENTS // (x.size * y.size))
    return stratified_interval([np.arange(len(x)), y], statistic, confidence, n_resamples,
                               seed, batch)


def normalise(values, random: float, best: float) -> np.ndarray:
    """``(values - random) / (best - random)``: 0 the random policy, 1 the best baseline."""
    return (np.asarray(values, dtype=float) - random) / (best - random)


def performance_profile(scores, taus) -> np.ndarray:
    """The fraction of ``scores`` above each of ``taus`` (rliable's score distribution)."""
    s = np.asarray(scores, dtype=float).ravel()
    return (s[None, :] > np.asarray(taus, dtype=float).ravel()[:, None]).mean(axis=1)


def profile_interval(scores, taus, confidence: float = CONFIDENCE, n_resamples: int = 2000,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The profile at ``taus`` and its pointwise bootstrap interval over the scores."""
    out = np.array([stratified_interval(
        [scores], lambda s, axis=-1, tau=tau: (s > tau).mean(axis=-1), confidence,
        n_resamples, seed) for tau in np.asarray(taus, dtype=float)])
    return out[:, 0], out[:, 1], out[:, 2]


def plot_profiles(profiles: dict[str, dict[str, np.ndarray]], path: Path,
                  xlabel: str = "normalised return") -> None:
    """One panel per env (``profiles``: env -> policy -> normalised scores): each policy's
    profile with its 95 % band; dashed lines at 0 (random) and 1 (best baseline)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, max(len(profiles), 1), figsize=(4.2 * max(len(profiles), 1),
                                                                3.4), squeeze=False)
    for ax, (env, by_policy) in zip(axes[0], profiles.items(), strict=False):
        values = np.concatenate([np.ravel(v) for v in by_policy.values()] + [[0.0, 1.0]])
        pad = 0.1 * (values.max() - values.min())
        taus = np.linspace(values.min() - pad, values.max() + pad, 101)
        for name, scores in by_policy.items():
            centre, low, high = profile_interval(scores, taus)
            ax.step(taus, centre, where="post", label=f"{name} ({np.size(scores)} runs)")
            ax.fill_between(taus, np.nan_to_num(low, nan=centre),
                            np.nan_to_num(high, nan=centre), step="post", alpha=0.2)
        for x, mark in ((0.0, "random"), (1.0, "best baseline")):
            ax.axvline(x, color="grey", linestyle="--", linewidth=0.8)
            ax.text(x, 0.5, f" {mark}", rotation=90, fontsize=7, color="grey", va="center")
        ax.set_title(env.removeprefix("AeCoM/"), fontsize=9)
        ax.set_xlabel(f"{xlabel} " + r"$\tau$")
        ax.set_ylabel(r"fraction of runs with score $> \tau$")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=7)
    if not profiles:
        axes[0][0].text(0.5, 0.5, "no env with a baseline and the random policy\nto normalise by",
                        ha="center", va="center", transform=axes[0][0].transAxes)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def format_interval(value, low, high, spec: str = ".1f", alone: str = " (no interval)") -> str:
    """``value [low, high]`` in format ``spec``; ``-`` for no value (``""``), and the value with
    ``alone`` where it has no interval (``low`` nan)."""
    if value == "":
        return "-"
    if np.isnan(low):
        return f"{value:{spec}}{alone}"
    return f"{value:{spec}} [{low:{spec}}, {high:{spec}}]"


def write_report(out: Path, stem: str, text: str, rows: list[dict], fields) -> None:
    """``<stem>.md`` (``text``) and ``<stem>.csv`` (``rows`` with the columns ``fields``) in
    ``out``: the files of a report over seeds."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.md").write_text(text)
    with (out / f"{stem}.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
