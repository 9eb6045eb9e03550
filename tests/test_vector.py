"""The native vector env: bit-identical to single envs, Gymnasium's checks, SB3 adapter."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import aecom_gym


def single_rollout(env_id, seed, actions, **kwargs):
    """Reference: a plain gym.make env, autoreset by hand with NEXT_STEP semantics."""
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    out, done = [], False
    for a in actions:
        if done:
            obs, _ = env.reset()
            r, term, trunc = 0.0, False, False
        else:
            obs, r, term, trunc, _ = env.step(a)
        done = term or trunc
        out.append((obs, r, term, trunc))
    return out


@pytest.mark.parametrize("env_id", ["AeCoM/hover-bend-v0", "AeCoM/aerial-grasp-v0"])
def test_vector_env_equals_single_envs_bit_for_bit_with_autoreset(env_id):
    n, steps, seed = 3, 60, 5
    kwargs = {"max_episode_steps": 25}  # several autoresets within the run
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    assert isinstance(venv.unwrapped, aecom_gym.vector.AecomVectorEnv)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, venv.single_action_space.shape[0])).astype(np.float32)
    obs, _ = venv.reset(seed=seed)
    got = []
    for t in range(steps):
        got.append(venv.step(actions[t]))
    for i in range(n):
        ref = single_rollout(env_id, seed + i, actions[:, i], max_episode_steps=25)
        for t, (o, r, term, trunc) in enumerate(ref):
            np.testing.assert_array_equal(got[t][0][i], o, err_msg=f"world {i} step {t}")
            assert got[t][1][i] == r and got[t][2][i] == term and got[t][3][i] == trunc
    assert sum(g[3].sum() for g in got) >= n  # the truncations (and autoresets) happened
    venv.close()


def test_same_step_autoreset_reports_final_obs():
    venv = aecom_gym.vector.AecomVectorEnv("AeCoM/hover-bend-v0", num_envs=2,
                                           max_episode_steps=5,
                                           autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=0)
    for _ in range(5):
        obs, r, term, trunc, info = venv.step(np.zeros((2, 4), np.float32))
    assert trunc.all() and "final_obs" in info and info["final_obs"].shape[0] == 2
    assert not np.array_equal(info["final_obs"][0], obs[0])


def test_gymnasium_vector_checks():
    from gymnasium.utils.env_checker import data_equivalence

    venv = gym.make_vec("AeCoM/circle-trace-v0", num_envs=2,
                        vectorization_mode="vector_entry_point")
    obs, info = venv.reset(seed=1)
    assert venv.observation_space.contains(obs)
    obs2, _ = venv.reset(seed=1)
    assert data_equivalence(obs, obs2)
    actions = venv.action_space.sample()
    obs, r, term, trunc, info = venv.step(actions)
    assert venv.observation_space.contains(obs)
    assert r.shape == term.shape == trunc.shape == (2,)
    assert info["tension"].shape == (2, 4) and info["_tension"].all()
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 4), np.float32))
    venv.close()


def test_sb3_adapter_trains_ppo():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from aecom_gym.sb3 import SB3VecEnv

    venv = SB3VecEnv("AeCoM/hover-bend-v0", num_envs=2, max_episode_steps=40)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps >= 256
    obs = venv.reset()
    assert obs.shape == (2, 46)
    venv.close()
