"""The sensor model: MPU9250 errors, the Mahony filter, a flight controller on measured state."""

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym
from aecom_gym import SensorNoise
from aecom_gym import kinematics as kin
from aecom_gym.envs import imu
from aecom_gym.envs.config import NO_SENSOR_NOISE
from aecom_gym.envs.sensing import SensorModel, TrueSignals

HOVER = "AeCoM/hover-bend-v0"
STRAIGHT = [(0.0, 0.0)]


def imu_pcc_errors(seed, steps=150, **kwargs):
    """(steps,) mm: the IMU-PCC tip estimate against the true tip, zero action, hovering."""
    env = gym.make(HOVER, domain_randomization=False, target_sequence=STRAIGHT, **kwargs)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        *_, info = env.step(np.zeros(4, np.float32))
        out.append(1e3 * np.linalg.norm(info["tip_pos_imu_pcc"] - info["tip_pos_true"]))
    return np.array(out)


def test_imu_error_persists_within_an_episode_and_differs_between_episodes():
    """A real IMU's attitude error is mostly a per-episode offset (turn-on biases, mounting):
    the episodes' mean errors spread by well over 0.3 mm, while within an episode the first
    and second halves agree much better than episodes do."""
    runs = np.array([imu_pcc_errors(seed)[30:] for seed in range(10)])
    means = runs.mean(axis=1)
    assert means.std() > 0.3
    halves = np.abs(runs[:, :60].mean(axis=1) - runs[:, 60:].mean(axis=1))
    assert np.median(halves) < 0.5 * means.std()


def test_exact_sensors_are_exact():
    """``sensor_noise=False``: the IMU attitude is the true tip attitude, the filter is off and
    the flight controller flies on the true state (no latency)."""
    env = gym.make(HOVER, sensor_noise=False, domain_randomization=False)
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    sensors = u.physics.sensordata[0]
    true_quat = sensors[u.robot.ids.sensor["imu_tip_quat"]]
    body_quat = sensors[u.robot.ids.sensor["imu_body_quat"]]  # MuJoCo's, as the IMU's
    base = kin.quat_multiply(body_quat, kin.mat_to_quat(
        u.robot.mount_transform()[:3, :3]))
    relative = kin.quat_multiply(kin.quat_conjugate(base), true_quat)
    relative *= np.sign(relative[0])
    np.testing.assert_allclose(obs[u.obs_layout["tip_attitude"]], relative, atol=1e-6)
    assert u.sensors.state.mocap.shape[1] == 1  # no latency


def rotation_vector_quat(v):
    """(..., 4) unit quaternions of rotation vectors ``v`` (..., 3) rad (a reference)."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = v / np.where(angle > 0, angle, 1.0)
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def test_mahony_with_exact_readings_and_no_correction_is_the_exact_attitude():
    rng = np.random.default_rng(0)
    st = imu.ImuState.zeros(3)
    q = kin.mat_to_quat(np.eye(3))[None].repeat(3, axis=0)
    st.attitude[:] = q
    for _ in range(50):
        rate = rng.normal(0, 1.0, (3, 3))
        q = kin.quat_multiply_unchecked(q, rotation_vector_quat(rate * 0.02))
        imu.mahony(st, rate, rng.normal(0, 9.8, (3, 3)), 0.02, kp=0.0, ki=0.0)
    np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", st.attitude, q)), 1.0, atol=1e-9)


def test_filter_error_grows_under_acceleration():
    """The filter takes specific force for gravity: while the arm swings, the attitude error
    is larger than at rest."""
    def mean_attitude_error(action_scale):
        # exact readings, the filter on: its error is the acceleration it takes for gravity
        exact_but_fused = dataclasses.replace(NO_SENSOR_NOISE, imu_fusion=True,
                                              fusion_kp=1.0, fusion_ki=0.05)
        env = gym.make(HOVER, domain_randomization=False, target_sequence=STRAIGHT,
                       sensor_noise=exact_but_fused)
        env.reset(seed=1)
        u, errors = env.unwrapped, []
        for t in range(150):
            a = action_scale * np.sign(np.sin(2 * np.pi * t / 25)) * np.array([1, 0, -1, 0])
            env.step(a.astype(np.float32))
            true_quat = u.physics.sensordata[0, u.robot.ids.sensor["imu_tip_quat"]]
            est = u.sensors.tip.attitude[0]
            errors.append(2 * np.arccos(min(1.0, abs(float(est @ true_quat)))))
        return np.mean(errors[50:])

    assert mean_attitude_error(0.3) > 5 * mean_attitude_error(0.0)


def test_motion_capture_noise_moves_the_robot():
    """The built-in flight controller flies on motion capture: 2 cm of noise moves the UAV."""
    def hover_rms(std):
        env = gym.make(HOVER, domain_randomization=False, target_sequence=STRAIGHT,
                       sensor_noise=SensorNoise(uav_position_std=std))
        env.reset(seed=0)
        err = []
        for _ in range(250):
            *_, info = env.step(np.zeros(4, np.float32))
            err.append(info["uav_position"] - info["setpoint"])
        return np.sqrt(np.mean(np.sum(np.square(err), axis=1)))

    assert hover_rms(0.02) > 2 * hover_rms(0.0)


def test_turn_on_errors_are_drawn_per_episode_and_fixed_within():
    env = gym.make(HOVER)
    u = env.unwrapped
    env.reset(seed=0)
    first = dataclasses.replace(u.sensors.tip).gyro_gain.copy()
    env.step(np.zeros(4, np.float32))
    np.testing.assert_array_equal(u.sensors.tip.gyro_gain, first)  # fixed in the episode
    env.reset()
    assert not np.array_equal(u.sensors.tip.gyro_gain, first)  # a new draw per episode
    scale = np.diag(u.sensors.tip.gyro_gain[0])
    assert np.all(np.abs(scale - 1) < 0.06)  # +-3 % (3 sigma) and the small misalignment


@pytest.mark.parametrize("name,value", [("imu_gyro_std", 0.01 * np.pi / 180 / np.sqrt(0.04)),
                                        ("imu_accel_std", 300e-6 * 9.81 / np.sqrt(0.04))])
def test_white_noise_defaults_are_the_datasheet_densities_at_50_hz(name, value):
    assert getattr(SensorNoise(), name) == pytest.approx(value)


def test_no_sensor_noise_switches_every_error_off():
    for f in dataclasses.fields(NO_SENSOR_NOISE):
        value = getattr(NO_SENSOR_NOISE, f.name)
        assert value in (0, 0.0, False), f.name
    assert aecom_gym.SensorNoise is SensorNoise


ROOT = Path(__file__).resolve().parent.parent
SIGNALS = [f.name for f in dataclasses.fields(TrueSignals)]


def record_signals(path, steps=8):
    """Save a hovering env's true signals of ``steps`` + 2 control steps to ``path`` (npz)."""
    env = gym.make(HOVER)
    env.reset(seed=0)
    plant, out = env.unwrapped.plant, {k: [] for k in SIGNALS}
    for _ in range(steps + 2):
        env.step(env.action_space.sample())
        s = plant.true_signals(plant.tensions())
        for k in SIGNALS:
            out[k].append(getattr(s, k)[0].copy())
    np.savez(path, **{k: np.array(v) for k, v in out.items()})


def replay_sensors(path, worlds=(0, 1, 2), fusion=True):
    """Readings, flight inputs and final sensor states of a ``SensorModel`` of len(worlds)
    worlds fed the signals ``record_signals`` saved, world k from step t + ``worlds[k]``, as
    column views of one array as the plant hands them over; name -> array."""
    with np.load(path) as f:
        rec = {k: f[k] for k in SIGNALS}
    noise = dataclasses.replace(SensorNoise(), imu_fusion=fusion, mocap_latency_steps=2)
    sm = SensorModel(noise, 0.02, 0.01, 4096, len(worlds), flight_ticks=2)
    for i, w in enumerate(worlds):
        sm.rngs[i] = np.random.default_rng(w)
        sm.turn_on(i, sm.rngs[i])

    def signals(t):
        wide = np.concatenate([rec[k][[t + w for w in worlds]] for k in SIGNALS], axis=1)
        ends = np.cumsum([rec[k].shape[1] for k in SIGNALS])
        return TrueSignals(**{k: wide[:, end - rec[k].shape[1]:end]
                              for k, end in zip(SIGNALS, ends, strict=True)})

    sm.start(np.arange(len(worlds)), signals(0))
    out = {}
    for t in range(len(rec["tip_quat"]) - 2):
        s = signals(t)
        for k, v in vars(sm.read(s)).items():
            out[f"{t}/{k}"] = v.copy()
        for tick in range(2):
            flight = sm.flight_inputs(s.uav_position, s.uav_velocity, s.body_quat, s.body_gyro,
                                      tick)
            for k, v in enumerate(flight):
                out[f"{t}/flight{tick}/{k}"] = v.copy()
    for owner, st in sm.states().items():
        out.update({f"{owner}/{k}": v.copy() for k, v in st.save(np.arange(len(worlds))).items()})
    return out


@pytest.fixture(scope="module")
def signals_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sensing") / "signals.npz"
    record_signals(path)
    return path


@pytest.mark.parametrize("fusion", [True, False])
def test_sensor_kernels_compiled_equal_their_python_source(signals_file, tmp_path, fusion):
    """One code path: the kernels run as plain Python (``NUMBA_DISABLE_JIT=1``, in a fresh
    process) give the compiled readings, flight inputs and states to rounding."""
    out = tmp_path / "python.npz"
    code = ("import numpy as np; from aecom_gym.envs import sensing_kernels as k; "
            "assert type(k.read_worlds).__name__ == 'function', 'compiled'; "
            "from tests.test_sensing import replay_sensors; "
            f"np.savez({str(out)!r}, **replay_sensors({str(signals_file)!r}, fusion={fusion}))")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True,
                   env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    compiled = replay_sensors(signals_file, fusion=fusion)
    with np.load(out) as python:
        assert sorted(python.files) == sorted(compiled)
        for k, v in compiled.items():
            np.testing.assert_allclose(python[k], v, rtol=1e-12, atol=1e-12, err_msg=k)


def test_a_worlds_readings_do_not_depend_on_the_others(signals_file):
    """Three worlds read together equal each read alone, bit for bit."""
    together = replay_sensors(signals_file, worlds=(0, 1, 2))
    for i, w in enumerate((0, 1, 2)):
        alone = replay_sensors(signals_file, worlds=(w,))
        for k, v in alone.items():
            np.testing.assert_array_equal(together[k][i], v[0], err_msg=f"{k} world {w}")


def test_flight_inputs_into_a_wider_buffer_fill_its_first_columns_as_fresh_ones():
    """The sim plant hands the flight controller's input buffer as ``out``: the flight
    readings land in its first columns, the same numbers as a fresh array, the rest untouched;
    an ``out`` too narrow or of other worlds is refused."""
    n = 2
    made = []
    for _ in range(2):
        sm = SensorModel(SensorNoise(), 0.02, 0.01, 4096, n)
        for w in range(n):
            sm.rngs[w] = np.random.default_rng(w)
            sm.turn_on(w, sm.rngs[w])
        made.append(sm)
    rng = np.random.default_rng(1)
    for sm in made:
        sm.state.flight_noise[:] = rng.normal(size=sm.state.flight_noise.shape)
    args = (np.ones((n, 3)), np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)),
            np.full((n, 3), 0.1), 0)
    fresh = np.concatenate(made[0].flight_inputs(*args), axis=1)
    made[1].state.flight_noise[:] = made[0].state.flight_noise
    wide = np.full((n, 20), 7.0)
    views = made[1].flight_inputs(*args, out=wide)
    np.testing.assert_array_equal(wide[:, :13], fresh)
    assert (wide[:, 13:] == 7.0).all()
    assert all(np.shares_memory(v, wide) for v in views)
    for bad in (np.empty((n, 12)), np.empty((n + 1, 20))):
        with pytest.raises(ValueError, match="out must be"):
            made[1].flight_inputs(*args, out=bad)


def test_true_signals_are_the_plants_buffers_and_sanitize_copies_them_finite():
    """``SimPlant.true_signals`` refills the same arrays each call from the physics (no copy
    per step), and with ``sanitize`` hands fresh, finite copies instead, the zero quaternion
    of a blown-up IMU made the identity, leaving its own buffers as the physics left them."""
    env = gym.make(HOVER)
    env.reset(seed=0)
    plant = env.unwrapped.plant
    ids, d = plant.robot.ids, env.unwrapped.data
    first = plant.true_signals(plant.tensions())
    tip = first.tip_quat.copy()
    env.step(env.action_space.sample())
    again = plant.true_signals(plant.tensions())
    assert all(getattr(again, k) is getattr(first, k) for k in SIGNALS if k != "tension")
    np.testing.assert_array_equal(again.tip_quat[0], d.sensordata[ids.sensor["imu_tip_quat"]])
    np.testing.assert_array_equal(again.spool[0], d.qpos[ids.spool_qpos])
    assert not np.array_equal(again.tip_quat, tip)  # refilled, from the new state

    d.sensordata[ids.sensor["imu_tip_quat"]] = 0.0  # a blown-up world: a zero quaternion
    d.sensordata[ids.sensor["imu_body_gyro"]] = np.nan
    clean = plant.true_signals(plant.tensions(), sanitize=True)
    assert all(np.isfinite(getattr(clean, k)).all() for k in SIGNALS)
    np.testing.assert_array_equal(clean.tip_quat[0], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(clean.body_gyro[0], [0.0, 0.0, 0.0])
    assert clean.tip_quat is not first.tip_quat and np.isnan(first.body_gyro).all()
