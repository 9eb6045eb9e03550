"""Behaviour cloning from a Minari dataset as the start of a PPO run (``train.py --bc``)."""

import json

import numpy as np
import pytest

pytest.importorskip("minari")
pytest.importorskip("stable_baselines3")

import train  # noqa: E402
from aecom_gym.baselines import imitation, record, training  # noqa: E402

HB = "AeCoM/hover-bend-v0"
DATASET = "aecom/hover-bend/smc-tension-v0"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """3 episodes of 60 steps of smc+tension on hover-bend, in a private Minari folder (set
    for the whole module: the tests below load it by ID)."""
    root = tmp_path_factory.mktemp("minari")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MINARI_DATASETS_PATH", str(root))
        record.record(HB, "smc+tension", 3, DATASET, seed=0, max_steps=60)
        yield imitation.demonstrations(DATASET, HB)


def test_discounted_returns_restart_at_each_episode():
    g = imitation.discounted_returns(np.array([1.0, 1.0, 2.0, 4.0]), np.array([2, 4]), 0.5)
    np.testing.assert_allclose(g, [1.5, 1.0, 4.0, 4.0])


def test_channel_weights_favour_every_channel_but_the_tendons():
    w = imitation.channel_weights(8, slice(3, 7))
    assert w.tolist() == [300.0] * 3 + [1.0] * 4 + [300.0]


def test_demonstrations_are_aligned_pairs_of_the_env(dataset):
    assert dataset["obs"].shape == (180, 46) and dataset["actions"].shape == (180, 4)
    assert dataset["episode_ends"].tolist() == [60, 120, 180]
    assert np.isfinite(dataset["obs"]).all() and np.isfinite(dataset["rewards"]).all()


def test_a_dataset_of_another_env_is_refused(dataset):
    with pytest.raises(ValueError, match="recorded on AeCoM/hover-bend-v0, not on "
                                         "AeCoM/circle-trace-v0"):
        imitation.demonstrations(DATASET, "AeCoM/circle-trace-v0")


def test_pretrain_fits_the_actor_and_critic_and_sets_the_normalisation(dataset):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(training.make_venv(HB, 1, 0, {}), gamma=0.98)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", gamma=0.98)
    obs, actions = dataset["obs"], dataset["actions"]

    def error():
        predicted, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        return float(np.mean((predicted - np.clip(actions, -1, 1)) ** 2))

    before = error()
    losses = imitation.pretrain(model, venv, dataset, epochs=60, tendon_slice=slice(0, 4))
    np.testing.assert_allclose(venv.obs_rms.mean, obs.mean(axis=0))
    assert losses["pairs"] == 180 and len(losses["actor_loss"]) == 60
    assert losses["actor_loss"][-1] < 0.25 * losses["actor_loss"][0]
    assert losses["critic_loss"][-1] < losses["critic_loss"][0]
    assert error() < 0.25 * before
    venv.close()


def test_train_py_bc_starts_a_run_from_the_clone(dataset, tmp_path):
    assert train.main(["--env", HB, "--bc", DATASET, "--bc-epochs", "3", "--timesteps", "512",
                       "--n-envs", "2", "--eval-freq", "512", "--eval-episodes", "1",
                       "--compare-episodes", "0", "--no-video", "--no-progress",
                       "--out", str(tmp_path)]) == 0
    config = json.loads((tmp_path / "hover-bend_ppo_s0" / "config.json").read_text())
    assert config["bc"]["dataset"] == DATASET and config["bc"]["epochs"] == 3
    assert config["status"] == "finished"


@pytest.mark.parametrize("argv, message", [
    (["--env", HB, "--bc", DATASET, "--algo", "sac"], "--bc fits PPO's actor-critic"),
    (["--resume", "runs/x", "--bc", DATASET], "--bc starts a new run"),
    (["--env", HB, "--bc", DATASET, "--bc-epochs", "0"], "--bc-epochs must be positive"),
])
def test_train_py_bc_option_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        train.parse_args(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err
