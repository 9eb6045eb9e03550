"""Contracts of the UAV flight controller (aecom_gym.control.flight) on the real MuJoCo model.

The closed-loop tests fly ``assets/`` AeCoM with the controller at 100 Hz (physics at the model's
1 ms timestep, rotor commands held for 10 substeps), motor lag included, the arm either held at the
keyframe or bending back and forth through its tendon servos.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import aecom_gym  # noqa: F401  (registers the env IDs)
from aecom_gym.control import FlightParams, Mixer, SlidingModeFlightController
from aecom_gym.model import load_model

ROOT = Path(__file__).resolve().parent.parent
CONTROL_DT = 0.01
HOVER = np.array([0.0, 0.0, 1.0])
SWING_AMPLITUDE = 0.012  # m of spool take-up, antagonistic pair (1, 3)
SWING_FREQUENCY = 0.5  # Hz


def _fly(controller, model, duration, reference, swing=False, rates=None):
    """Fly ``duration`` s from the hover keyframe; log time, UAV position, mass estimate,
    body rates, rotor commands and the tip position in the UAV frame."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    rotors = [model.actuator(f"rotor_{i}").id for i in range(1, 5)]
    servos = [model.actuator(f"servo_{i}").id for i in range(1, 5)]
    uav, tip = model.body("uav").id, model.site("tip").id
    servo_hold = data.ctrl[servos].copy()
    substeps = round(CONTROL_DT / model.opt.timestep)
    log = {k: [] for k in ("t", "pos", "mass", "omega", "thrust", "tip")}
    for k in range(round(duration / CONTROL_DT)):
        t = k * CONTROL_DT
        if swing:
            a = SWING_AMPLITUDE * np.sin(2 * np.pi * SWING_FREQUENCY * t)
            data.ctrl[servos[0]], data.ctrl[servos[2]] = servo_hold[0] - a, servo_hold[2] + a
        if rates is None:
            thrust = controller(data.qpos[0:3], data.qvel[0:3], data.qpos[3:7], data.qvel[3:6],
                                reference(t), dt=CONTROL_DT)
        else:
            thrust = controller.rates_to_thrusts(*rates(t), data.qvel[3:6])
        data.ctrl[rotors] = thrust
        mujoco.mj_step(model, data, nstep=substeps)
        rot = data.xmat[uav].reshape(3, 3)
        log["t"].append(t + CONTROL_DT)
        log["pos"].append(data.qpos[0:3].copy())
        log["mass"].append(controller.mass_estimate)
        log["omega"].append(data.qvel[3:6].copy())
        log["thrust"].append(thrust)
        log["tip"].append(rot.T @ (data.site_xpos[tip] - data.xpos[uav]))
    return {k: np.asarray(v) for k, v in log.items()}


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def params(model):
    return FlightParams.from_model(model)


def test_params_come_from_the_model(model, params):
    uav = model.body("uav").id
    assert params.mass == pytest.approx(model.body_subtreemass[uav])
    assert params.gravity == pytest.approx(-model.opt.gravity[2])
    np.testing.assert_allclose(params.inertia, params.inertia.T)
    assert np.all(np.linalg.eigvalsh(params.inertia) > 0)
    # The arm and landing gear add to the frame's own inertia about x and y.
    assert np.all(np.diag(params.inertia) > model.body_inertia[uav])
    np.testing.assert_array_equal(params.max_thrust, model.actuator_ctrlrange[0:4, 1])
    # Cross-check the inertia against MuJoCo's composite inertia: the free joint's rotational
    # block of the joint-space mass matrix (about the body origin), shifted to the centre of mass.
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    c = data.subtree_com[uav] - data.xpos[uav]  # body axes = world axes at the keyframe
    about_com = full[3:6, 3:6] - params.mass * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(params.inertia, about_com, atol=1e-9)
    # The allocation matrix predicts the wrench MuJoCo applies for rotor thrusts f (up to the
    # 1e-7 m offset between the body origin MuJoCo uses and the centre of mass the mixer uses).
    data.qpos[7:] = model.qpos0[7:]  # arm straight, so the wrench is the rotors' alone
    f = np.array([3.0, 5.0, 4.0, 6.5])
    data.act[:] = 0.0
    data.act[[model.actuator(f"rotor_{i}").actadr[0] for i in range(1, 5)]] = f
    mujoco.mj_forward(model, data)
    wrench = data.qfrc_actuator[0:6]
    np.testing.assert_allclose(params.allocation @ f, np.r_[wrench[2], wrench[3:6]], atol=1e-5)


def test_hover_with_bending_arm(model, params):
    """10 s hover while the arm bends +-0.75 rad at 0.5 Hz: RMS position error ~1.3 mm."""
    ctrl = SlidingModeFlightController(params)
    log = _fly(ctrl, model, 10.0, lambda t: HOVER, swing=True)
    tip_swing = np.ptp(log["tip"][:, 0])
    assert tip_swing > 0.05, "the arm did not swing: the test would not disturb the UAV"
    err = np.linalg.norm(log["pos"] - HOVER, axis=1)
    rms = np.sqrt(np.mean(err**2))
    assert rms < 0.005, f"hover RMS {rms * 1000:.2f} mm"
    assert err.max() < 0.01


@pytest.mark.parametrize(("axis", "max_overshoot"), [(0, 0.005), (2, 0.03)])
def test_step_response(model, params, axis, max_overshoot):
    """0.5 m step: within 2 cm after 4 s (measured: x 1.6 s, z 0.9 s), overshoot below
    0.5 cm in x (measured ~0) and 3 cm in z (measured ~2 cm: the mass estimate overshoots
    while climbing)."""
    target = HOVER.copy()
    target[axis] += 0.5
    ctrl = SlidingModeFlightController(params)
    log = _fly(ctrl, model, 6.0, lambda t: target)
    err = np.linalg.norm(log["pos"] - target, axis=1)
    assert err[log["t"] >= 4.0].max() < 0.02
    overshoot = log["pos"][:, axis].max() - target[axis]
    assert overshoot < max_overshoot, f"overshoot {overshoot * 1000:.1f} mm"
    assert np.all(log["thrust"] >= 0) and np.all(log["thrust"] <= params.max_thrust)
    lo, hi = ctrl.mass_bounds
    assert np.all((log["mass"] >= lo) & (log["mass"] <= hi))


def test_mass_estimate_learns_an_unmodelled_payload(model, params):
    """50 g at the gripper the controller does not know of: the estimate moves from the nominal
    1.731 kg to the true 1.781 kg (measured: within 1 g after 10 s) and the UAV holds height."""
    heavy = load_model(tip_mass=0.05)
    true_mass = heavy.body_subtreemass[heavy.body("uav").id]
    assert true_mass == pytest.approx(params.mass + 0.05)
    ctrl = SlidingModeFlightController(params)
    log = _fly(ctrl, heavy, 10.0, lambda t: HOVER, swing=True)
    start, end = params.mass, log["mass"][-1]
    assert abs(end - true_mass) < 0.2 * abs(start - true_mass)
    lo, hi = ctrl.mass_bounds
    assert np.all((log["mass"] >= lo) & (log["mass"] <= hi))
    assert np.abs(log["pos"][log["t"] >= 8.0, 2] - HOVER[2]).max() < 0.005
    # Without adaptation the same payload leaves a steady sag of m g / (c_pos k_pos) ~ 2 cm.
    frozen = SlidingModeFlightController(params, adaptation_rate=0.0)
    sag = HOVER[2] - _fly(frozen, heavy, 6.0, lambda t: HOVER)["pos"][-1, 2]
    assert 0.01 < sag < 0.03


def _random_states(n, rng):
    q = rng.normal(size=(n, 4)) * [1.0, 0.2, 0.2, 0.5]
    q[:, 0] = np.abs(q[:, 0]) + 0.5
    return (rng.normal(size=(n, 3)) * 0.3 + HOVER, rng.normal(size=(n, 3)),
            q / np.linalg.norm(q, axis=1, keepdims=True), rng.normal(size=(n, 3)) * 2.0)


def test_batched_call_equals_unbatched_calls(params):
    rng = np.random.default_rng(0)
    n = 8
    batched = SlidingModeFlightController(params)
    singles = [SlidingModeFlightController(params) for _ in range(n)]
    ref = rng.normal(size=(n, 3)) + HOVER
    yaw = rng.uniform(-np.pi, np.pi, n)
    saturated = 0
    for _ in range(5):  # several steps, so that the adaptive state diverges between worlds
        p, v, q, w = _random_states(n, rng)
        out = batched(p, v, q, w, ref, 0.0, 0.1, yaw, dt=CONTROL_DT)
        assert out.shape == (n, 4)
        for i, ctrl in enumerate(singles):
            single = ctrl(p[i], v[i], q[i], w[i], ref[i], 0.0, 0.1, yaw[i], dt=CONTROL_DT)
            assert single.shape == (4,)
            np.testing.assert_allclose(out[i], single, rtol=0, atol=1e-12)
            saturated += np.any((single == 0) | (single == params.max_thrust))
        masses = np.array([c.mass_estimate for c in singles])
        np.testing.assert_allclose(batched.mass_estimate, masses, rtol=0, atol=1e-12)
    assert saturated > 0 and np.ptp(masses) > 0  # both mixer paths ran, the states differ
    rates = rng.normal(size=(n, 3))
    omega = rng.normal(size=(n, 3))
    out = batched.rates_to_thrusts(np.full(n, 15.0), rates, omega)
    for i in range(n):
        np.testing.assert_allclose(
            out[i], batched.rates_to_thrusts(15.0, rates[i], omega[i]), rtol=0, atol=1e-12
        )


def test_reset_restores_the_mass_estimate(params):
    ctrl = SlidingModeFlightController(params)
    p = np.tile(HOVER - [0, 0, 0.2], (3, 1))
    for _ in range(10):
        ctrl(p, np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), np.zeros((3, 3)), HOVER,
             dt=CONTROL_DT)
    assert np.all(ctrl.mass_estimate > params.mass)  # sagging: the estimate rises
    ctrl.reset(worlds=[1])
    assert ctrl.mass_estimate[1] == params.mass and ctrl.mass_estimate[0] > params.mass
    ctrl.reset(initial_mass=1.9)
    assert ctrl.mass_estimate == 1.9
    with pytest.raises(ValueError, match="initial_mass"):
        SlidingModeFlightController(params, initial_mass=10.0)


def test_mixer_exact_when_unsaturated_and_bounded_when_saturated(params):
    ctrl = SlidingModeFlightController(params)
    alloc = params.allocation
    rng = np.random.default_rng(1)
    collective = rng.uniform(10.0, 25.0, 50)
    torque = rng.normal(size=(50, 3)) * [0.2, 0.2, 0.02]
    f = ctrl.mix(collective, torque)
    assert np.all((f > 0) & (f < params.max_thrust))
    np.testing.assert_allclose(f @ alloc.T, np.c_[collective, torque], atol=1e-12)

    # Saturated: always inside [min, max]; roll/pitch kept over collective, collective over yaw.
    f = ctrl.mix(rng.uniform(-10.0, 60.0, 200), rng.normal(size=(200, 3)) * [3.0, 3.0, 0.5])
    assert np.all((f >= params.min_thrust) & (f <= params.max_thrust))
    roll = np.array([1.0, 0.0, 0.0])
    f = ctrl.mix(47.0, roll)  # collective near 4 x 12 N: give up thrust, keep roll
    np.testing.assert_allclose((alloc @ f)[1:], roll, atol=1e-12)
    assert (alloc @ f)[0] < 47.0
    big_yaw = np.array([0.5, 0.0, 1.0])
    f = ctrl.mix(20.0, big_yaw)  # 1 N m of yaw is out of reach: clip it, keep the rest
    wrench = alloc @ f
    np.testing.assert_allclose(wrench[:3], [20.0, 0.5, 0.0], atol=1e-12)
    assert 0 < wrench[3] < 1.0
    assert np.any(np.isclose(f, params.max_thrust) | np.isclose(f, params.min_thrust))
    # More roll/pitch than fits below a 20 N (5 N a rotor) collective: scaled down along the
    # commanded direction until the unloaded rotor sits at its minimum; the collective is kept
    # (not raised to make room: max_collective_boost = 0).
    f = ctrl.mix(20.0, [6.0, 3.0, 0.0])
    wrench = alloc @ f
    assert 0 < wrench[1] < 6.0
    assert wrench[1] / wrench[2] == pytest.approx(2.0, rel=1e-9)
    assert wrench[0] == pytest.approx(20.0, abs=1e-9)
    assert f.min() == pytest.approx(params.min_thrust.min(), abs=1e-9)
    # Near full thrust the collective comes down instead, to fit the whole rotor range.
    f = ctrl.mix(44.0, [6.0, 3.0, 0.0])
    wrench = alloc @ f
    assert wrench[0] < 44.0 and wrench[1] / wrench[2] == pytest.approx(2.0, rel=1e-9)
    assert np.ptp(f) == pytest.approx(np.min(params.max_thrust - params.min_thrust))


@pytest.mark.parametrize("boost", [0.0, 2.0, np.inf])
def test_saturated_mixer_raises_the_collective_at_most_the_boost(params, boost):
    """Applied collective <= max(command + max_collective_boost, collective_floor) (default half
    the weight). An unbounded boost (the old mixer, "airmode") raises 17 N to the 24 N mid-range."""
    ctrl = SlidingModeFlightController(params, max_collective_boost=boost)
    alloc = params.allocation
    rng = np.random.default_rng(3)
    collective = np.r_[rng.uniform(-5.0, 60.0, 300), np.full(100, params.mass * params.gravity)]
    torque = rng.normal(size=(400, 3)) * [3.0, 3.0, 0.3]
    f = ctrl.mix(collective, torque)
    assert np.all((f >= params.min_thrust) & (f <= params.max_thrust))
    applied = f @ alloc[0]
    saturated = np.any((f == params.min_thrust) | (f == params.max_thrust), axis=1)
    assert saturated.sum() > 100  # the bound is exercised
    if np.isfinite(boost):
        floor = ctrl.collective_floor
        assert floor == pytest.approx(0.5 * params.mass * params.gravity)
        assert np.all(applied <= np.maximum(collective + boost, floor) + 1e-9)
        assert (applied > np.maximum(collective, floor) + 1e-6).any() == (boost > 0)
        assert (applied > collective + 1e-6).any()  # below the floor it does raise
    # Hover collective, roll/pitch wider than the 4.2 N below hover on each rotor.
    hover = params.mass * params.gravity
    wrench = alloc @ ctrl.mix(hover, [4.0, -2.0, 0.0])
    assert wrench[0] == pytest.approx(min(hover + boost, 24.0), abs=1e-4)  # 24 N: mid-range
    assert wrench[1] / wrench[2] == pytest.approx(-2.0, rel=1e-9)


def test_mixer_gives_worlds_that_fit_their_exact_thrusts_in_a_saturated_batch(params):
    """A world that fits only thanks to its yaw torque (roll/pitch alone would take rotor 1 below
    0 N) is exact whether mixed alone or next to a saturated world."""
    ctrl = SlidingModeFlightController(params)
    collective, torque = np.array([4.0, 20.0]), np.array([[0.4, 0.4, -0.02], [6.0, 3.0, 0.0]])
    alone = ctrl.mix(collective[0], torque[0])
    np.testing.assert_allclose(params.allocation @ alone, np.r_[4.0, torque[0]], atol=1e-12)
    batched = ctrl.mix(collective, torque)
    np.testing.assert_array_equal(batched[0], alone)
    np.testing.assert_array_equal(batched[1], ctrl.mix(collective[1], torque[1]))


def test_mixer_module_is_the_controllers_mixer(params):
    # the standalone Mixer, built from the model's parameters, is what the controller mixes with
    ctrl = SlidingModeFlightController(params, max_collective_boost=1.0)
    mixer = Mixer(params.allocation, params.min_thrust, params.max_thrust,
                  max_collective_boost=1.0, collective_floor=ctrl.collective_floor)
    rng = np.random.default_rng(5)
    collective, torque = rng.uniform(0.0, 50.0, 64), rng.normal(size=(64, 3)) * [3.0, 3.0, 0.5]
    np.testing.assert_array_equal(mixer(collective, torque), ctrl.mix(collective, torque))
    with pytest.raises(ValueError, match="centre of mass inside the rotor polygon"):
        off_centre = dataclasses.replace(params, rotor_positions=params.rotor_positions + [1, 0, 0])
        Mixer(off_centre.allocation, params.min_thrust, params.max_thrust,
              max_collective_boost=0.0, collective_floor=0.0)


def test_named_inputs_tile_the_buffer_in_call_order():
    # the controller's one input buffer: every argument of __call__ has its own columns
    from aecom_gym.control import flight

    cols = [flight._COLUMNS[name] for name, _ in flight._FIELDS]
    assert [c.start for c in cols] == [0] + [c.stop for c in cols[:-1]]
    params = list(inspect.signature(SlidingModeFlightController.__call__).parameters)[1:9]
    assert params == list(flight._ARGUMENTS) and sorted(params) == sorted(flight._COLUMNS)


def test_mass_adaptation_uses_the_vertical_channel_only(params):
    """m_hat' = -lambda S_z phi_z: horizontal errors leave the estimate alone."""
    ctrl = SlidingModeFlightController(params)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    p, v = HOVER + [0.3, -0.2, 0.0], np.array([0.4, 0.5, 0.0])  # S_xy != 0, S_z = 0
    ctrl(p, v, level, np.zeros(3), HOVER, [-0.3, 0.2, 0.0], dt=CONTROL_DT)
    assert ctrl.mass_estimate == params.mass
    v[2] = -0.1  # sinking: S_z = -0.1, phi_z = g + k_z 0.1
    ctrl(p, v, level, np.zeros(3), HOVER, dt=CONTROL_DT)
    s_z, phi_z = -0.1, params.gravity + ctrl.k_pos[2] * 0.1
    expected = params.mass - CONTROL_DT * ctrl.adaptation_rate * s_z * phi_z
    assert ctrl.mass_estimate == pytest.approx(expected, rel=0, abs=1e-12)


@pytest.mark.parametrize(("roll_deg", "max_loss"), [(90.0, 0.8), (120.0, 1.3)])
def test_recovers_from_a_large_attitude_error(model, params, roll_deg, max_loss):
    """Released at 3 m rolled 90 / 120 deg: level and back on the set point within 3 s, height
    lost 0.50 / 0.94 m (measured). The commanded collective U . (R e3) is near 0 then; the
    collective floor keeps roll authority (collective_floor=0: 2.8 m lost at 90 deg, 120 deg
    ends upside down)."""
    ctrl = SlidingModeFlightController(params)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    target = np.array([0.0, 0.0, 3.0])
    half = np.radians(roll_deg) / 2
    data.qpos[0:7] = [*target, np.cos(half), np.sin(half), 0.0, 0.0]
    rotors = [model.actuator(f"rotor_{i}").id for i in range(1, 5)]
    substeps = round(CONTROL_DT / model.opt.timestep)
    lowest = target[2]
    for _ in range(300):
        data.ctrl[rotors] = ctrl(
            data.qpos[0:3], data.qvel[0:3], data.qpos[3:7], data.qvel[3:6], target, dt=CONTROL_DT
        )
        mujoco.mj_step(model, data, nstep=substeps)
        lowest = min(lowest, data.qpos[2])
    assert target[2] - lowest < max_loss
    assert data.xmat[model.body("uav").id][8] > np.cos(np.radians(5.0))
    assert np.linalg.norm(data.qpos[0:3] - target) < 0.1


def _explore(env_id, seed, axes, seconds=15.0):
    """Random set-point offsets (a policy exploring arm+setpoint mode): the commanded offset jumps
    every 20 ms, the env slews the set point at 0.5 m/s per axis. Returns (steps, terminated,
    altitude error relative to the set point (m) per step)."""
    kwargs = {} if "grasp" in env_id else {"action_mode": "arm+setpoint"}
    env = gym.make(env_id, max_episode_steps=10**6, **kwargs)
    env.reset(seed=seed)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    n = env.action_space.shape[0]
    mask = np.r_[axes, np.zeros(n - 3)]
    dz = []
    for _ in range(round(seconds / u.dt)):
        _, _, term, _, _ = env.step((rng.uniform(-1.0, 1.0, n) * mask).astype(np.float32))
        dz.append(u.data.qpos[2] - (u.setpoint + u.setpoint_offset)[0, 2])
        if term:
            break
    env.close()
    return len(dz), term, np.asarray(dz)


@pytest.mark.parametrize("seed", [0, 1, 11])
@pytest.mark.parametrize("env_id", ["AeCoM/aerial-grasp-v0", "AeCoM/hover-bend-v0"])
def test_random_setpoint_exploration_holds_altitude(env_id, seed):
    """15 s of random x/y/z set-point offsets: no termination, within 0.3 m of the set point's
    altitude (measured: at most 0.17 m over 12 seeds; the mixer that raised the collective to
    make room for roll/pitch flew away, 3 m above the set point within 2 s, at ~2 m/s)."""
    steps, term, dz = _explore(env_id, seed, axes=(1, 1, 1))
    assert not term, f"terminated after {steps} steps, altitude error {dz[-1]:.2f} m"
    assert np.abs(dz).max() < 0.3, f"altitude error up to {np.abs(dz).max():.3f} m"


@pytest.mark.parametrize("env_id", ["AeCoM/aerial-grasp-v0", "AeCoM/hover-bend-v0"])
def test_horizontal_exploration_does_not_bias_the_altitude(env_id):
    """Random x/y offsets only (the reported repro): mean altitude error within 1.5 cm (measured
    |mean| <= 4 mm, peak 9 cm). With the full-vector mass law the horizontal velocity error drove
    the estimate up and held the UAV 7 cm high on average."""
    steps, term, dz = _explore(env_id, 11, axes=(1, 1, 0))
    assert not term and steps == 750
    assert abs(dz.mean()) < 0.015, f"mean altitude error {dz.mean() * 1000:.1f} mm"
    assert np.abs(dz).max() < 0.15


def test_rate_law_cancels_the_gyroscopic_torque(params):
    """tau = w x (J w) - c_rate (w - w_cmd), checked through the (unsaturated) mixer."""
    ctrl = SlidingModeFlightController(params)
    alloc, inertia = params.allocation, params.inertia
    w = np.array([1.5, -2.0, 3.0])
    on_target = alloc @ ctrl.rates_to_thrusts(20.0, w, w)
    np.testing.assert_allclose(on_target, np.r_[20.0, np.cross(w, inertia @ w)], atol=1e-12)
    cmd = w + [0.1, -0.2, 0.05]
    off_target = alloc @ ctrl.rates_to_thrusts(20.0, cmd, w)
    np.testing.assert_allclose(off_target[1:] - on_target[1:], ctrl.c_rate * (cmd - w), atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_ctbr_rate_loop_tracks_a_rate_step(model, params, axis):
    """A body-rate step from hover (1 rad/s roll or pitch, 0.5 rad/s yaw), collective = weight:
    overshoot below 10 % (measured 6 % roll/pitch, 2 % yaw), within 10 % of the command from
    0.25 s after the step on (measured 0.15 s / 0.19 s), no steady error."""
    ctrl = SlidingModeFlightController(params)
    command = np.zeros(3)
    command[axis] = 1.0 if axis < 2 else 0.5
    weight, t_step = params.mass * params.gravity, 0.05
    log = _fly(
        ctrl, model, 0.6, None, rates=lambda t: (weight, command if t >= t_step else np.zeros(3))
    )
    rate = log["omega"][:, axis] / command[axis]
    assert rate.max() < 1.1
    np.testing.assert_allclose(rate[log["t"] >= t_step + 0.25], 1.0, atol=0.1)
    assert rate[-10:].mean() == pytest.approx(1.0, abs=0.03)
    others = np.delete(log["omega"], axis, axis=1)
    assert np.abs(others).max() < 0.1 * command[axis]


@pytest.mark.parametrize("name", ["position", "velocity", "quaternion", "angular_velocity",
                                  "position_ref", "velocity_ref", "acceleration_ref", "yaw_ref"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_raises_naming_it(params, name, bad):
    ctrl = SlidingModeFlightController(params)
    args = {"position": HOVER, "velocity": np.zeros(3), "quaternion": np.array([1.0, 0, 0, 0]),
            "angular_velocity": np.zeros(3), "position_ref": HOVER, "velocity_ref": np.zeros(3),
            "acceleration_ref": np.zeros(3), "yaw_ref": 0.0}
    args[name] = np.where(np.arange(np.size(args[name])) == 0, bad, args[name]).reshape(
        np.shape(args[name])
    )
    with pytest.raises(ValueError, match=name):
        ctrl(**args, dt=CONTROL_DT)
    assert ctrl.mass_estimate == params.mass  # a rejected call leaves the state alone
    with pytest.raises(ValueError, match="rates_cmd"):
        ctrl.rates_to_thrusts(15.0, [0.0, bad, 0.0], np.zeros(3))
    with pytest.raises(ValueError, match="torque"):
        ctrl.mix(15.0, [bad, 0.0, 0.0])


def test_bad_shapes_and_dt_raise(params):
    for bad in (
        {"max_collective_boost": -1.0},
        {"max_collective_boost": np.nan},
        {"collective_floor": params.mass * params.gravity},
        {"collective_floor": -1.0},
    ):
        with pytest.raises(ValueError, match=next(iter(bad))):
            SlidingModeFlightController(params, **bad)
    ctrl = SlidingModeFlightController(params)
    q = np.array([1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="quaternion"):
        ctrl(HOVER, np.zeros(3), q[:3], np.zeros(3), HOVER, dt=CONTROL_DT)
    with pytest.raises(ValueError, match="dt"):
        ctrl(HOVER, np.zeros(3), q, np.zeros(3), HOVER, dt=0.0)
    ctrl(np.tile(HOVER, (2, 1)), np.zeros(3), q, np.zeros(3), HOVER, dt=CONTROL_DT)
    with pytest.raises(ValueError, match="reset"):
        ctrl(np.tile(HOVER, (3, 1)), np.zeros(3), q, np.zeros(3), HOVER, dt=CONTROL_DT)
    with pytest.raises(ValueError, match=r"rates_cmd must have shape \(3,\) or \(2, 3\)"):
        ctrl.rates_to_thrusts(np.full(2, 15.0), np.zeros(4), np.zeros((2, 3)))


def _kernel_outputs(params):
    """Thrusts and mass estimates of a few ticks through every kernel (flight tick, rate loop,
    mixer; saturated and exact rows, tilt limit), as one vector."""
    rng = np.random.default_rng(7)
    n, ctrl, out = 6, SlidingModeFlightController(params), []
    for _ in range(3):
        p, v, q, w = _random_states(n, rng)
        out += [ctrl(p, v, q, w, HOVER, 0.0, 0.1, rng.uniform(-3, 3, n), dt=CONTROL_DT),
                ctrl.mass_estimate]
    out.append(ctrl.rates_to_thrusts(rng.uniform(0, 50, n), rng.normal(size=(n, 3)),
                                     rng.normal(size=(n, 3)) * 3.0))
    out.append(ctrl.mix(rng.uniform(-10, 60, n), rng.normal(size=(n, 3)) * [3.0, 3.0, 0.5]))
    return np.concatenate([np.ravel(x) for x in out])


def test_kernels_run_the_same_code_as_python(params, tmp_path):
    """NUMBA_DISABLE_JIT=1 runs the kernels' source as Python; the compiled code computes the
    same numbers (to rounding: the interpreter and LLVM may evaluate libm calls differently)."""
    from aecom_gym.control import kernels

    path = tmp_path / "interpreted.npy"
    code = ("import numpy as np; from aecom_gym.control import FlightParams, kernels\n"
            "from aecom_gym.model import load_model\n"
            "from tests.test_flight_controller import _kernel_outputs\n"
            "assert not hasattr(kernels.flight_tick, 'py_func')  # plain Python\n"
            f"np.save({str(path)!r}, _kernel_outputs(FlightParams.from_model(load_model())))\n")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    compiled, first_tick = _kernel_outputs(params), slice(0, 24)
    if os.environ.get("NUMBA_DISABLE_JIT", "0") == "0":
        assert hasattr(kernels.flight_tick, "py_func")  # this process ran the compiled code
    assert np.any(compiled[first_tick] == 0)  # both mixer paths ran
    np.testing.assert_allclose(np.load(path), compiled, rtol=0, atol=1e-12)
