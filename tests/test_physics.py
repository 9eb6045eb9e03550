"""The env's physics backends: a control step senses in its last substep only, bit-identically."""

import mujoco
import numpy as np
import pytest

from aecom_gym.envs.physics import FIELDS, BatchedWorlds, SingleWorld
from aecom_gym.model import load_model

SUBSTEPS = 20


def hovering(model, seed):
    """MjData at the hover keyframe, with a few seeded control wiggles so worlds differ."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    data.ctrl[:] += np.random.default_rng(seed).normal(0, 1e-4, model.nu)
    mujoco.mj_forward(model, data)
    return data


def assert_same_data(a, b):
    for name in FIELDS + ("qacc_warmstart", "act", "time"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_single_world_step_equals_plain_mj_step_bit_for_bit():
    model = load_model()
    plain, ours = hovering(model, 0), hovering(model, 0)
    world = SingleWorld(model, ours)
    for _ in range(10):
        mujoco.mj_step(model, plain, nstep=SUBSTEPS)
        world.step(np.zeros(1, int), SUBSTEPS)
    assert_same_data(plain, ours)
    assert np.any(ours.sensordata != 0)
    assert model.opt.disableflags == 0  # the sensors are back on after the step


def test_batched_worlds_step_equals_plain_mj_step_bit_for_bit():
    models = [load_model() for _ in range(3)]
    models[1].body_mass[1] *= 1.1  # worlds on models of their own
    batch = BatchedWorlds(models, nthread=2)
    plain = [hovering(m, seed) for seed, m in enumerate(models)]
    for w, data in enumerate(plain):
        batch.load(w, data)
    for k in range(6):
        worlds = np.arange(3) if k % 2 else np.array([0, 2])  # all worlds, then a subset
        for w in worlds:
            mujoco.mj_step(models[w], plain[w], nstep=SUBSTEPS)
        batch.step(worlds, SUBSTEPS)
    for w, data in enumerate(plain):
        for name in FIELDS:  # the bound arrays: the state, and the derived fields of mj_step
            np.testing.assert_array_equal(getattr(batch, name)[w], getattr(data, name),
                                          err_msg=name)
        # sync: the world's state, its derived fields recomputed there (the batch's one MjData
        # holds some world's); a stale data must not show through
        stale = mujoco.MjData(models[w])
        stale.xpos[:] = np.nan
        ours = batch.sync(w, stale)
        mujoco.mj_forward(models[w], data)
        assert_same_data(data, ours)
    assert all(m.opt.disableflags == 0 for m in models)


def test_sensor_flag_restored_when_the_step_raises():
    model = load_model()
    model.opt.disableflags = int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)  # a user's own flag
    world = SingleWorld(model, hovering(model, 0))

    def failing_step(nstep):
        raise RuntimeError("simulated MuJoCo error")

    world._mj_step = failing_step
    with pytest.raises(RuntimeError, match="simulated"):
        world.step(np.zeros(1, int), SUBSTEPS)
    assert model.opt.disableflags == int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)


def _flags_while_stepping(env_id):
    """The disable flags each substep call of an env's physics ran with."""
    import gymnasium as gym

    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    world, seen = env.plant.physics.inner, []
    step = world._mj_step

    def spy(nstep):
        seen.append(int(world.model.opt.disableflags))
        step(nstep)

    world._mj_step = spy
    env.step(np.zeros(env.action_space.shape, np.float32))
    return seen, int(world.model.opt.disableflags)


def test_islands_off_only_in_one_tree_scenes():
    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    seen, after = _flags_while_stepping("AeCoM/hover-bend-v0")  # the robot: one tree
    assert seen and all(f & island for f in seen) and not after & island
    seen, after = _flags_while_stepping("AeCoM/aerial-grasp-v0")  # and the cube: two
    assert seen and not any(f & island for f in seen) and not after & island


def test_one_tree_without_islands_equals_plain_mj_step_bent_and_sticking():
    import gymnasium as gym

    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(40):  # a bent arm whose holes stick and slide: friction rows in every step
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    model = env.model
    assert model.ntree == 1 and np.count_nonzero(model.tendon_frictionloss) >= 10
    plain, ours = mujoco.MjData(model), mujoco.MjData(model)
    for d in (plain, ours):
        mujoco.mj_copyData(d, model, env.data)
    world = SingleWorld(model, ours)
    for _ in range(5):
        mujoco.mj_step(model, plain, nstep=SUBSTEPS)  # islands on, as the model has it
        world.step(np.zeros(1, int), SUBSTEPS)
    assert_same_data(plain, ours)
    assert plain.nefc > 5  # the rows were there


def arm_response(timestep, goals, period=0.02):
    """Tip positions and tendon tensions sampled every ``period`` s while the servos follow
    ``goals`` (one row per period), the UAV welded to the world (the arm's dynamics alone)."""
    from aecom_gym.model import Robot

    model = load_model(mount="bench")
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    robot = Robot(model)
    tips, tensions = [], []
    for goal in goals:
        data.ctrl[robot.ids.servo_actuators] = goal
        mujoco.mj_step(model, data, nstep=round(period / timestep))
        tips.append(data.site_xpos[robot.ids.tip_site].copy())
        tensions.append(robot.tensions(data))
    return np.array(tips), np.array(tensions)


def test_model_timestep_is_converged():
    """The model's 1 ms step against a 0.25 ms reference, servo goals jumping every 20 ms
    between slack and ~50 N: the tip within 1 mm RMS, tensions within 0.75 N RMS (measured
    0.55 mm, 0.48 N, mostly at slack-to-taut snaps). A 2 ms step is not converged (measured
    12 mm, 22 N): the stiff rope-spool loop needs the 1 ms step, whatever it costs."""
    goals = np.random.default_rng(0).uniform(-0.004, 0.008, (100, 4))
    ref_tip, ref_tension = arm_response(0.00025, goals)
    assert ref_tension.max() > 40 and (ref_tension < 0.2).mean() > 0.1  # taut and slack
    errors = {}
    for dt in (0.001, 0.002):
        tip, tension = arm_response(dt, goals)
        errors[dt] = (np.sqrt(np.mean(np.sum((tip - ref_tip) ** 2, axis=1))),
                      np.sqrt(np.mean((tension - ref_tension) ** 2)))
    assert load_model().opt.timestep == 0.001
    assert errors[0.001][0] < 1e-3 and errors[0.001][1] < 0.75, errors[0.001]
    assert errors[0.002][0] > 5e-3 or errors[0.002][1] > 5.0, errors[0.002]
