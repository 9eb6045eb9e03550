"""``python -m baselines.record``: a baseline's rollouts as a Minari dataset, with every info, the
actions as stepped, complete metadata and an env that replays them; bad input is refused."""

import contextlib
import io
import json
import re

import numpy as np
import pytest

minari = pytest.importorskip("minari")
pytest.importorskip("jax")  # DataCollector's episode buffers (minari[create])
pytest.importorskip("h5py")  # Minari's default storage (minari[hdf5])

from baselines import record  # noqa: E402 (the alias is the aecom_gym module itself)

ENV = "AeCoM/hover-bend-v0"
CONTROLLER = "smc+tension"
DATASET = "aecom/hover-bend/smc-tension-test-v0"
STEPS = 40
ARGV = ["--env", ENV, "--controller", CONTROLLER, "--episodes", "2", "--dataset-id", DATASET,
        "--max-steps", str(STEPS), "--author", "A. Tester", "--author-email", "a@example.invalid"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two 40-step episodes recorded through the CLI; the controller's returned actions kept."""
    returned = []
    real = record.make_baseline

    def spying(env, name):
        policy = real(env, name)
        predict = policy.predict

        def spy(obs, **kw):
            action, state = predict(obs, **kw)
            returned.append(np.array(action, copy=True))
            return action, state

        policy.predict = spy
        return policy

    out, root = io.StringIO(), tmp_path_factory.mktemp("minari")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MINARI_DATASETS_PATH", str(root))
        mp.setattr(record, "make_baseline", spying)
        with contextlib.redirect_stdout(out):
            assert record.main(ARGV) == 0
        dataset = minari.load_dataset(DATASET)
        yield dataset, returned, out.getvalue(), root


def test_episodes_hold_observations_actions_and_every_info(recorded):
    dataset, _, summary, _ = recorded
    assert dataset.total_episodes == 2 and dataset.total_steps == 2 * STEPS
    obs_shape, act_shape = dataset.observation_space.shape, dataset.action_space.shape
    returns = []
    for episode in dataset.iterate_episodes():
        n = len(episode.rewards)
        assert n == STEPS
        assert episode.observations.shape == (n + 1, *obs_shape)
        assert episode.actions.shape == (n, *act_shape) and act_shape == (4,)
        assert np.isfinite(episode.observations).all() and np.isfinite(episode.actions).all()
        assert not episode.terminations.any()
        assert episode.truncations[-1] and not episode.truncations[:-1].any()  # the TimeLimit
        terms = [k for k in episode.infos if k.startswith("reward_")]
        assert len(terms) >= 4
        total = sum(episode.infos[k][1:] for k in terms)  # index 0 is the reset info
        np.testing.assert_allclose(total, episode.rewards, rtol=1e-12, atol=1e-12)
        assert episode.infos["tension"].shape == (n + 1, 4)
        assert (episode.infos["tension"][1:] > 0).any()  # tendons under tension, not zeros
        assert "tip_orientation_error_deg" in episode.infos  # the task metric
        returns.append(float(np.sum(episode.rewards)))
    seeds = [m["seed"] for m in dataset.storage.get_episode_metadata(range(2))]
    assert seeds == [1000, 1001]  # the benchmark's seeds
    assert f"2 episodes, {2 * STEPS} steps, mean return {np.mean(returns):.2f}" in summary
    assert f"stored {DATASET} at " in summary


def test_recorded_actions_are_the_ones_the_controller_returned(recorded):
    dataset, returned, _, _ = recorded
    actions = np.concatenate([ep.actions for ep in dataset.iterate_episodes()])
    assert len(returned) == len(actions)
    np.testing.assert_array_equal(actions, np.stack(returned))
    assert actions.dtype == returned[0].dtype
    assert not np.all(actions == actions[0])  # the controller moves the tendons


def test_metadata_is_complete(recorded):
    dataset, *_ = recorded
    meta = dataset.storage.metadata
    assert meta["author"] == {"A. Tester"} and meta["author_email"] == {"a@example.invalid"}
    assert meta["algorithm_name"].startswith("smc+tension: the paper's sliding-mode UAV control")
    assert "tension" in meta["algorithm_name"].split(":", 1)[1]
    assert "aecom_gym/baselines/record.py" in meta["code_permalink"]
    spec = json.loads(meta["env_spec"])
    assert spec["id"] == ENV and spec["max_episode_steps"] == STEPS
    assert dataset.env_spec.id == ENV
    eval_spec = json.loads(meta["eval_env_spec"])
    assert eval_spec["id"] == ENV and eval_spec["max_episode_steps"] is None  # plain gym.make
    for text in (ENV, CONTROLLER, "2 episode", "seeds 1000..1001", f"{STEPS} steps"):
        assert text in meta["description"], text
    assert any(r.startswith("mujoco==") for r in meta["requirements"])


def test_recovered_env_replays_the_episodes_bit_for_bit(recorded):
    dataset, *_ = recorded
    env = dataset.recover_environment()
    assert env.spec.id == ENV and env.spec.max_episode_steps == STEPS
    assert env.spec.kwargs == dataset.env_spec.kwargs
    for seed, episode in zip([1000, 1001], dataset.iterate_episodes(), strict=True):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, episode.observations[0])
        for t, action in enumerate(episode.actions):
            obs, reward, terminated, truncated, _ = env.step(action)
            np.testing.assert_array_equal(obs, episode.observations[t + 1])
            assert reward == episode.rewards[t]
            assert truncated == episode.truncations[t] and terminated == episode.terminations[t]
    env.close()


@pytest.mark.parametrize(("change", "message"), [
    ({"--env": "AeCoM/nope-v0"}, "unknown env 'AeCoM/nope-v0'; allowed: AeCoM/hover-bend-v0"),
    ({"--controller": "grasp-fsm"}, "unknown controller 'grasp-fsm' for AeCoM/hover-bend-v0; "
                                    "allowed: smc+excite, smc+pcc-open-loop, smc+tension"),
    ({"--episodes": "0"}, "episodes must be positive"),
    ({"--episodes": "-3"}, "episodes must be positive"),
    ({"--max-steps": "0"}, "max steps must be positive"),
    ({"--dataset-id": "aecom/hover-bend/smc+tension-v0"}, "malformed dataset id"),
    ({"--dataset-id": "aecom/hover-bend/smc-tension"}, "malformed dataset id"),
    ({}, f"dataset {DATASET} exists"),  # the recorded one, without --overwrite
])
def test_bad_input_is_a_usage_error(recorded, change, message, capsys, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(recorded[3]))
    argv = list(ARGV)
    for flag, value in change.items():
        argv[argv.index(flag) + 1] = value
    with pytest.raises(SystemExit) as exit_info:
        record.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err, err
    if "--controller" in change:
        assert "smc+tension+imu" in err  # every allowed name is listed


def test_overwrite_replaces_an_existing_dataset(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    argv = ["--env", ENV, "--controller", "smc+pcc-open-loop", "--episodes", "2",
            "--max-steps", "5"]  # the default dataset id
    assert record.main(argv) == 0
    assert "stored aecom/hover-bend/smc-pcc-open-loop-v0" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        record.main(argv)
    assert "exists" in capsys.readouterr().err
    assert record.main([*argv[:5], "1", "--max-steps", "3", "--seed", "7", "--overwrite"]) == 0
    dataset = minari.load_dataset("aecom/hover-bend/smc-pcc-open-loop-v0")
    assert dataset.total_episodes == 1 and dataset.total_steps == 3
    assert [m["seed"] for m in dataset.storage.get_episode_metadata([0])] == [7]
    assert dataset.storage.metadata["algorithm_name"].startswith("smc+pcc-open-loop: ")


def test_library_function_refuses_bad_input(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    with pytest.raises(ValueError, match=re.escape("allowed: smc+excite")):
        record.record(ENV, "random", 1, "aecom/hover-bend/random-v0")
    with pytest.raises(ValueError, match="episodes must be positive"):
        record.record(ENV, CONTROLLER, 0, "aecom/hover-bend/x-v0")
    assert not (tmp_path / "aecom").exists()  # nothing was written
