"""The task package both plants read: one registry, one episode core, sim-only settings as a
set of fields."""

from __future__ import annotations

import dataclasses
import inspect

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym
from aecom_gym.envs.base import AecomEnv
from aecom_gym.envs.config import SimConfig
from aecom_gym.tasks import TASKS, task_spec
from aecom_gym.tasks.episode import EpisodeCore, EpisodeState
from aecom_gym.tasks.rewards import SharedTerms


def test_every_registered_id_comes_from_the_task_registry():
    assert set(aecom_gym.ENV_IDS) == set(TASKS)
    for env_id, spec in TASKS.items():
        gym_spec = gym.spec(env_id)
        assert gym_spec.entry_point == spec.sim_env
        assert gym_spec.kwargs == {"episode_seconds": spec.episode_seconds}
        env = gym.make(env_id).unwrapped
        assert type(env.task) is spec.task
        assert env.max_episode_steps == round(spec.episode_seconds / env.dt)
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
        assert type(venv.unwrapped.env.task) is spec.task
        venv.close()
    with pytest.raises(KeyError, match="registered"):
        task_spec("AeCoM/nothing-v0")


def test_sim_only_settings_are_the_fields_of_sim_config():
    """``SimConfig`` lists exactly the sim env's kwargs that are neither the interface's, the
    task's nor the shared reward weights; the env keeps them as given."""
    params = set(inspect.signature(AecomEnv.__init__).parameters) - {"self", "task", "unknown"}
    weights = {f.name for f in dataclasses.fields(SharedTerms)}
    interface = {"action_mode", "control_rate_hz"}
    assert {f.name for f in dataclasses.fields(SimConfig)} == params - weights - interface
    env = gym.make("AeCoM/hover-bend-v0", tip_mass=0.02, hole_friction=0.0).unwrapped
    assert env.config.tip_mass == 0.02 and env.config.hole_friction == 0.0
    assert env.config.episode_seconds == 10.0


def test_both_plants_run_the_one_episode_core():
    """The sim env and the hardware env hold an ``EpisodeCore``; the sim's has ground truth
    (the task's reward terms), the robot's does not."""
    from aecom_gym.hardware.env import HardwareAecomEnv

    env = gym.make("AeCoM/aerial-grasp-v0").unwrapped
    assert isinstance(env.episode, EpisodeCore) and env.episode.truth
    assert isinstance(env.episode.state, EpisodeState)
    source = inspect.getsource(HardwareAecomEnv)
    assert "EpisodeCore(" in source and "truth=False" in source


def test_the_core_without_truth_reports_the_task_terms_as_zero():
    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    env.reset(seed=0)
    core = env.episode
    blind = EpisodeCore(env.task, _interface(env), env.shared_terms,
                        env.robot.params.slack_threshold, env.dt, 1, truth=False)
    blind.state.restore(np.array([0]), core.state.save(np.array([0])))
    view = env._view(env.observer.estimate(env._read_sensors()))
    seen, blind_terms = core.reward_terms(view, env.physics.qpos[:, 0:3]), None
    blind_terms = blind.reward_terms(view, env.physics.qpos[:, 0:3])
    assert set(seen) == set(blind_terms)
    assert blind_terms["tracking"][0] == 0.0 and seen["tracking"][0] > 0.0
    for k in ("slack", "action_rate", "hover"):
        assert blind_terms[k][0] == seen[k][0]


def _interface(env):
    from aecom_gym.tasks.interface import task_interface

    return task_interface(env.task, env.robot, env.actions.mode)


def test_state_columns_are_taken_by_name():
    """No module reads the free joint's or the sensors' columns by number (``qpos[:, 0:3]``):
    ``RobotIds`` names them (``root_position``, ``root_quat``, ``root_velocity``,
    ``root_rates``, ``sensor[name]``)."""
    import re
    from pathlib import Path

    pattern = re.compile(r"\b(qpos|qvel|sensordata)\[[^\]\n]*\d+\s*:\s*\d+")
    found = [f"{path.relative_to(Path(aecom_gym.__file__).parent)}:{i}"
             for path in sorted(Path(aecom_gym.__file__).parent.rglob("*.py"))
             if path.name != "model.py"  # RobotIds itself, the one place that knows them
             for i, line in enumerate(path.read_text().splitlines(), 1)
             if pattern.search(line.split("#")[0]) and "``" not in line]
    assert not found, found
    ids = gym.make("AeCoM/hover-bend-v0").unwrapped.robot.ids
    assert (ids.root_position, ids.root_quat) == (slice(0, 3), slice(3, 7))
    assert (ids.root_velocity, ids.root_rates) == (slice(0, 3), slice(3, 6))


def test_a_task_that_ends_its_episode_terminates_the_step():
    """A task's own ``terminated`` ends the episode alongside the plant's crash checks; the
    base task never ends one."""
    from aecom_gym.tasks.hover_bend import HoverBendTask

    class Timed(HoverBendTask):
        def terminated(self, view):
            return view.time >= 0.1 - 1e-9  # s: after the fifth 20 ms step

    env = AecomEnv(Timed())
    env.reset(seed=0)
    ends = [env.step(np.zeros(env.action_space.shape))[2] for _ in range(5)]
    assert ends == [False, False, False, False, True]
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(env.action_space.shape))
    plain = gym.make("AeCoM/hover-bend-v0")
    plain.reset(seed=0)
    assert not any(plain.step(np.zeros(plain.action_space.shape))[2] for _ in range(10))
