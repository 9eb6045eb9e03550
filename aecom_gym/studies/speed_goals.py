"""The speed goals over several ``bench --against`` runs: one row per run, and how many met each.

``python -m aecom_gym.bench --against 26aa9ca --rounds 10 --runs 6`` repeats the side-by-side
comparison (``speed_against``) six times, prints each run's table as it ends, then this
summary. One run's figures move with the host by more than their rounds spread within it
(``docs/performance.md``), so a goal is judged over runs: the summary gives each figure's
median and range over the runs, and in how many of them it met its goal.

========================  ==================================================================
figure (a run's)          goal
========================  ==================================================================
single env, each ID       steps/s against the other commit, the median of the rounds'
                          ratios, at least ``SINGLE``
vector env                the 8-world vector env's world-steps/s, likewise, at least
                          ``VECTOR``
ceiling                   its MuJoCo stepping alone against the other's whole vector env (no
                          goal: the most any change outside MuJoCo's stepping could reach)
naive ratio, each ID      ``env.step`` over its naive physics, the median over rounds, at
                          most ``NAIVE``
warm first use            a new process's import, make, reset and step with the numba cache
                          warm, s of wall time, at most ``WARM_S``
========================  ==================================================================
"""

from __future__ import annotations

import statistics

#: the goals (issue 24's targets against ``26aa9ca``)
SINGLE = 1.0
VECTOR = 1.0
NAIVE = 1.25
WARM_S = 3.0


def figures(m: dict, ratios) -> dict:
    """One run's figures from ``speed_against.compare``'s result ``m``; ``ratios(ours, theirs,
    key, their_key=None, env_id=None)`` gives the rounds' ratios (``speed_against``'s)."""
    rev, runs = m["rev"], m["runs"]
    ours, theirs = runs["this"], runs[rev]
    ids = list(ours[0]["ids"])
    return {
        "end": m.get("end", ""),
        "host": tuple(m["raw_mj_step_us"]),
        "single": {i: statistics.median(ratios(ours, theirs, "blocks", env_id=i)) for i in ids},
        "naive": {i: statistics.median(r["ids"][i]["over_physics"] for r in ours) for i in ids},
        "vector": statistics.median(ratios(ours, theirs, "vector_blocks")),
        "ceiling": statistics.median(ratios(ours, theirs, "vector_physics_blocks",
                                            "vector_blocks")),
        "warm": m["first_use"]["this"][1],
    }


def _short(env_id: str) -> str:
    return env_id.split("/")[-1].removesuffix("-v0")


def summary_table(runs: list[dict]) -> str:
    """The runs' ``figures`` as a table: a row per run, then each figure's median and range
    over the runs and the number of runs at its goal."""
    ids = list(runs[0]["single"])
    names = " / ".join(_short(i) for i in ids)
    count = f"{len(runs)} run" + ("s" if len(runs) != 1 else "")
    lines = [f"The goals over {count} (single env and naive ratio per ID: {names}):",
             "",
             f"| run | host before / after (us) | single env (>= {SINGLE:.2f}x) | naive ratio "
             f"(<= {NAIVE:.2f}) | vector env (>= {VECTOR:.2f}x) | ceiling | warm first use "
             f"(<= {WARM_S:.0f} s) |",
             "|---|---|---|---|---|---|---|"]
    for k, r in enumerate(runs, 1):
        single = " / ".join(f"{r['single'][i]:.2f}" for i in ids)
        naive = " / ".join(f"{r['naive'][i]:.3f}" for i in ids)
        lines.append(f"| {k} {r['end']} | {r['host'][0]:.1f} / {r['host'][1]:.1f} | {single} | "
                     f"{naive} | {r['vector']:.2f} | {r['ceiling']:.2f} | {r['warm']:.2f} |")

    def spread(values, fmt):
        return (f"{format(statistics.median(values), fmt)} "
                f"({format(min(values), fmt)}-{format(max(values), fmt)})")

    single = [[r["single"][i] for r in runs] for i in ids]
    naive = [[r["naive"][i] for r in runs] for i in ids]
    vector, ceiling = [r["vector"] for r in runs], [r["ceiling"] for r in runs]
    warm = [r["warm"] for r in runs]
    lines.append("| median (range) | | " + " / ".join(spread(v, ".2f") for v in single)
                 + " | " + " / ".join(spread(v, ".3f") for v in naive)
                 + f" | {spread(vector, '.2f')} | {spread(ceiling, '.2f')} | "
                 f"{spread(warm, '.2f')} |")
    n = len(runs)
    lines.append("| runs at the goal | | "
                 + " / ".join(f"{sum(x >= SINGLE for x in v)} of {n}" for v in single)
                 + " | " + " / ".join(f"{sum(x <= NAIVE for x in v)} of {n}" for v in naive)
                 + f" | {sum(x >= VECTOR for x in vector)} of {n} | | "
                 f"{sum(x <= WARM_S for x in warm)} of {n} |")
    every = sum(all(r["naive"][i] <= NAIVE for i in ids) for r in runs)
    lines += ["", f"Every ID at the naive-ratio goal at once: {every} of {count}."]
    return "\n".join(lines)
