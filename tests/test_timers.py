"""MuJoCo's profiling timers are paused while the env steps, and put back after."""

import mujoco
import numpy as np
import pytest

from aecom_gym.envs.physics import BatchedWorlds, SingleWorld, step_sensing_last
from aecom_gym.envs.timers import PAUSE, TimerPause
from aecom_gym.model import load_model

STEP = int(mujoco.mjtTimer.mjTIMER_STEP)


def hovering(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    mujoco.mj_forward(model, data)
    return data


def timed(data):
    return data.timer[STEP].number, data.timer[STEP].duration


def test_the_wheel_exports_the_callback_and_the_bindings_install_a_clock():
    # without both, the pause would be a no-op and the env would pay for the timers
    assert PAUSE.active
    model = load_model()
    data = hovering(model)
    mujoco.mj_step(model, data, nstep=50)
    number, duration = timed(data)
    assert number == 50 and duration > 0


def test_a_paused_step_counts_the_stages_adds_no_time_and_is_bit_identical():
    model = load_model()
    plain, paused = hovering(model), hovering(model)
    mujoco.mj_step(model, plain, nstep=30)
    with PAUSE:
        mujoco.mj_step(model, paused, nstep=30)
    assert timed(paused) == (30, 0.0)
    np.testing.assert_array_equal(plain.qpos, paused.qpos)
    np.testing.assert_array_equal(plain.qacc, paused.qacc)


def test_both_backends_step_untimed_and_put_the_callback_back():
    model = load_model()
    before = PAUSE._slot.value
    single = SingleWorld(model, hovering(model))
    single.step(np.zeros(1, int), 20)
    assert timed(single.data) == (20, 0.0)
    batched = BatchedWorlds([load_model(), load_model()], nthread=2)
    for w in range(2):
        batched.load(w, hovering(model))
    batched.step(np.arange(2), 20)
    assert all(timed(batched.sync(w, mujoco.MjData(model)))[1] == 0.0 for w in range(2))
    assert PAUSE._slot.value == before  # other MuJoCo code in the process keeps its timers
    data = hovering(model)
    mujoco.mj_step(model, data, nstep=5)
    assert timed(data)[1] > 0


def test_a_step_that_raises_still_puts_the_callback_back():
    before = PAUSE._slot.value

    def failing(n):
        assert PAUSE._slot.value is None
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        step_sensing_last([load_model().opt], failing, 20)
    assert PAUSE._slot.value == before


def test_overlapping_pauses_restore_at_the_last_end():
    model = load_model()
    data = hovering(model)
    pause = TimerPause(PAUSE._slot)
    before = PAUSE._slot.value
    pause.__enter__()
    pause.__enter__()
    pause.__exit__()
    assert PAUSE._slot.value is None  # the other pause is still on
    pause.__exit__()
    assert PAUSE._slot.value == before
    mujoco.mj_step(model, data, nstep=5)
    assert timed(data)[1] > 0


def test_without_the_symbol_a_pause_does_nothing():
    pause = TimerPause(None)
    with pause:
        pass
    assert not pause.active
