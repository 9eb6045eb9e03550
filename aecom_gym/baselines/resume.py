"""Where a run resumes: its last save, or a newer checkpoint if it was killed.

A run saves ``model.zip`` and ``vecnormalize.pkl`` when it starts and when it stops, finished
or interrupted (Ctrl-C, SIGTERM). A run killed outright (SIGKILL, the machine taken away, a
lost Ray worker) stops without that save: its ``model.zip`` is the one from the start of its
last session, while its checkpoints (``aecom_gym.deployment.checkpoints``, every
``checkpoint_freq`` env steps) and its evaluations (``eval.csv``, ``evaluations.npz``) went on.

``latest_save`` picks the newest of the save and the checkpoints; ``drop_evaluations_after``
removes the evaluations past it, which the resumed run makes again, so that the learning
curve has each evaluation once and every one of them belongs to the resumed trajectory;
``killed_session`` gives the killed session's steps and wall time up to the checkpoint, for
the run's training time. An off-policy run (SAC, TD3) saves its replay buffer with the model
and with each checkpoint, and resumes with the one saved beside what it loads.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from aecom_gym.deployment.checkpoints import complete_checkpoints


def latest_save(run_dir: Path, saved_steps: int) -> tuple[Path, Path, int]:
    """``(model, normalisation, env steps)`` to resume ``run_dir`` from: its ``model.zip`` (at
    ``saved_steps``, ``config.json``'s ``num_timesteps``), or the checkpoint with the most
    steps if that is more and its normalisation file is there too."""
    best = (run_dir / "model.zip", run_dir / "vecnormalize.pkl", int(saved_steps))
    for steps, (model, norm) in complete_checkpoints(run_dir).items():
        if steps > best[2]:
            best = (model, norm, steps)
    return best


def drop_evaluations_after(run_dir: Path, steps: int) -> int:
    """Remove the evaluations after ``steps`` env steps from ``eval.csv`` and
    ``evaluations.npz`` (each rewritten under a temporary name, then renamed); returns how many
    were removed."""
    dropped = 0
    path = run_dir / "eval.csv"
    if path.is_file():
        with path.open() as f:
            reader = csv.DictReader(f)
            fields, rows = reader.fieldnames, list(reader)
        kept = [r for r in rows if float(r["timesteps"]) <= steps]
        dropped = len(rows) - len(kept)
        tmp = path.with_suffix(".tmp.csv")
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(kept)
        tmp.replace(path)
    path = run_dir / "evaluations.npz"
    if path.is_file():
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
        keep = arrays["timesteps"] <= steps
        dropped = max(dropped, int((~keep).sum()))
        tmp = path.with_name("evaluations.tmp.npz")
        np.savez(tmp, **{k: v[keep] if len(v) == len(keep) else v for k, v in arrays.items()})
        tmp.replace(path)
    return dropped


def killed_session(run_dir: Path, started_at: int, steps: int) -> dict | None:
    """The throughput entry (``config.json``'s ``throughput``) of a killed session that began at
    ``started_at`` env steps and is resumed from its checkpoint at ``steps``: its env steps and
    the wall time of its last evaluation up to the checkpoint (``eval.csv``'s ``wall_s``
    counts from the session's start), or None if it made no evaluation there."""
    rows = []
    if (run_dir / "eval.csv").is_file():
        with (run_dir / "eval.csv").open() as f:
            rows = [r for r in csv.DictReader(f) if started_at < float(r["timesteps"]) <= steps]
    if not rows or steps <= started_at:
        return None
    wall = float(rows[-1]["wall_s"])
    return {"env_steps": int(steps - started_at), "wall_s": round(wall, 1),
            "env_steps_per_s": round((steps - started_at) / wall, 1) if wall > 0 else None,
            "killed": True}
