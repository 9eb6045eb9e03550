"""aerial-grasp observes what the robot measures (issue 26, item 7): the object by motion
capture (one control step old, 1 mm of white noise; exact with ``sensor_noise=False``) and
the fingers as commanded, not as they are."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym  # noqa: F401
from aecom_gym.tasks.aerial_grasp import AerialGraspTask
from aecom_gym.tasks.base import TaskContext

CLOSE = -1.0


def step_closing(env, steps: int):
    """Steps with the set point and tendons at zero and the gripper commanded closed."""
    a = np.zeros(env.action_space.shape)
    a[-1] = CLOSE
    for _ in range(steps):
        obs, *_ = env.step(a)
    return obs


def test_exact_sensors_observe_the_exact_object_and_the_commanded_fingers():
    env = gym.make("AeCoM/aerial-grasp-v0", sensor_noise=False, domain_randomization=False)
    u = env.unwrapped
    env.reset(seed=1)
    obs = step_closing(env, 1)
    layout, st = u.obs_layout, u.task.state
    # no latency, no noise: the link holds this step's exact position
    assert st.object_samples.shape[1] == 1
    assert np.array_equal(st.object_samples[0, 0], u.object_position())
    assert not st.object_noise.any()
    height = u.object_position()[2] - 0.5 - 0.015
    assert obs[layout["object_height"]][0] == pytest.approx(height, abs=1e-6)
    # the fingers were commanded shut one step ago and are still closing: the observation
    # reports the command (0 m), not the fingers' true opening
    true_opening = float(u.physics.qpos[0, u.scene.finger_qpos])
    assert obs[layout["gripper"]][0] == pytest.approx(u.actions.gripper_range[0], abs=1e-9)
    assert true_opening > u.actions.gripper_range[0] + 1e-3


def test_default_sensors_see_the_object_noisy_and_one_step_late():
    env = gym.make("AeCoM/aerial-grasp-v0")
    u = env.unwrapped
    assert u.task.object_noise_std == pytest.approx(0.001)  # SensorNoise.uav_position_std
    assert u.task.object_latency_steps == 1  # SensorNoise.mocap_latency_steps at 50 Hz
    obs, _ = env.reset(seed=2)
    layout, st = u.obs_layout, u.task.state
    a = np.zeros(env.action_space.shape)
    errors, previous = [], u.object_position().copy()
    for _ in range(300):
        obs, *_ = env.step(a)
        # the observation's sample is the last step's position; the link holds this one's
        assert np.array_equal(st.object_samples[0, 0], previous)
        assert np.array_equal(st.object_samples[0, 1], u.object_position())
        seen = st.object_samples[0, 0] + st.object_noise[0] * u.task.object_noise_std
        height = obs[layout["object_height"]][0]
        assert height == pytest.approx(seen[2] - 0.515, abs=1e-6)
        errors.append(seen - previous)
        previous = u.object_position().copy()
    assert np.std(errors) == pytest.approx(0.001, rel=0.15)


def test_the_motion_capture_link_delays_and_adds_the_drawn_noise():
    task = AerialGraspTask()
    task.use_motion_capture(0.001, 1)
    task.bind(TaskContext(dt=0.02, arm_length=0.3, T_U_Sb=np.eye(4), num_worlds=2))
    rngs = [np.random.default_rng(0), np.random.default_rng(1)]
    for w in range(2):
        task.reset(w, np.zeros(3), rngs[w])
    start = task.state.object_samples[:, -1].copy()
    path = [start + [0.0, 0.0, 0.01 * k] for k in range(1, 400)]
    seen = []
    for p in path:
        task.update(np.zeros(2), rngs)
        seen.append(_measured_object(task, p))
    seen = np.array(seen)
    truth = np.array(path)
    # one step late: the k-th reading is the (k-1)-th position plus the noise
    err = seen[1:] - truth[:-1]
    assert np.allclose(seen[0], start, atol=0.006)
    assert np.std(err) == pytest.approx(0.001, rel=0.1)
    assert abs(np.mean(err)) < 2e-4
    # without latency and noise the reading is the position itself
    exact = AerialGraspTask()
    exact.bind(TaskContext(dt=0.02, arm_length=0.3, T_U_Sb=np.eye(4), num_worlds=2))
    for w in range(2):
        exact.reset(w, np.zeros(3), rngs[w])
    before = rngs[0].bit_generator.state
    exact.update(np.zeros(2), rngs)
    assert rngs[0].bit_generator.state == before  # no noise: no draw
    assert np.array_equal(_measured_object(exact, path[5]), path[5])


def _measured_object(task: AerialGraspTask, position: np.ndarray) -> np.ndarray:
    """(N, 3) m, the object as ``task``'s observation sees it (its object error with the tip
    estimate at the origin) while it truly is at ``position`` (N, 3)."""
    n = len(position)
    view = SimpleNamespace(object_position=position, finger_command=np.zeros(n),
                           estimate=SimpleNamespace(tip_world_imu_pcc=np.zeros((n, 3))))
    return task.observation(view)[:, :3]


def test_bad_motion_capture_settings_are_refused():
    task = AerialGraspTask()
    with pytest.raises(ValueError, match="object_noise_std"):
        task.use_motion_capture(-1e-3, 1)
    with pytest.raises(ValueError, match="whole number of control steps"):
        task.use_motion_capture(1e-3, 0.5)
