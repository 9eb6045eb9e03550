"""The native vector env: bit-identical to single envs, Gymnasium's checks, SB3 adapter."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import aecom_gym
import aecom_gym.vector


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


def test_sb3_adapter_infos_equal_single_env_infos_with_terminal_observations():
    pytest.importorskip("stable_baselines3")
    from aecom_gym.sb3 import SB3VecEnv, _per_world

    n, steps, limit = 2, 12, 5
    venv = SB3VecEnv("AeCoM/hover-bend-v0", num_envs=n, max_episode_steps=limit)
    venv.seed(3)
    venv.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 4)).astype(np.float32)
    singles = [gym.make("AeCoM/hover-bend-v0", max_episode_steps=limit) for _ in range(n)]
    for i, env in enumerate(singles):
        env.reset(seed=3 + i)
    for a in actions:
        venv.step_async(a)
        obs, _, dones, infos = venv.step_wait()
        for i, env in enumerate(singles):
            ref_obs, _, term, trunc, ref_info = env.step(a[i])
            assert dones[i] == (term or trunc)
            assert set(infos[i]) - set(ref_info) <= {"terminal_observation", "TimeLimit.truncated"}
            for k, v in ref_info.items():
                np.testing.assert_array_equal(infos[i][k], v, err_msg=k)
                assert type(infos[i][k]) is type(v), k  # Python scalars, as the single env
            if dones[i]:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], ref_obs)
                assert infos[i]["TimeLimit.truncated"] == (trunc and not term)
                ref_obs, _ = env.reset()
            np.testing.assert_array_equal(obs[i], ref_obs)
    assert steps // limit >= 2  # both worlds ended episodes in the run
    venv.close()
    # a world missing from a key's mask gets no entry for it
    masked = _per_world({"x": np.array([1.0, 2.0]), "_x": np.array([False, True])}, 2)
    assert masked == [{}, {"x": 2.0}]


def crash_world_zero_actions(steps, n, dim, hover):
    """Rotors-mode actions: world 0 cuts its thrust at step 5 (it crashes, terminated, while
    the others fly on), so the worlds' episodes end at different steps."""
    rng = np.random.default_rng(1)
    a = (2 * hover - 1 + rng.normal(0, 0.01, (steps, n, dim))).astype(np.float32)
    a[:, :, 4:] = rng.uniform(-0.5, 0.5, (steps, n, dim - 4))
    a[5:, 0, :4] = -1.0
    return a


def test_vector_env_equals_single_envs_when_episodes_end_at_different_steps():
    env_id, n, steps, seed = "AeCoM/varying-tip-load-v0", 3, 70, 11
    kwargs = {"action_mode": "rotors", "max_episode_steps": 60}
    venv = aecom_gym.vector.AecomVectorEnv(env_id, num_envs=n, **kwargs)
    u = venv.env
    actions = crash_world_zero_actions(steps, n, venv.single_action_space.shape[0],
                                       u.robot.hover_thrust() / u.actions.max_thrust)
    venv.reset(seed=seed)
    got = [venv.step(actions[t]) for t in range(steps)]
    first_end = [next(t for t in range(steps) if got[t][2][i] or got[t][3][i])
                 for i in range(n)]
    assert first_end[0] < 40 and got[first_end[0]][2][0]  # world 0 crashed: terminated
    assert min(first_end[1:]) >= 59  # the others ran to the time limit
    for i in range(n):
        ref = single_rollout(env_id, seed + i, actions[:, i], **kwargs)
        for t, (o, r, term, trunc) in enumerate(ref):
            np.testing.assert_array_equal(got[t][0][i], o, err_msg=f"world {i} step {t}")
            assert (got[t][1][i], got[t][2][i], got[t][3][i]) == (r, term, trunc)
    venv.close()


def test_same_step_autoreset_equals_single_envs():
    env_id, n, steps, seed = "AeCoM/hover-bend-v0", 2, 30, 3
    venv = aecom_gym.vector.AecomVectorEnv(env_id, num_envs=n, max_episode_steps=12,
                                           autoreset_mode=AutoresetMode.SAME_STEP)
    actions = np.random.default_rng(2).uniform(-1, 1, (steps, n, 4)).astype(np.float32)
    venv.reset(seed=seed)
    got = [venv.step(actions[t]) for t in range(steps)]
    for i in range(n):
        env = gym.make(env_id, max_episode_steps=12)
        env.reset(seed=seed + i)
        for t in range(steps):
            o, r, term, trunc, _ = env.step(actions[t, i])
            obs, rew, vterm, vtrunc, info = got[t]
            assert (rew[i], vterm[i], vtrunc[i]) == (r, term, trunc)
            if term or trunc:  # the step's own observation moves to final_obs
                np.testing.assert_array_equal(info["final_obs"][i], o)
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o, err_msg=f"world {i} step {t}")


def test_per_world_work_is_one_batched_call_per_step(monkeypatch):
    """The flight controller and the estimators run once per tick for all worlds (N rows),
    not once per world."""
    from aecom_gym.control.flight import SlidingModeFlightController
    from aecom_gym.tasks.observation import ObservationBuilder

    calls = {"flight": [], "estimate": []}
    flight, estimate = SlidingModeFlightController.tick_filled, ObservationBuilder.estimate

    def counting_flight(self, dt):  # the plant fills the controller's inputs in place
        thrusts = flight(self, dt)
        calls["flight"].append(thrusts.shape)
        return thrusts

    def counting_estimate(self, readings):
        calls["estimate"].append(readings.uav_position.shape)
        return estimate(self, readings)

    monkeypatch.setattr(SlidingModeFlightController, "tick_filled", counting_flight)
    monkeypatch.setattr(ObservationBuilder, "estimate", counting_estimate)
    n = 4
    venv = aecom_gym.vector.AecomVectorEnv("AeCoM/circle-trace-v0", num_envs=n)
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.zeros((n, 4), np.float32))
    assert calls["flight"] == [(n, 4)] * 5 * venv.env.flight_ticks
    assert calls["estimate"] == [(n, 3)] * 6  # reset, then one per step
    venv.close()


def test_batched_building_blocks_do_not_depend_on_batch_size():
    """Each world's estimate and thrusts are the same bits whether computed alone or with
    others (what makes the vector env equal single envs)."""
    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    rng = np.random.default_rng(5)
    n = 7
    q = rng.normal(size=(n, 4))
    readings = aecom_gym.tasks.observation.Readings(
        uav_position=rng.normal(size=(n, 3)), uav_velocity=rng.normal(size=(n, 3)),
        uav_quat=q / np.linalg.norm(q, axis=1, keepdims=True),
        uav_rates=rng.normal(size=(n, 3)), servo_angles=rng.normal(0, 0.3, (n, 4)),
        tensions=rng.uniform(0, 10, (n, 4)), imu_quat=np.roll(q, 1, axis=1),
        imu_gyro=rng.normal(size=(n, 3)), imu_accel=rng.normal(size=(n, 3)))
    together = env.observer.estimate(readings)
    for i in range(n):
        alone = env.observer.estimate(aecom_gym.tasks.observation.Readings(
            **{k: v[i:i + 1] for k, v in vars(readings).items()}))
        for k, v in vars(together).items():
            np.testing.assert_array_equal(v[i:i + 1], getattr(alone, k), err_msg=k)

    from aecom_gym.control.flight import FlightParams, SlidingModeFlightController

    fc = SlidingModeFlightController(FlightParams.from_model(env.model))
    fc.reset(np.full(n, fc.initial_mass))
    args = (rng.normal(0, 0.1, (n, 3)) + [0, 0, 1], rng.normal(0, 0.5, (n, 3)),
            readings.uav_quat, rng.normal(0, 2, (n, 3)), np.tile([0.0, 0.0, 1.0], (n, 1)),
            rng.normal(0, 0.5, (n, 3)))
    thrusts = fc(*args, dt=0.02)
    for i in range(n):
        one = SlidingModeFlightController(FlightParams.from_model(env.model))
        one.reset(np.full(1, one.initial_mass))
        np.testing.assert_array_equal(one(*(x[i:i + 1] for x in args), dt=0.02), thrusts[i:i + 1])


def test_multi_world_env_refuses_the_one_world_api_and_bad_counts():
    env = aecom_gym.envs.HoverBendEnv(num_worlds=2)
    with pytest.raises(RuntimeError, match="AecomVectorEnv"):
        env.reset(seed=0)
    with pytest.raises(ValueError, match="num_worlds"):
        aecom_gym.envs.HoverBendEnv(num_worlds=0)
    with pytest.raises(ValueError, match="num_envs"):
        aecom_gym.vector.AecomVectorEnv("AeCoM/hover-bend-v0", num_envs=0)
    venv = aecom_gym.vector.AecomVectorEnv("AeCoM/hover-bend-v0", num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="world 1 must be finite"):
        venv.step(np.array([[0, 0, 0, 0], [0, np.nan, 0, 0]], np.float32))


def test_a_diverging_world_ends_alone_and_the_others_step_on():
    """The worlds share the batch's MjData on each thread: a world that blows up is reported
    diverged (a MuJoCo warning of its own, a finite observation, reward 0), and the others'
    steps are those of a vector env where nothing blew up."""
    n, steps = 3, 6
    zero = np.zeros((n, 4), np.float32)
    venvs = [aecom_gym.vector.AecomVectorEnv("AeCoM/hover-bend-v0", num_envs=n) for _ in "ab"]
    for v in venvs:
        v.reset(seed=4)
    venvs[0].env.plant.physics.qvel[1] = 1e9  # world 1 of the first env only
    with pytest.warns(RuntimeWarning, match="unstable"):
        obs, rew, term, _, info = venvs[0].step(zero)
    assert info["diverged"].tolist() == [False, True, False] and term.tolist() == [0, 1, 0]
    assert np.isfinite(obs).all() and rew[1] == 0.0
    assert venvs[0].env.plant.physics.warnings.sum(axis=1).tolist() == [0, 1, 0]
    ref_obs, ref_rew, *_ = venvs[1].step(zero)
    for _ in range(steps):
        np.testing.assert_array_equal(obs[[0, 2]], ref_obs[[0, 2]])
        np.testing.assert_array_equal(rew[[0, 2]], ref_rew[[0, 2]])
        obs, rew, *_ = venvs[0].step(zero)  # world 1 resets (NEXT_STEP), the others step
        ref_obs, ref_rew, *_ = venvs[1].step(zero)


def test_rgb_array_renders_world_0_as_it_is_now():
    """The vector env draws world 0 from its current state (the batch's shared MjData holds
    some world's derived fields, so ``sync`` recomputes them): its frame is a single env's of
    the same seed and actions but for the last substep's motion, not the pose at the reset."""
    actions = np.random.default_rng(0).uniform(-1, 1, (25, 4)).astype(np.float32)
    size = {"render_mode": "rgb_array", "render_size": (60, 80)}
    venv = aecom_gym.vector.AecomVectorEnv("AeCoM/hover-bend-v0", num_envs=2, **size)
    env = gym.make("AeCoM/hover-bend-v0", **size)
    at_reset = gym.make("AeCoM/hover-bend-v0", **size)
    for e in (venv, env, at_reset):
        e.reset(seed=0)
    reset_frame = at_reset.render()
    for a in actions:
        venv.step(np.stack([a, a]))
        env.step(a)
    ours, theirs = venv.render(), env.render()  # each env's first frame: no kept look-at point
    assert ours.shape == (60, 80, 3) and ours.std() > 5.0
    assert (ours != theirs).mean() < 0.05  # 1 ms apart
    assert (ours != reset_frame).mean() > 0.08  # the arm has moved since the reset
    for e in (venv, env, at_reset):  # their renderers' GL contexts
        e.close()
