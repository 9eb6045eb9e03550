"""Contracts of the four registered envs (Gymnasium and SB3 checkers, determinism, errors)."""

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aecom_gym
from aecom_gym.tasks.actions import ACTION_MODES

ENV_IDS = list(aecom_gym.ENV_IDS)


def rollout(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(np.concatenate([obs, [r, term], info["tension"], info["tip_pos_true"]]))
    return np.array(out[1:])


def test_ids_registered_and_make_without_import():
    for env_id in ENV_IDS:
        assert env_id in gym.registry
    env = gym.make("aecom_gym:AeCoM/hover-bend-v0")
    # no step-counting TimeLimit: the env ends the episode after its seconds, at any rate
    assert env.spec.max_episode_steps is None and env.unwrapped.max_episode_steps == 500
    assert not isinstance(env, gym.wrappers.TimeLimit)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_gymnasium_check_env(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    pytest.importorskip("stable_baselines3")  # absent from the RLlib venv
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_actions_bit_identical(env_id):
    a, b = gym.make(env_id), gym.make(env_id)
    actions = np.random.default_rng(1).uniform(-1, 1, (200, a.action_space.shape[0]))
    np.testing.assert_array_equal(rollout(a, actions, 7), rollout(b, actions, 7))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_different_seeds_different_initial_states(env_id):
    env = gym.make(env_id)
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=2)
    assert not np.array_equal(o1, o2)


@pytest.mark.parametrize("clone", [pickle.loads, copy.deepcopy])
def test_pickle_and_deepcopy_continue_bit_identically(clone):
    env = gym.make("AeCoM/aerial-grasp-v0").unwrapped
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
    twin = clone(pickle.dumps(env)) if clone is pickle.loads else clone(env)
    actions = rng.uniform(-1, 1, (50, env.action_space.shape[0]))
    for a in actions:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = twin.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_observations_and_info_are_fresh_arrays():
    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    o0, i0 = env.reset(seed=0)
    keep_o, keep_t = o0.copy(), i0["tension"].copy()
    o1, _, _, _, i1 = env.step(env.action_space.sample())
    o0[:] = 123.0
    i1["tension"][:] = -5.0
    np.testing.assert_array_equal(i0["tension"], keep_t)
    o2, _, _, _, i2 = env.step(env.action_space.sample())
    assert not np.shares_memory(o1, o2) and not np.shares_memory(i1["tension"], i2["tension"])
    assert np.all(i2["tension"] >= 0)
    assert not np.array_equal(keep_o, o0)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_sum_of_terms_and_layout_tiles(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    layout = env.unwrapped.obs_layout
    covered = np.zeros(obs.shape[0], dtype=int)
    for sl in layout.values():
        covered[sl] += 1
    assert np.all(covered == 1)
    assert max(sl.stop for sl in layout.values()) == obs.shape[0]
    for _ in range(30):
        obs, r, *_, info = env.step(env.action_space.sample())
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) >= 2
        assert r == pytest.approx(sum(terms), abs=1e-12)
        np.testing.assert_array_equal(obs[layout["previous_action"]],
                                      env.unwrapped.previous_action[0].astype(np.float32))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_random_episode_runs_full_length_finite(env_id):
    env = gym.make(env_id)
    env.reset(seed=11)
    steps, trunc, term = 0, False, False
    while not (term or trunc):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        steps += 1
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert not info["diverged"]
    assert trunc and not term
    assert steps == aecom_gym.ENV_IDS[env_id][1] == env.unwrapped.max_episode_steps
    from aecom_gym.model import mujoco_warnings

    assert mujoco_warnings(env.unwrapped.data) == {}


def test_forced_blow_up_reports_divergence_not_nan():
    env = gym.make("AeCoM/hover-bend-v0", tendon_stiffness=1e12, domain_randomization=False)
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MuJoCo's own warning text
        for _ in range(50):
            obs, r, term, trunc, info = env.step(np.ones(4, np.float32))
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            if info["diverged"]:
                break
    assert info["diverged"] and term and r == 0.0


def test_bad_kwargs_and_actions_raise_clear_errors():
    # Python's own wording (TorchRL and others catch exactly this TypeError), with the list
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'colour'.*allowed.*"
                                        r"action_mode.*target_period"):
        gym.make("AeCoM/hover-bend-v0", colour="red")
    with pytest.raises(ValueError, match=r"hold_time must be a finite number >= 0 s, got inf"):
        gym.make("AeCoM/aerial-grasp-v0", hold_time=float("inf"))
    with pytest.raises(ValueError, match=r"radius must be a finite number > 0 and <= 0.12"):
        gym.make("AeCoM/circle-trace-v0", radius="abc")
    with pytest.raises(ValueError, match=r"reset_position_noise must be a finite number >= 0"):
        gym.make("AeCoM/hover-bend-v0", reset_position_noise=-1.0)
    with pytest.raises(ValueError, match=r"hover_tolerance must be a finite number > 0"):
        gym.make("AeCoM/hover-bend-v0", hover_tolerance=0.0)
    with pytest.raises(ValueError, match="action_mode must be one of"):
        gym.make("AeCoM/hover-bend-v0", action_mode="joystick")
    with pytest.raises(ValueError, match="plane must be one of"):
        gym.make("AeCoM/circle-trace-v0", plane="diagonal")
    with pytest.raises(ValueError, match="tip_mass"):
        gym.make("AeCoM/varying-tip-load-v0", tip_mass=(0.05, 0.01))
    env = gym.make("AeCoM/hover-bend-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0, np.nan, 0, 0], np.float32))
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(5, np.float32))


def test_out_of_range_actions_are_clipped():
    a, b = gym.make("AeCoM/hover-bend-v0"), gym.make("AeCoM/hover-bend-v0")
    a.reset(seed=0)
    b.reset(seed=0)
    o1, *_ = a.step(np.full(4, 5.0, np.float32))
    o2, *_ = b.step(np.ones(4, np.float32))
    np.testing.assert_array_equal(o1, o2)


def test_timing_is_explicit():
    env = gym.make("AeCoM/hover-bend-v0", control_rate_hz=25.0).unwrapped
    assert env.timestep == pytest.approx(0.001)
    assert env.dt == pytest.approx(0.04)
    assert env.frame_skip == 40
    assert env.metadata["render_fps"] == 25
    with pytest.raises(ValueError, match="whole multiple"):
        gym.make("AeCoM/hover-bend-v0", control_rate_hz=300.0)


def test_flight_controller_holds_uav_while_arm_moves_randomly():
    env = gym.make("AeCoM/hover-bend-v0")  # arm mode: flight controller holds the set point
    env.reset(seed=5)
    err = []
    for _ in range(500):  # 10 s
        *_, term, trunc, info = env.step(env.action_space.sample())
        err.append(np.linalg.norm(info["uav_position"] - info["setpoint"]))
    assert np.sqrt(np.mean(np.square(err))) < 0.01  # the bound in HoverBendEnv's docstring


def test_rgb_array_frame_not_blank_and_target_moves():
    env = gym.make("AeCoM/circle-trace-v0", render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    frame0 = env.render()
    assert frame0.shape == (120, 160, 3) and frame0.dtype == np.uint8
    assert frame0.std() > 5.0
    for _ in range(25):  # half a second: the reference point moves 45 degrees round the circle
        env.step(np.zeros(4, np.float32))
    u = env.unwrapped
    target_before = u.target.copy()
    frame1 = env.render()
    u.target = target_before + np.array([0.0, 0.0, 0.05])
    frame2 = env.render()  # same physics state, only the drawn target moved
    assert np.abs(frame2.astype(int) - frame1.astype(int)).sum() > 0
    env.close()


def test_human_render_without_display_raises(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("AeCoM/hover-bend-v0", render_mode="human")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="needs a display"):
        env.step(np.zeros(4, np.float32))


def test_task_draws_come_from_their_own_generator():
    """The task's generator is spawned from the episode seed apart from the plant's: the same
    seed gives the same targets with sensor noise and randomisation on or off (and with any
    number of plant draws in between)."""
    def targets(**kwargs):
        env = gym.make("AeCoM/hover-bend-v0", target_period=0.5, **kwargs)
        _, info = env.reset(seed=11)
        seen = [(info["target_alpha"], info["target_beta"])]
        for _ in range(100):  # 2 s: a target at 0, 0.5, 1 and 1.5 s
            *_, info = env.step(np.zeros(4, np.float32))
            seen.append((info["target_alpha"], info["target_beta"]))
        return np.array(seen)

    noisy = targets()
    assert len(np.unique(noisy[:, 0])) == 4
    np.testing.assert_array_equal(noisy, targets(sensor_noise=False, domain_randomization=False))


def test_target_and_start_statistics_match_their_distributions():
    """First targets over 300 seeds: alpha = sqrt(U(0.05, 1)) (mean 0.694), beta ~ U(-pi, pi)
    (std pi / sqrt 3); start position noise U(-2, 2) cm (std 1.15 cm); within 4 standard
    errors."""
    env = gym.make("AeCoM/hover-bend-v0")
    a, b, x = [], [], []
    for seed in range(300):
        _, info = env.reset(seed=seed)
        a.append(info["target_alpha"])
        b.append(info["target_beta"])
        x.append(info["uav_position"][0])
    se = 4 / np.sqrt(300)
    mean_alpha = (2 / 3) * (1 - 0.05**1.5) / 0.95
    assert abs(np.mean(a) - mean_alpha) < se * 0.22
    assert abs(np.std(b) - np.pi / np.sqrt(3)) < se * 1.3 and abs(np.mean(b)) < se * 1.82
    assert abs(np.std(x) - 0.02 / np.sqrt(3)) < se * 0.008


def test_adjacent_columns_read_as_a_slice_and_others_as_an_index():
    from aecom_gym.envs.view import adjacent_columns

    table = np.arange(20.0).reshape(2, 10)
    for cols in ([3, 4, 5], [7], [1, 3], [5, 4]):
        got = adjacent_columns(cols)
        assert isinstance(got, slice) == (cols in ([3, 4, 5], [7]))
        np.testing.assert_array_equal(table[:, got], table[:, cols])
