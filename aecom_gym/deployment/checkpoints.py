"""The checkpoint files of a ``train.py`` run folder, named as Stable-Baselines3's
``CheckpointCallback`` writes them with ``name_prefix="model"``:

======================================================  ====================================
file, under ``<run>/checkpoints/``                      holds
======================================================  ====================================
``model_<steps>_steps.zip``                             the model after ``<steps>`` env steps
``model_vecnormalize_<steps>_steps.pkl``                its observation (and reward) statistics
``model_replay_buffer_<steps>_steps.pkl``               an off-policy run's replay buffer
======================================================  ====================================

The one place these names are parsed: the deployment loader (a checkpoint as a policy), the
benchmark (a checkpoint as a point of the budget curve) and the resume of a killed run read them
through here.
"""

from __future__ import annotations

import re
from pathlib import Path

FOLDER = "checkpoints"
PREFIX = "model"
_MODEL = re.compile(rf"{PREFIX}_(\d+)_steps\.zip")


def checkpoint_steps(path: Path) -> int | None:
    """The env steps of the checkpoint model ``path`` (``.../checkpoints/model_<N>_steps.zip``),
    or None if it is not one."""
    path = Path(path)
    match = _MODEL.fullmatch(path.name)
    return int(match[1]) if match and path.parent.name == FOLDER else None


def checkpoint_path(run_dir: Path, steps: int) -> Path:
    """Where ``run_dir``'s checkpoint model at ``steps`` env steps is (it may not exist)."""
    return Path(run_dir) / FOLDER / f"{PREFIX}_{int(steps)}_steps.zip"


def normalisation_of(model: Path, steps: int) -> Path:
    """The normalisation statistics saved with the checkpoint model ``model``."""
    return Path(model).with_name(f"{PREFIX}_vecnormalize_{int(steps)}_steps.pkl")


def replay_buffer_of(model: Path, steps: int) -> Path:
    """The replay buffer saved with the checkpoint model ``model``."""
    return Path(model).with_name(f"{PREFIX}_replay_buffer_{int(steps)}_steps.pkl")


def complete_checkpoints(run_dir: Path) -> dict[int, tuple[Path, Path]]:
    """``{env steps: (model, normalisation)}`` of ``run_dir``'s checkpoints whose both files are
    there (a run killed while saving can leave a model without its statistics)."""
    out = {}
    for model in (Path(run_dir) / FOLDER).glob(f"{PREFIX}_*_steps.zip"):
        steps = checkpoint_steps(model)
        if steps is not None and normalisation_of(model, steps).is_file():
            out[steps] = (model, normalisation_of(model, steps))
    return dict(sorted(out.items()))
