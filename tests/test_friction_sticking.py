"""The friction-sticking study (``aecom_gym.studies.friction_sticking``): its instrumented
stepping leaves the physics bit-identical, and its shares mean what they say."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from aecom_gym.studies.friction_sticking import Rollout, record


def test_stepping_one_substep_at_a_time_is_bit_identical():
    _, observations = record("random", steps=30, seed=3)
    env = gym.make("AeCoM/hover-bend-v0")
    env.action_space.seed(3)
    obs, _ = env.reset(seed=3)
    plain = [obs]
    for _ in range(30):
        plain.append(env.step(env.action_space.sample())[0])
    env.close()
    np.testing.assert_array_equal(np.array(observations), np.array(plain))


def test_every_tick_records_its_substeps_and_bounds():
    rollout, _ = record("smc+tension", steps=40, seed=0)
    ticks, substeps, holes = rollout.velocity.shape
    assert (ticks, substeps, holes) == (40, 20, 20)
    assert rollout.bound.shape == (40, 20)
    assert rollout.iterations.shape == (40, 20)
    # the finger linkage's equality row alone takes one Newton iteration; the holes' rows more
    assert rollout.iterations.min() >= 1
    s = rollout.summary()
    assert s["newton iterations"] > 1.0
    assert s["first substep iterations"] == rollout.iterations[:, 0].mean()
    assert s["most iterations"] == rollout.iterations.max() > s["newton iterations"]
    assert 0.0 <= s["solved in one iteration"] < 1.0
    # a baseline bends the arm with taut ropes: most holes carry a row
    assert rollout.summary()["with a row"] > 0.5


def test_one_way_means_one_sign_above_the_stop_speed_all_tick():
    v = np.zeros((4, 5, 1))
    v[0] = 0.01  # slides one way all tick
    v[1] = -0.01
    v[1, 3] = 0.01  # reverses within the tick
    v[2] = 0.01
    v[2, 4] = 0.0  # stops within the tick
    v[3] = -0.002  # slides the other way all tick
    rollout = Rollout(v, np.ones((4, 1)))
    assert rollout.one_way[:, 0].tolist() == [True, False, False, True]
    summary = rollout.summary()
    assert summary["one way all tick"] == 0.5
    # a 3 mm/s first-substep rule drops ticks 0-2; of those, 1 and 2 turn or stop in the tick
    assert summary["dropped above 3 mm/s"] == 0.75
    assert summary["of them reversing above 3 mm/s"] == pytest.approx(2 / 3)


def test_an_env_without_hole_friction_is_refused():
    with pytest.raises(ValueError, match="no hole friction"):
        record("random", steps=1, hole_friction=0.0)


def test_solver_cost_caps_the_iterations_it_names():
    from aecom_gym.studies.friction_sticking import solver_cost

    cost = solver_cost(steps=6, blocks=1)
    assert list(cost) == ["no hole rows", "rows, 1 iteration", "rows, 2 iterations",
                          "rows, tolerance 1e-3", "rows, solved"]
    assert cost["no hole rows"][1] == 1.0  # the finger linkage's equality row alone
    assert cost["rows, 1 iteration"][1] == 1.0
    assert 1.0 < cost["rows, 2 iterations"][1] <= 2.0
    assert cost["rows, solved"][1] > 2.0  # random actions: the holes stick and slip in turn
    assert all(us > 0 for us, _ in cost.values())
