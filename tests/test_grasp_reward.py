"""aerial-grasp's staged reward (``reward="staged"``): its terms, their geometry, and that it
ranks the grasping state machine far above random actions with the success rule unchanged."""

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym  # noqa: F401
from aecom_gym.baselines import make_baseline
from aecom_gym.tasks.aerial_grasp import (
    STAGED_APPROACH_Z,
    STAGED_GRASP_Z,
    staged_reward,
)

CUBE = np.array([[0.1, -0.05, 0.515]])


def terms_at(grasp, opening=1.0, grasped=False, lifted=0.0):
    return {k: float(v[0]) for k, v in staged_reward(
        np.asarray(grasp, float).reshape(1, 3), CUBE, np.array([opening]),
        np.array([grasped]), np.array([lifted])).items()}


def test_at_the_grasp_pose_align_rewards_open_fingers_and_close_closed_ones():
    at = CUBE[0] + [0, 0, STAGED_GRASP_Z]
    open_, closed = terms_at(at), terms_at(at, opening=0.0)
    assert open_["reach"] == pytest.approx(1.0) and open_["align"] == pytest.approx(1.0)
    assert open_["close"] == pytest.approx(0.0)
    assert closed["close"] == pytest.approx(1.0) and closed["align"] == pytest.approx(0.0)


def test_the_goal_sits_above_the_cube_until_the_grasp_point_is_over_it():
    beside = CUBE[0] + [0.05, 0, STAGED_GRASP_Z]  # at grasp height but 5 cm to the side
    above = CUBE[0] + [0.05, 0, STAGED_GRASP_Z + STAGED_APPROACH_Z]
    assert terms_at(above)["reach"] > terms_at(beside)["reach"] + 0.1
    # closing the fingers away from the cube earns nothing of align or close
    far = terms_at(CUBE[0] + [0.1, 0.1, 0.2], opening=0.0)
    assert far["close"] < 1e-6 and far["align"] == 0.0


def test_grasp_and_lift_only_while_grasped():
    at = CUBE[0] + [0, 0, STAGED_GRASP_Z]
    assert terms_at(at, grasped=False, lifted=1.0)["lift"] == 0.0
    held = terms_at(at, opening=0.4, grasped=True, lifted=0.5)
    assert held["grasp"] == 2.0 and held["lift"] == pytest.approx(1.0)
    # reach is a gradient from anywhere in the +-0.5 m set-point range
    assert 0.0 < terms_at(CUBE[0] + [0.5, 0.5, 0.5])["reach"] < 0.05


def test_bad_reward_kind_is_named_at_construction():
    with pytest.raises(ValueError, match=r"reward must be one of \('dense', 'staged'\)"):
        gym.make("AeCoM/aerial-grasp-v0", reward="sparse")


def test_staged_env_sums_its_terms_and_ranks_the_state_machine_above_random():
    env = gym.make("AeCoM/aerial-grasp-v0", reward="staged")
    fsm = make_baseline(env, "grasp-fsm")
    returns = {}
    for name in ("grasp-fsm", "random"):
        obs, info = env.reset(seed=1000)
        assert {"reward_align", "reward_close"} <= set(info)
        fsm.reset()
        env.action_space.seed(0)
        done, total = False, 0.0
        while not done:
            a = fsm.predict(obs)[0] if name == "grasp-fsm" else env.action_space.sample()
            obs, r, terminated, truncated, info = env.step(a)
            assert r == pytest.approx(sum(v for k, v in info.items()
                                          if k.startswith("reward_")), abs=1e-12)
            total += r
            done = terminated or truncated
        returns[name] = (total, bool(info["is_success"]))
    assert returns["grasp-fsm"][1] and not returns["random"][1]
    assert returns["grasp-fsm"][0] > 10 * max(returns["random"][0], 100.0)
    env.close()


def test_info_reports_the_grasp_and_the_object_height_from_the_physics():
    from aecom_gym.tasks.aerial_grasp import OBJECT_HALF, TABLE_HEIGHT

    env = gym.make("AeCoM/aerial-grasp-v0")
    u = env.unwrapped
    fsm = make_baseline(env, "grasp-fsm")
    obs, _ = env.reset(seed=1000)
    fsm.reset()
    sensors = [u.model.sensor(f"finger_{side}_on_object").adr[0] for side in ("left", "right")]
    seen_grasp, top = False, -1.0
    for _ in range(600):
        obs, _, terminated, truncated, info = env.step(fsm.predict(obs)[0])
        both = bool((u.data.sensordata[sensors] > 0).all())
        assert isinstance(info["grasped"], bool) and info["grasped"] == both
        height = u.data.xpos[u.model.body("object").id, 2] - TABLE_HEIGHT - OBJECT_HALF
        assert info["object_height"] == height
        seen_grasp, top = seen_grasp or both, max(top, info["object_height"])
        if terminated or truncated:
            break
    assert seen_grasp and top > 0.05  # the state machine grasps and lifts the cube
    env.close()
