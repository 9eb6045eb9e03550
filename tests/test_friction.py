"""Tendon friction in the disk holes (aecom_gym.friction): the capstan bounds, where the force
lands, the env option, and the hysteresis it makes on the bench."""

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import aecom_gym  # noqa: F401  (registers the IDs)
from aecom_gym.friction import COEFFICIENT, CapstanFriction, FrictionalPhysics, ModelViews
from aecom_gym.model import Robot, load_model
from aecom_gym.studies import hysteresis

PRETENSION = 0.0007


def bent_bench(goals, mu=None, steps=1500):
    """Bench model settled at servo ``goals`` with the bounds refreshed every step."""
    model = load_model(mount="bench")
    if mu is not None:
        model.numeric(COEFFICIENT).data[0] = mu
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    mujoco.mj_forward(model, data)
    robot, capstan = Robot(model), CapstanFriction(model)
    data.ctrl[robot.ids.servo_actuators] = goals
    for _ in range(steps):
        capstan.apply([model], data.site_xpos[None], data.ten_length[None],
                              data.ten_velocity[None], np.array([0]))
        mujoco.mj_step(model, data)
    return model, data, robot, capstan


def test_straight_arm_has_no_wrap_and_no_friction():
    model, data, _, capstan = bent_bench(np.full(4, PRETENSION), steps=10)
    assert np.abs(capstan.wrap_angles(data.site_xpos[None])).max() < 1e-6
    assert not model.tendon_frictionloss.any()


def test_a_worlds_bounds_do_not_depend_on_the_batch():
    """The kernel's loop over worlds: each world's bounds alone equal its row in a batch, and
    a world whose kinematics have not run (sites at 0) gets none without touching the rest."""
    goals = np.array([PRETENSION + 0.008, PRETENSION, PRETENSION - 0.002, PRETENSION])
    model, data, _, capstan = bent_bench(goals, steps=300)
    xpos = np.stack([data.site_xpos, np.zeros_like(data.site_xpos), 0.98 * data.site_xpos])
    length, velocity = np.stack([data.ten_length] * 3), np.stack([data.ten_velocity] * 3)
    mu, k = np.array([0.15, 0.15, 0.3]), np.tile(model.tendon_stiffness[capstan.tendons], (3, 1))
    batch = capstan.bounds(xpos, length, velocity, mu, k)
    for w in range(3):
        alone = capstan.bounds(xpos[w:w + 1], length[w:w + 1], velocity[w:w + 1], mu[w:w + 1],
                               k[w:w + 1])
        np.testing.assert_array_equal(alone[0], batch[w])
    assert batch[0].max() > 0.1 and not batch[1].any()
    with pytest.raises(IndexError, match="outside"):
        views = [ModelViews(model, capstan)]
        capstan.apply_views(views, xpos[:1], length[:1], velocity[:1], np.array([1]))


def path_jacobians(model, data, capstan):
    """(4, 5, nv) reference: d(rope path from hole j to the terminating disk) / dq, from
    MuJoCo's site Jacobians (what a spatial tendon along the path would have)."""
    def site_jac(site):
        jac = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jac, None, site)
        return jac

    out = np.zeros((4, 5, model.nv))
    for i in range(4):
        for k in range(5):  # segment k: hole k to hole k + 1
            a, b = capstan.path_sites[i, k + 1], capstan.path_sites[i, k + 2]
            u = data.site_xpos[b] - data.site_xpos[a]
            segment = u / np.linalg.norm(u) @ (site_jac(b) - site_jac(a))
            out[i, :k + 1] += segment  # the path beyond hole j holds segments j..4
    return out


def test_each_hole_tendon_is_the_path_beyond_its_hole():
    """After a refresh, hole j's fixed tendon has the Jacobian (and so the sliding rate) of the
    rope's path from hole j to the terminating disk, one solver row per hole; on the straight
    arm the refresh writes the coefficients it compiled with."""
    goals = np.array([PRETENSION + 0.008, PRETENSION + 0.002, PRETENSION - 0.002, PRETENSION])
    model, data, _, capstan = bent_bench(goals, steps=400)
    rng = np.random.default_rng(0)
    data.qvel[:] = rng.normal(0.0, 0.5, model.nv)
    mujoco.mj_forward(model, data)  # the refresh and the reference at the same state
    capstan.apply([model], data.site_xpos[None], data.ten_length[None], data.ten_velocity[None],
                  np.array([0]))
    mujoco.mj_forward(model, data)
    dense = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(dense, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr,
                            model.ten_J_colind)
    want = path_jacobians(model, data, capstan)
    assert np.abs(want).max() > 0.01
    np.testing.assert_allclose(dense[capstan.friction_tendons], want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(data.ten_velocity[capstan.friction_tendons], want @ data.qvel,
                               rtol=0, atol=1e-14)
    assert model.tendon_frictionloss[capstan.friction_tendons].min() > 0.01
    assert friction_rows(data) == 20
    straight = load_model(mount="bench")
    compiled = straight.wrap_prm[capstan.coefficient_slots].copy()
    flat = mujoco.MjData(straight)
    mujoco.mj_forward(straight, flat)
    capstan.apply([straight], flat.site_xpos[None], flat.ten_length[None],
                  flat.ten_velocity[None], np.array([0]))
    np.testing.assert_array_equal(straight.wrap_prm[capstan.coefficient_slots], compiled)


def test_a_layout_the_jacobians_do_not_cover_is_refused():
    from aecom_gym.model import build_spec

    spec = build_spec(mount="bench")
    spec.joint("gimbal_3_y").axis = [0.0, 0.6, 0.8]
    with pytest.raises(ValueError, match="gimbal 3"):
        CapstanFriction(spec.compile())


def friction_rows(data) -> int:
    return int((data.efc_type[:data.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON).sum())


def test_hovering_with_a_straight_arm_costs_no_friction_rows():
    env = gym.make("AeCoM/hover-bend-v0", action_mode="arm+setpoint").unwrapped
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(env.action_space.shape, np.float32))
        assert friction_rows(env.data) == 0
    bend = np.zeros(env.action_space.shape, np.float32)
    bend[env.actions.tendon_slice] = [1.0, 0.0, -1.0, 0.0]
    for _ in range(10):
        env.step(bend)
    assert env.model.tendon_frictionloss.max() > 0.01  # a bend brings the friction back
    assert friction_rows(env.data) > 0


def test_wrap_angles_sum_to_the_bend_and_bounds_follow_the_capstan_law():
    goals = np.array([PRETENSION + 0.008, PRETENSION, PRETENSION - 0.002, PRETENSION])
    model, data, robot, capstan = bent_bench(goals)
    theta = capstan.wrap_angles(data.site_xpos[None])[0]
    _, rb = robot.arm_base_pose(data)
    bend = np.arccos(rb[:, 2] @ robot.tip_pose(data)[1][:, 2])
    assert bend > 0.2
    # every tendon follows the backbone, so each turns through the arm's bend, less the turn of
    # the last gimbal that lies beyond the last sliding hole (the terminating disk anchors them)
    for i in range(4):
        assert 0.75 * bend < theta[i].sum() < bend
    # settled: whichever way each hole last slid, the bound lies between the two capstan drops
    mu, tension = capstan.coefficient(model), robot.tensions(data)
    total = model.tendon_frictionloss[capstan.friction_tendons].sum(axis=1)
    wrap = mu * theta.sum(axis=1)
    assert np.all(total >= tension * (1 - np.exp(-wrap)) * (1 - 1e-3))
    assert np.all(total <= tension * (np.exp(wrap) - 1) * (1 + 1e-3))
    assert total[0] > 0.5


def friction_forces(model, data, capstan):
    """(4, 5) N: each hole tendon's friction force (+ lowers the tension beyond the hole)."""
    out = np.zeros(capstan.friction_tendons.shape)
    rows = data.efc_type[:data.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON
    for r in np.flatnonzero(rows):
        i, j = np.argwhere(capstan.friction_tendons == data.efc_id[r])[0]
        out[i, j] = data.efc_force[r]
    return out


def test_winding_in_the_arm_sees_less_than_the_load_cell():
    """While tendon 1 winds in, its friction lowers the tension down the arm (the spool's load
    cell reads more than the arm gets), by at most the capstan loss; the paid-out side's
    friction acts the other way."""
    model = load_model(mount="bench")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    mujoco.mj_forward(model, data)
    robot, capstan = Robot(model), CapstanFriction(model)
    goals = np.full(4, PRETENSION)
    for n in range(2000):  # 2 mm/s
        goals[0] = PRETENSION + 0.002 * n * model.opt.timestep
        data.ctrl[robot.ids.servo_actuators] = goals
        capstan.apply([model], data.site_xpos[None], data.ten_length[None],
                              data.ten_velocity[None], np.array([0]))
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)  # the bounds of this very state, then its forces
    capstan.apply([model], data.site_xpos[None], data.ten_length[None],
                  data.ten_velocity[None], np.array([0]))
    mujoco.mj_forward(model, data)
    f = friction_forces(model, data, capstan)
    loss = model.tendon_frictionloss[capstan.friction_tendons]
    # the capstan law in each direction: drawn in falls to T e^(-mu Theta), out rises to e^(+)
    wrap = capstan.coefficient(model) * capstan.wrap_angles(data.site_xpos[None])[0].sum(axis=1)
    tension = robot.tensions(data)
    assert loss[0].sum() == pytest.approx(tension[0] * (1 - np.exp(-wrap[0])), rel=1e-9)
    assert loss[2].sum() == pytest.approx(tension[2] * (np.exp(wrap[2]) - 1), rel=1e-9)
    assert f[0].sum() > 0.5 * loss[0].sum() > 0.1  # tendon 1 slides, the arm gets less
    assert np.all(np.abs(f) <= loss + 1e-9)
    assert f[2].sum() < 0  # tendon 3 is drawn out through its holes: the arm gets more


@pytest.fixture(scope="module")
def cycles():
    return {"friction": hysteresis.cycle(), "none": hysteresis.cycle(mu=0.0)}


def test_bench_hysteresis_loading_above_unloading_with_friction(cycles):
    _, t_up, t_down = cycles["friction"].curves()
    top, mean = cycles["friction"].width()
    assert top > 0.15 and mean > 0.08
    assert np.all(t_up - t_down > -0.02)  # above all the way, within noise
    assert np.degrees(cycles["friction"].bend_gap()) > 0.1


def test_bench_without_friction_loading_and_unloading_coincide(cycles):
    _, t_up, t_down = cycles["none"].curves()
    assert np.abs(t_up - t_down).max() < 0.03
    assert np.degrees(cycles["none"].bend_gap()) < 0.05


def test_env_friction_is_on_by_default_and_off_at_zero():
    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    assert isinstance(env.physics, FrictionalPhysics)
    off = gym.make("AeCoM/hover-bend-v0", hole_friction=0.0).unwrapped
    assert not isinstance(off.physics, FrictionalPhysics)
    off.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        off.step(rng.uniform(-1, 1, 4).astype(np.float32))
        assert friction_rows(off.data) == 0
    with pytest.raises(ValueError, match="hole_friction"):
        gym.make("AeCoM/hover-bend-v0", hole_friction=-0.1)


def test_env_draws_the_coefficient_per_episode_and_refreshes_the_bounds():
    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    capstan = env.physics.capstan
    nominal = float(load_model().numeric(COEFFICIENT).data[0])
    lo, hi = env.randomization.hole_friction_scale
    drawn = []
    rng = np.random.default_rng(1)
    for seed in range(3):
        env.reset(seed=seed)
        assert not env.model.tendon_frictionloss[capstan.friction_tendons].any()
        for _ in range(10):
            env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        drawn.append(capstan.coefficient(env.model))
        assert env.model.tendon_frictionloss[capstan.friction_tendons].max() > 0
    assert len(set(drawn)) == 3
    assert all(lo * nominal <= mu <= hi * nominal for mu in drawn)
    exact = gym.make("AeCoM/hover-bend-v0", domain_randomization=False).unwrapped
    exact.reset(seed=0)
    assert exact.physics.capstan.coefficient(exact.model) == nominal


def test_pickled_env_keeps_its_friction():
    env = gym.make("AeCoM/hover-bend-v0").unwrapped
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    assert isinstance(clone.physics, FrictionalPhysics)
    a = np.full(4, 0.8, np.float32)
    for _ in range(5):
        obs_env, obs_clone = env.step(a)[0], clone.step(a)[0]
    np.testing.assert_array_equal(obs_clone, obs_env)
    np.testing.assert_array_equal(clone.data.qpos, env.data.qpos)
    assert clone.model.tendon_frictionloss.max() > 0


def test_step_with_friction_matches_the_env_refresh_on_a_bare_model():
    """The helper for bare-model scripts steps with friction: the same bend through the helper
    and through a hand loop refreshing every 20 steps is bit-identical, and differs from the
    frictionless bend."""
    from aecom_gym.friction import step_with_friction

    goals = np.array([PRETENSION + 0.006, PRETENSION, PRETENSION - 0.002, PRETENSION])
    out = []
    for mode in ("helper", "hand", "none"):
        model = load_model(mount="bench")
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
        mujoco.mj_forward(model, data)
        robot, capstan = Robot(model), CapstanFriction(model)
        data.ctrl[robot.ids.servo_actuators] = goals
        if mode == "helper":
            step_with_friction(model, data, 400)
        elif mode == "hand":
            for _ in range(20):
                capstan.apply([model], data.site_xpos[None], data.ten_length[None],
                              data.ten_velocity[None],
                              np.array([0]))
                mujoco.mj_step(model, data, nstep=20)
        else:
            mujoco.mj_step(model, data, nstep=400)
        out.append(data.qpos.copy())
    np.testing.assert_array_equal(out[0], out[1])
    assert np.abs(out[0] - out[2]).max() > 1e-6


def test_a_newton_solver_capped_at_two_iterations_is_not_the_same_friction(cycles):
    # the cap that would make the rows cheaper (friction_sticking --cost) stops the solver
    # before it has found which holes stick: the hysteresis collapses
    solved_mean = cycles["friction"].width()[1]
    capped_mean = hysteresis.cycle(solver_iterations=2).width()[1]
    assert abs(capped_mean - solved_mean) > 0.5 * solved_mean


def test_step_cost_times_every_step_of_both_envs_from_a_reset():
    t = hysteresis.step_cost(blocks=1, steps=5)
    assert set(t) == {"on", "off"}
    # one median per step since the reset, each a real env.step's time
    assert all(v.shape == (5,) and np.isfinite(v).all() and (v > 0).all() for v in t.values())
