"""The compiled per-step kernels (aecom_gym.kernels): one code path, checked against its source.

- Under ``NUMBA_DISABLE_JIT=1`` the same functions run as Python; an env's rollout then
  equals the compiled one to rounding.
- Each kernel agrees with the numpy function it computes in scalar form, or with the closed
  form it states.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from aecom_gym import friction, tendons
from aecom_gym import kinematics as kin
from aecom_gym.envs import health
from aecom_gym.kernels import quat
from aecom_gym.kinematics import kernels as kin_kernels
from aecom_gym.tasks import rewards
from aecom_gym.tasks.estimate import arm_estimates

ROOT = Path(__file__).resolve().parents[1]

_ROLLOUT = r"""
import json, sys
import gymnasium as gym, numpy as np
import aecom_gym
out = {}
for env_id, kwargs in (("AeCoM/hover-bend-v0", {}), ("AeCoM/aerial-grasp-v0", {}),
                       ("AeCoM/circle-trace-v0", {"action_mode": "ctbr"})):
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=2)
    rows = [obs.tolist()]
    rewards = []
    for _ in range(12):
        obs, r, term, trunc, info = env.step(
            rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        rows.append(obs.tolist())
        rewards.append(r)
    out[env_id] = {"obs": rows, "reward": rewards, "tension": info["tension"].tolist()}
print(json.dumps(out))
"""


def _rollouts(disable_jit: bool) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("NUMBA_DISABLE_JIT", None)
    if disable_jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    done = subprocess.run([sys.executable, "-c", _ROLLOUT], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_disabled_jit_runs_the_same_code_as_python():
    compiled, python = _rollouts(False), _rollouts(True)
    assert compiled.keys() == python.keys()
    for env_id in compiled:
        for name in ("obs", "reward", "tension"):
            a, b = np.asarray(compiled[env_id][name]), np.asarray(python[env_id][name])
            # float32 observations: a last-bit flip of a float64 shows as one float32 ulp
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7, err_msg=f"{env_id} {name}")


def test_kernels_are_compiled():
    for fn in (arm_estimates, health.runaway, health.crashed, rewards.tracking_reward,
               quat.quat_mul, kin_kernels.pcc_tip_position, friction.capstan_refresh):
        assert isinstance(fn, numba.core.registry.CPUDispatcher), fn


def test_arm_estimates_equal_the_numpy_estimators():
    rng = np.random.default_rng(0)
    n = 16
    uav_quat = rng.normal(size=(n, 4))
    uav_quat /= np.linalg.norm(uav_quat, axis=1, keepdims=True)
    uav_position = rng.normal(size=(n, 3))
    imu_quat = rng.normal(size=(n, 4))
    imu_quat /= np.linalg.norm(imu_quat, axis=1, keepdims=True)
    servo = rng.uniform(-3, 3, (n, 4))
    servo[0] = 0.0  # a straight arm: the Taylor branch and beta = 0
    T_U_Sb = np.eye(4)
    T_U_Sb[:3, :3] = kin.quat_to_mat(np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm(
        [0.9, 0.1, -0.2, 0.3]))
    T_U_Sb[:3, 3] = [0.01, -0.02, -0.05]
    mount = kin.ArmMount.from_transform(T_U_Sb)
    spool_r, routing_r, length = 0.01, 0.012, 0.25
    out = [np.empty((n, k)) for k in (2, 2, 4, 3, 3, 3)]
    no_error = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 3))
    arm_estimates(uav_quat, uav_position, imu_quat, servo, mount.q_U_Sb, mount.p_Sb_U,
                  *no_error, spool_r, routing_r, length, *out)
    pcc_tendon, pcc_imu, tip_quat, tip_base, tip_imu, tip_tendon = out
    T_W_U = np.tile(np.eye(4), (n, 1, 1))
    T_W_U[:, :3, :3] = kin.quat_to_mat(uav_quat)
    T_W_U[:, :3, 3] = uav_position
    p_imu, _ = kin.imu_pcc_tip_pose(kin.quat_to_mat(imu_quat), length, T_W_U, T_U_Sb)
    p_ten, _ = kin.tendon_pcc_tip_pose(-spool_r * servo, routing_r, length, T_W_U, T_U_Sb)
    np.testing.assert_allclose(tip_imu, p_imu, atol=1e-12)
    np.testing.assert_allclose(tip_tendon, p_ten, atol=1e-12)
    a, b = kin.pcc_from_tendons(-spool_r * servo, routing_r)
    np.testing.assert_allclose(pcc_tendon, kin.pcc_features(a, b), atol=1e-12)
    assert (tip_quat[:, 0] >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(tip_quat, axis=1), 1.0, atol=1e-12)
    q_W_Sb = kin.quat_multiply(uav_quat, mount.q_U_Sb)
    R_rel = np.swapaxes(kin.quat_to_mat(q_W_Sb), 1, 2) @ kin.quat_to_mat(imu_quat)
    a, b = kin.pcc_from_rotation(R_rel)
    np.testing.assert_allclose(pcc_imu, kin.pcc_features(a, b), atol=1e-9)
    np.testing.assert_allclose(tip_base, kin.pcc_tip_position(a, b, length), atol=1e-9)


@pytest.mark.parametrize("alpha", [0.0, 1e-5, 5e-3, 0.3, 2.0])
def test_pcc_tip_position_kernel_matches_numpy(alpha):
    out = np.empty(3)
    beta = 0.7
    kin_kernels.pcc_tip_position(alpha, np.cos(beta), np.sin(beta), 0.25, out)
    np.testing.assert_allclose(out, kin.pcc_tip_position(alpha, beta, 0.25), atol=1e-15)


def test_runaway_flags_nan_speed_range_and_new_warnings():
    qpos, qvel = np.zeros((5, 3)), np.zeros((5, 2))
    qvel[1, 0] = 2e3
    qpos[2, 1] = 5.0
    qvel[3, 1] = np.nan
    warnings = np.zeros((5, 8), dtype=np.int32)
    warnings[4, 3] = 2  # world 4 raised a warning since its reset; world 0 had one before
    warnings[0, 1] = 1
    warnings0 = np.array([1, 0, 0, 0, 1])
    out = np.empty(5, dtype=bool)
    count = health.runaway(qpos, qvel, np.array([1]), np.array([-1.0]), np.array([1.0]),
                           warnings, warnings0, out)
    assert out.tolist() == [False, True, True, True, True]
    assert count == 4


def test_rope_tensions_are_the_rope_law_with_nan_kept():
    rng = np.random.default_rng(3)
    lengths = rng.uniform(0.2, 0.3, (3, 7))
    lengths[2, 5] = np.nan  # a diverged world's tendon
    ropes, rest = np.array([1, 2, 5, 6]), np.full(4, 0.25)
    k = rng.uniform(5e3, 2e4, (3, 4))
    out = np.empty((3, 4))
    tendons.rope_tensions(lengths, ropes, rest, k, out)
    expected = k * np.maximum(lengths[:, ropes] - rest, 0.0)  # the law, as numpy computes it
    np.testing.assert_array_equal(out, expected)  # bit for bit, NaN where numpy has NaN
    assert np.isnan(out[2, 2]) and (out == 0.0).any() and (out > 0.0).any()


def test_clip_finite_clips_in_place_and_flags_nan_and_inf():
    from aecom_gym.tasks.actions import clip_finite
    a = np.array([2.0, -3.0, 0.5, -0.0, 1.0])
    assert clip_finite(a)
    assert a.tolist() == [1.0, -1.0, 0.5, 0.0, 1.0] and np.signbit(a[3])
    for bad in (np.nan, np.inf, -np.inf):
        b = np.array([0.2, bad, 4.0])
        assert not clip_finite(b)


def test_shape_offset_bounds_speed_and_acceleration():
    from aecom_gym.tasks import setpoint as sp
    dt = 0.02
    # set-point channels first, then others the kernel must not read; 0.5 m at |a| = 1
    action = np.array([[0.6, -0.6, 0.0, 9.0], [0.02, 0.0, 0.0, -9.0]])
    command = 0.5 * action[:, :3]
    offset, rate = np.zeros((2, 3)), np.zeros((2, 3))
    rates = []
    for _ in range(200):
        before = rate.copy()
        sp.shape_offset(action, 0.5, offset, rate, dt)
        assert np.all(np.abs(rate - before) <= sp.SETPOINT_ACCEL * dt + 1e-15)
        rates.append(rate.copy())
    rates = np.array(rates)
    assert np.abs(rates).max() == pytest.approx(sp.SETPOINT_SPEED)  # the far command cruises
    np.testing.assert_allclose(offset, command, atol=1e-4)  # and both arrive
    assert np.abs(rates[:, 1]).max() < sp.SETPOINT_SPEED  # the near one never needs full speed


def test_crashed_conditions():
    tension = np.array([[1.0] * 4, [200.0, 0, 0, 0], [1.0] * 4, [1.0] * 4, [1.0] * 4])
    qpos = np.zeros((5, 7))
    qpos[:, 2] = 1.0
    qpos[2, 2] = 0.05  # below the clearance
    qpos[4, 0] = 5.0  # 5 m from the set point
    zz = np.array([1.0, 1.0, 1.0, 0.2, 1.0])  # world 3 tilted past 60 deg
    setpoint = np.zeros((5, 3))
    setpoint[:, 2] = 1.0
    out = np.empty(5, dtype=bool)
    health.crashed(tension, 100.0, qpos, 0, zz, setpoint, 0.1, 0.5, 3.0, out)
    assert out.tolist() == [False, True, True, True, True]
    health.crashed(tension, 100.0, qpos, -1, zz, setpoint, 0.1, 0.5, 3.0, out)
    assert out.tolist() == [False, True, False, False, False]  # the bench: the load only


def test_tracking_reward_closed_form():
    e = np.array([0.0, 0.05, 0.3, 2.0])
    want = 0.5 * np.exp(-(e / 0.5) ** 2) + 0.5 * np.exp(-(e / 0.1) ** 2)
    np.testing.assert_allclose(rewards.tracking_reward(e, 0.5, 0.1), want, rtol=1e-15)


def test_shared_terms_closed_form():
    terms = rewards.SharedTerms()
    slack = np.array([[True, False, True, False], [False] * 4])
    change = np.array([[0.2, -0.2, 0.0, 0.0], [0.0] * 4])
    err = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    got = terms(slack, change, err)
    np.testing.assert_allclose(got["slack"], [-0.25, 0.0])
    np.testing.assert_allclose(got["action_rate"], [-0.05 * 0.08 / 4, 0.0])
    np.testing.assert_allclose(got["hover"], [0.2 * np.exp(-1.0), 0.2])
    bench = terms(slack, change, None)
    np.testing.assert_allclose(bench["hover"], [0.2, 0.2])


def test_pack_clipped_is_concatenate_cast_and_clip():
    from aecom_gym.tasks.observation import pack_clipped

    rng = np.random.default_rng(3)
    parts = (rng.normal(0, 3, (5, 3)), rng.normal(0, 3, (5, 8))[:, ::2], np.zeros((5, 0)),
             rng.normal(0, 3, (5, 1)))
    parts[0][0, 0] = np.nan
    high = np.full(8, 2.0, np.float32)
    high[4] = 1e-3
    out = np.empty((5, 8), np.float32)
    pack_clipped(parts, high, out)
    want = np.clip(np.concatenate(parts, axis=1).astype(np.float32), -high, high)
    np.testing.assert_array_equal(out, want)
