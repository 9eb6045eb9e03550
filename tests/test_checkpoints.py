"""A run folder's checkpoint names (``aecom_gym.deployment.checkpoints``) are the ones
Stable-Baselines3's ``CheckpointCallback`` writes, and only complete checkpoints count."""

from __future__ import annotations

from pathlib import Path

import pytest

from aecom_gym.deployment.checkpoints import (
    checkpoint_path,
    checkpoint_steps,
    complete_checkpoints,
    normalisation_of,
    replay_buffer_of,
)

sb3_callbacks = pytest.importorskip("stable_baselines3.common.callbacks")


def _sb3_names(folder: Path, steps: int) -> dict[str, Path]:
    """The files SB3 writes for a checkpoint at ``steps``, as train.py configures it."""
    callback = sb3_callbacks.CheckpointCallback(save_freq=1, save_path=str(folder),
                                                name_prefix="model")
    callback.num_timesteps = steps
    return {kind: Path(callback._checkpoint_path(prefix, ext)) for kind, prefix, ext in
            (("model", "", "zip"), ("stats", "vecnormalize_", "pkl"),
             ("buffer", "replay_buffer_", "pkl"))}


def test_names_are_the_ones_sb3_writes(tmp_path):
    sb3 = _sb3_names(tmp_path / "checkpoints", 150_000)
    assert checkpoint_path(tmp_path, 150_000) == sb3["model"]
    assert checkpoint_steps(sb3["model"]) == 150_000
    assert normalisation_of(sb3["model"], 150_000) == sb3["stats"]
    assert replay_buffer_of(sb3["model"], 150_000) == sb3["buffer"]


@pytest.mark.parametrize("path", ["runs/x/model.zip", "runs/x/other/model_50000_steps.zip",
                                  "runs/x/checkpoints/model_vecnormalize_50000_steps.pkl",
                                  "runs/x/checkpoints/model_5e4_steps.zip"])
def test_other_files_are_not_checkpoints(path):
    assert checkpoint_steps(Path(path)) is None


def test_only_checkpoints_with_their_statistics_are_complete(tmp_path):
    for steps, with_stats in ((100_000, True), (50_000, True), (150_000, False)):
        names = _sb3_names(tmp_path / "checkpoints", steps)
        names["model"].parent.mkdir(exist_ok=True)
        names["model"].write_bytes(b"")
        if with_stats:
            names["stats"].write_bytes(b"")
    (tmp_path / "checkpoints" / "notes.txt").write_text("not a checkpoint")
    found = complete_checkpoints(tmp_path)
    assert list(found) == [50_000, 100_000]  # the killed save at 150k has no statistics
    assert found[100_000] == (checkpoint_path(tmp_path, 100_000),
                              normalisation_of(checkpoint_path(tmp_path, 100_000), 100_000))
    assert complete_checkpoints(tmp_path / "no-such-run") == {}
