"""The learned aerial grasp: ``GraspTeacher`` (a memoryless expert), ``GraspNet`` (the policy
network with the set point's skip connection) and ``baselines.dagger`` (their training)."""

import json

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym  # noqa: F401

torch = pytest.importorskip("torch")

from aecom_gym.baselines import dagger  # noqa: E402
from aecom_gym.baselines.grasp import GraspTeacher  # noqa: E402
from aecom_gym.baselines.grasp_net import STEP_SCALE, GraspNet  # noqa: E402

ID = "AeCoM/aerial-grasp-v0"


def visited(n: int = 40, seed: int = 0):
    """Observations of an episode under the teacher."""
    env = gym.make(ID)
    teacher = GraspTeacher(env)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, *_ = env.step(teacher(obs))
    return env, np.array(out)


def test_teacher_actions_are_a_function_of_the_observation_alone():
    env, obs = visited()
    teacher = GraspTeacher(env)
    first = [teacher.label(o) for o in obs]
    teacher._plant = None  # it must not read the plant (a network could not)
    again = [teacher.label(o) for o in obs[::-1]][::-1]  # another order, other history
    np.testing.assert_array_equal(first, again)
    # its set point is the previous command plus a step of at most speed x dt
    prev = env.unwrapped.obs_layout["previous_action"]
    step = np.array(first)[:, :3] * teacher.range - obs[:, prev][:, :3] * teacher.range
    assert np.linalg.norm(step, axis=1).max() <= teacher.speed * teacher.dt + 1e-9
    assert np.linalg.norm(step, axis=1).max() > 0.5 * teacher.speed * teacher.dt


def test_teacher_grasps_the_cube():
    env = gym.make(ID)
    teacher = GraspTeacher(env)
    obs, _ = env.reset(seed=0)
    for _ in range(750):
        obs, _, terminated, _, info = env.step(teacher(obs))
        if info["is_success"] or terminated:
            break
    assert info["is_success"]


def test_teacher_refuses_a_bad_step_gain():
    with pytest.raises(ValueError, match=r"step_gain must be in \(0, 1\]"):
        GraspTeacher(gym.make(ID), step_gain=2.0)


def test_net_adds_its_scaled_output_to_the_previous_command():
    env, obs = visited(10)
    prev = env.unwrapped.obs_layout["previous_action"]
    net = GraspNet(obs.shape[1], 8, list(range(prev.start, prev.start + 3)), (16,))
    x = torch.as_tensor(obs, dtype=torch.float32)
    with torch.no_grad():
        raw, out = net.raw(x), net(x)
        np.testing.assert_allclose(out[:, :3], x[:, prev.start:prev.start + 3]
                                   + STEP_SCALE * raw[:, :3], atol=1e-6)
        np.testing.assert_allclose(out[:, 3:], raw[:, 3:], atol=1e-6)
        # targets() inverts forward(): the raw outputs that give these actions
        np.testing.assert_allclose(net.targets(x, out), raw, atol=1e-4)


def test_the_ablation_without_the_skip_outputs_the_action_itself(tmp_path):
    env, obs = visited(5)
    prev = env.unwrapped.obs_layout["previous_action"]
    net = GraspNet(obs.shape[1], 8, list(range(prev.start, prev.start + 3)), (16,), skip=False)
    x = torch.as_tensor(obs, dtype=torch.float32)
    with torch.no_grad():
        np.testing.assert_array_equal(net(x), net.raw(x))
    net.save(tmp_path / "plain.pt")
    assert not GraspNet.load(tmp_path / "plain.pt").skip


def test_net_fits_save_and_load(tmp_path):
    env, obs = visited(60)
    teacher = GraspTeacher(env)
    labels = np.array([teacher.label(o) for o in obs])
    prev = env.unwrapped.obs_layout["previous_action"]
    net = GraspNet(obs.shape[1], 8, list(range(prev.start, prev.start + 3)), (32, 32))
    losses = net.fit(obs, labels, epochs=300, seed=0)
    assert losses[-1] < 0.3 * losses[0]
    net.save(tmp_path / "model.pt")
    back = GraspNet.load(tmp_path / "model.pt")
    for o in obs[:5]:
        np.testing.assert_array_equal(back.act(o), net.act(o))
        assert np.all(np.abs(back.act(o)) <= 1.0)


def test_dagger_flags_refuse_non_positive_settings(capsys):
    with pytest.raises(SystemExit):
        dagger.parse_args(["--lr", "0"])
    assert "--lr must be positive" in capsys.readouterr().err


def test_dagger_writes_a_run_and_resumes_it(tmp_path, capsys):
    args = ["--out", str(tmp_path), "--iterations", "1", "--teacher-episodes", "1",
            "--episodes", "1", "--epochs", "2", "--eval-episodes", "1",
            "--final-eval-episodes", "1", "--net", "16"]
    assert dagger.main(args) == 0
    run = tmp_path / "s0"
    config = json.loads((run / "config.json").read_text())
    assert [r["iteration"] for r in config["iterations"]] == [0, 1]
    # flags given override the shipped file; the rest are its values, recorded in the run
    assert config["args"]["epochs"] == "2" and config["args"]["net"] == "[16]"
    assert config["args"]["lr"] == str(dagger.HYPERPARAMS["lr"]) == "0.001"
    assert config["args"]["step_gain"] == "0.05"
    assert config["final_eval"]["episodes"] == 1 and (run / "model.pt").is_file()
    pairs = config["iterations"][-1]["pairs"]
    assert len(np.load(run / "dagger.npz")["obs"]) == pairs
    # the same command again: nothing left to do, the run is kept
    assert dagger.main(args) == 0
    again = json.loads((run / "config.json").read_text())
    assert again["iterations"] == config["iterations"] and len(again["commands"]) == 2
    # the benchmark reads the finished run as a learned policy of its own algorithm
    from aecom_gym.baselines.grasp_net import GraspNet
    from aecom_gym.baselines.seeds import find_runs
    from aecom_gym.deployment.policy import LearnedPolicy

    assert find_runs([tmp_path]) == ([run.resolve()], [])
    policy = LearnedPolicy(run)
    assert (policy.name, policy.algo, policy.env_id) == ("aerial-grasp_dagger_s0", "dagger",
                                                          dagger.ENV_ID)
    assert "timesteps" not in again and again["throughput"][0]["env_steps"] == pairs
    obs = np.random.default_rng(0).normal(size=(3, policy.observation_size)).astype(np.float32)
    net = GraspNet.load(run / "model.pt")
    np.testing.assert_allclose(policy.predict(obs)[0], np.stack([net.act(o) for o in obs]),
                               rtol=1e-6)
    assert policy.predict(obs[0])[0].shape == (policy.action_size,)
    (run / "model.zip").write_bytes(b"")  # two runs' models in one folder: which is meant?
    with pytest.raises(ValueError, match="one run per folder"):
        LearnedPolicy(run)
