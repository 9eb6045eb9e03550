"""Contracts of the UAV flight controller (aecom_gym.control.flight) on the real MuJoCo model.

The closed-loop tests fly ``assets/`` AeCoM with the controller at 100 Hz (physics at the model's
1 ms timestep, rotor commands held for 10 substeps), motor lag included, the arm either held at the
keyframe or bending back and forth through its tendon servos.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from aecom_gym.control import FlightParams, SlidingModeFlightController
from aecom_gym.model import load_model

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
            thrust = controller(
                data.qpos[0:3],
                data.qvel[0:3],
                data.qpos[3:7],
                data.qvel[3:6],
                reference(t),
                dt=CONTROL_DT,
            )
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
    return (
        rng.normal(size=(n, 3)) * 0.3 + HOVER,
        rng.normal(size=(n, 3)),
        q / np.linalg.norm(q, axis=1, keepdims=True),
        rng.normal(size=(n, 3)) * 2.0,
    )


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
        ctrl(
            p,
            np.zeros((3, 3)),
            np.tile([1.0, 0, 0, 0], (3, 1)),
            np.zeros((3, 3)),
            HOVER,
            dt=CONTROL_DT,
        )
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
    # More roll/pitch than the rotors can give: scaled down along the commanded direction, to
    # the full rotor range (the collective is then whatever that leaves).
    f = ctrl.mix(20.0, [6.0, 3.0, 0.0])
    wrench = alloc @ f
    assert 0 < wrench[1] < 6.0
    assert wrench[1] / wrench[2] == pytest.approx(2.0, rel=1e-9)
    assert np.ptp(f) == pytest.approx(np.min(params.max_thrust - params.min_thrust))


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


@pytest.mark.parametrize(
    "name",
    [
        "position",
        "velocity",
        "quaternion",
        "angular_velocity",
        "position_ref",
        "velocity_ref",
        "acceleration_ref",
        "yaw_ref",
    ],
)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_raises_naming_it(params, name, bad):
    ctrl = SlidingModeFlightController(params)
    args = {
        "position": HOVER,
        "velocity": np.zeros(3),
        "quaternion": np.array([1.0, 0, 0, 0]),
        "angular_velocity": np.zeros(3),
        "position_ref": HOVER,
        "velocity_ref": np.zeros(3),
        "acceleration_ref": np.zeros(3),
        "yaw_ref": 0.0,
    }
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
    ctrl = SlidingModeFlightController(params)
    q = np.array([1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="quaternion"):
        ctrl(HOVER, np.zeros(3), q[:3], np.zeros(3), HOVER, dt=CONTROL_DT)
    with pytest.raises(ValueError, match="dt"):
        ctrl(HOVER, np.zeros(3), q, np.zeros(3), HOVER, dt=0.0)
    ctrl(np.tile(HOVER, (2, 1)), np.zeros(3), q, np.zeros(3), HOVER, dt=CONTROL_DT)
    with pytest.raises(ValueError, match="reset"):
        ctrl(np.tile(HOVER, (3, 1)), np.zeros(3), q, np.zeros(3), HOVER, dt=CONTROL_DT)
