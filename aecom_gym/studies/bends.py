"""Static bends of the bench-mounted arm, read by the simulated sensors: the measurement behind
the kinematics validation (``aecom_gym.studies.validation``) and its sensitivity study
(``aecom_gym.studies.sensitivity``).

Each bend is commanded as PCC feed-forward tendon displacements plus, for each antagonistic
pair, a common-mode take-up that a slow integral loop raises until both tendons of the pair
carry at least ``min_tension`` (the paper's tension-based slack avoidance, static version).
The arm settles with the capstan friction in the disk holes (``aecom_gym.friction``), as in
the envs. Each bend is an episode of the sensors (``SensorModel``, as the envs build it): its
own seeded turn-on errors, the tip MPU9250's raw gyro and accelerometer through the Mahony
filter at the control rate for the whole settling, and the encoders' quantisation. Three
estimates of the settled tip position are compared with the true one:

- tendon-PCC: PCC of the spool encoders' readings;
- IMU-PCC: PCC of the filter's tip attitude (``imu_quat``), relative to the arm base attitude
  the estimator believes: the bench holds the UAV frame at a known attitude, and the arm's
  mount on the frame carries the episode's mount error (``SensorNoise.arm_mount_attitude_std``,
  ``Readings.mount_error_quat``), as in flight;
- oracle: PCC of the exact tip rotation, the floor of the constant-curvature assumption.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.envs.config import SensorNoise
from aecom_gym.envs.sensing import SensorModel, TrueSignals
from aecom_gym.friction import COEFFICIENT, step_with_friction
from aecom_gym.model import Robot, load_model

DEFAULT_ALPHAS = np.deg2rad([15.0, 30.0, 45.0, 60.0])
DEFAULT_BETAS = np.deg2rad([0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0])
PAIRS = ((0, 2), (1, 3))
CONTROL_DT = 0.02  # s, the envs' default control period: the sensors' and the loop's rate
COMMON_MODE_GAIN = 2e-4  # m of take-up per N of tension deficit per control step
#: s per bend. At 2.5 s the Mahony filter (time constant 1 / fusion_kp = 1 s) still carried
#: 0.1-0.6 deg of the lag it picks up while the arm swings into the bend (exact readings;
#: the larger with 50 g), which under-reports the bend and so cancelled part of PCC's error;
#: at 5 s it is < 0.08 deg (docs/experiments.md)
SETTLE_S = 5.0
_NO_MOUNT = kin.ArmMount.from_transform(np.eye(4))  # the arm base pose is read directly


class TipErrors:
    """The estimators' tip errors (m) of a record with ``true_tip``, ``tendon_pcc_tip`` and
    ``imu_pcc_tip`` (n, 3) arrays."""

    @property
    def tendon_error(self) -> np.ndarray:
        return np.linalg.norm(self.tendon_pcc_tip - self.true_tip, axis=1)

    @property
    def imu_error(self) -> np.ndarray:
        return np.linalg.norm(self.imu_pcc_tip - self.true_tip, axis=1)


@dataclass
class BendErrors(TipErrors):
    """Per-bend results, arm base frame, metres."""

    alpha: np.ndarray  # (n,) commanded
    beta: np.ndarray  # (n,)
    true_tip: np.ndarray  # (n, 3)
    tendon_pcc_tip: np.ndarray  # (n, 3) from the encoder readings
    imu_pcc_tip: np.ndarray  # (n, 3) from the simulated IMU's filtered attitude
    oracle_pcc_tip: np.ndarray  # (n, 3) from the exact tip rotation
    imu_tilt_error: np.ndarray  # (n,) rad, angle between the filter's and the true tip axis
    min_tension: np.ndarray  # (n,) N, lowest tension at the measurement

    @property
    def oracle_error(self) -> np.ndarray:
        return np.linalg.norm(self.oracle_pcc_tip - self.true_tip, axis=1)


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def bench_model(tip_mass: float = 0.0, tendon_stiffness: float | None = None,
                hole_friction: float | None = None) -> mujoco.MjModel:
    """The bench-mounted model with the envs' overrides (``tendon_stiffness`` N/m on the four
    arm tendons, ``hole_friction`` the capstan coefficient; None: the model's)."""
    model = load_model(tip_mass, mount="bench")
    if tendon_stiffness is not None:
        model.tendon_stiffness[Robot(model).ids.tendons] = tendon_stiffness
    if hole_friction is not None:
        model.numeric(COEFFICIENT).data[0] = hole_friction
    return model


def static_bend_errors(tip_mass: float = 0.0, alphas=DEFAULT_ALPHAS, betas=DEFAULT_BETAS,
                       min_tension: float = 1.0, settle_s: float = SETTLE_S,
                       noise: SensorNoise | None = None, seed: int = 0,
                       tendon_stiffness: float | None = None,
                       hole_friction: float | None = None) -> BendErrors:
    """Settle the bench-mounted arm at each (alpha, beta) and compare the three estimators.

    Args:
        tip_mass: payload at the tip (kg).
        alphas, betas: grid of commanded bends (rad); every combination is measured.
        min_tension: N, the common-mode loop keeps both tendons of each pair above this.
        settle_s: s of simulated time per bend (the sensors run through all of it).
        noise: the sensors' magnitudes (None: the envs' defaults, ``SensorNoise()``).
        seed: bend ``k``'s sensor episode is seeded with ``(seed, k)``.
        tendon_stiffness, hole_friction: model overrides (``bench_model``).
    """
    model = bench_model(tip_mass, tendon_stiffness, hole_friction)
    return static_bends(model, [(SensorNoise() if noise is None else noise, seed)], alphas,
                        betas, min_tension, settle_s)[0]


def static_bends(model: mujoco.MjModel, episodes: Sequence[tuple[SensorNoise, int]],
                 alphas=DEFAULT_ALPHAS, betas=DEFAULT_BETAS, min_tension: float = 1.0,
                 settle_s: float = SETTLE_S,
                 step: Callable[[mujoco.MjModel, mujoco.MjData, int], None] = step_with_friction
                 ) -> list[BendErrors]:
    """``static_bend_errors`` on a bench ``model`` with one sensor model per ``(noise, seed)``
    of ``episodes``, all reading the same settlings: one ``BendErrors`` each (their true,
    oracle and tension columns are the same). ``step(model, data, nstep)`` runs the physics
    of a control step: by default the model's own hole friction (another friction's
    formulation can be measured on the same bends, ``aecom_gym.studies.friction_force``)."""
    bench = _Bench(model, [n for n, _ in episodes], min_tension, step)
    seeds = [s for _, s in episodes]
    rows = [bench.settle(a, b, settle_s, seeds, k)
            for k, (a, b) in enumerate((a, b) for a in alphas for b in betas)]
    col = {name: np.array([r[name] for r in rows])
           for name in ("alpha", "beta", "true", "oracle", "tmin", "est")}
    est = col["est"]  # (n, episodes, 7): tendon tip, IMU tip, tilt
    return [BendErrors(alpha=col["alpha"], beta=col["beta"], true_tip=col["true"],
                       tendon_pcc_tip=est[:, i, 0:3], imu_pcc_tip=est[:, i, 3:6],
                       oracle_pcc_tip=col["oracle"], imu_tilt_error=est[:, i, 6],
                       min_tension=col["tmin"]) for i in range(len(episodes))]


def pooled(errors: Sequence[BendErrors]) -> BendErrors:
    """Several sensor episodes of one grid as one ``BendErrors`` (rows concatenated)."""
    return BendErrors(*(np.concatenate([getattr(e, f.name) for e in errors])
                        for f in fields(BendErrors)))


class _Bench:
    """One bench model, its data and the sensor models that read it, bend after bend."""

    def __init__(self, model: mujoco.MjModel, noises: Sequence[SensorNoise],
                 min_tension: float, step=step_with_friction):
        self.model, self.data = model, mujoco.MjData(model)
        self._step = step
        self.robot = Robot(model)
        p = self.robot.params
        self.min_tension = min_tension
        self.key = model.key("hover").id
        self.steps = int(round(CONTROL_DT / model.opt.timestep))
        gravity = -float(model.opt.gravity[2])
        self.hover_thrust = self.robot.hover_thrust()  # N per rotor, the flying robot's
        self.sensors = [SensorModel(n, CONTROL_DT, p.spool_radius, p.steps_per_rev, 1,
                                    gravity=gravity, hover_thrust=self.hover_thrust)
                        for n in noises]

    def settle(self, alpha: float, beta: float, settle_s: float, seeds: Sequence[int],
               k: int) -> dict:
        """Bend ``k``, sensor model ``i`` seeded with ``(seeds[i], k)``: alpha, beta, true tip,
        oracle tip, min tension and ``est`` (episodes, 7): tendon-PCC tip, IMU-PCC tip, tilt
        error."""
        readings = self.power_up(seeds, k)
        feed_forward = -kin.tendon_displacements(alpha, beta, self.robot.params.routing_radius)
        for _ in range(int(round(settle_s / CONTROL_DT))):
            readings = self.drive(self.tension_goal(feed_forward, self.robot.tensions(self.data)))
        true, oracle, base, R_tip = self._truth()
        est = [np.concatenate(self._estimate(r, base, R_tip)) for r in readings]
        return {"alpha": alpha, "beta": beta, "true": true, "oracle": oracle,
                "tmin": self.robot.tensions(self.data).min(), "est": est}

    def power_up(self, seeds: Sequence[int], key: int) -> list:
        """The arm straight at the keyframe, the common-mode loop at zero, and sensor model
        ``i`` a new episode (power-up errors seeded ``(seeds[i], key)``): the reset's
        readings, as the envs'."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self.key)
        mujoco.mj_forward(m, d)
        signals = self.signals()
        for sm, seed in zip(self.sensors, seeds, strict=True):
            rng = sm.rngs[0] = np.random.default_rng([seed, key])
            sm.turn_on(0, rng)
            sm.start(np.array([0]), signals)
        self.common = np.zeros(2)
        return [sm.read(signals) for sm in self.sensors]

    def tension_goal(self, feed_forward: np.ndarray, tension: np.ndarray) -> np.ndarray:
        """(4,) m, the spools' goal this control step: the PCC ``feed_forward`` plus each
        antagonistic pair's common-mode take-up, which a slow integral loop raises while the
        pair's slacker tendon (``tension`` (4,) N) is under ``min_tension``; within the spool
        range."""
        for j, (a, b) in enumerate(PAIRS):
            self.common[j] += COMMON_MODE_GAIN * (self.min_tension - min(tension[a], tension[b]))
        goal = feed_forward + np.repeat(self.common, 2)[[0, 2, 1, 3]]
        return np.clip(goal, *self.robot.params.spool_range)

    def drive(self, goal: np.ndarray) -> list:
        """One control step of the spools toward ``goal`` (4,) m, with the hole friction:
        every sensor model's readings after it."""
        self.data.ctrl[self.robot.ids.servo_actuators] = goal
        self._step(self.model, self.data, self.steps)
        signals = self.signals()
        return [sm.read(signals) for sm in self.sensors]

    def signals(self) -> TrueSignals:
        """The exact signals of the bench-mounted robot, one world."""
        d, rb = self.data, self.robot
        ids = rb.ids
        q_tip, _, accel = rb.tip_imu(d)
        q_body, w_body, _ = rb.body_imu(d)
        return TrueSignals(
            tip_quat=q_tip[None], body_quat=q_body[None], body_gyro=w_body[None],
            tip_accel=accel[None], uav_position=d.xpos[None, ids.uav_body].copy(),
            uav_velocity=np.zeros((1, 3)), spool=d.qpos[None, ids.spool_qpos].copy(),
            tension=rb.tensions(d)[None], imu_position=d.site_xpos[None, ids.imu_tip_site].copy(),
            # the bench reads the arm as in hover: the rotors' vibration at the hover thrust
            rotor_thrust=np.full((1, 4), self.hover_thrust))

    def _truth(self):
        """(true tip, oracle tip) in the arm base frame (m), the base, the true tip rotation."""
        rb = self.robot
        pb, Rb = rb.arm_base_pose(self.data)
        pt, Rt = rb.tip_pose(self.data)
        base = kin.arm_base(kin.mat_to_quat(Rb), pb, _NO_MOUNT)
        a, b, _ = kin.imu_pcc_unchecked(base.q_W_Sb, kin.mat_to_quat(Rt))
        oracle = kin.pcc_tip_unchecked(a, b, rb.params.arm_length, base).tip_base
        return Rb.T @ (pt - pb), oracle, base, Rt

    def _estimate(self, r, base, R_tip: np.ndarray):
        """(tendon-PCC tip, IMU-PCC tip, tilt error) from one sensor model's readings, fed as
        ``ObservationBuilder.estimate`` feeds them."""
        p = self.robot.params
        believed = kin.quat_multiply_unchecked(base.q_W_Sb, r.mount_error_quat[0])
        a_imu, b_imu, _ = kin.imu_pcc_unchecked(believed, r.imu_quat[0])
        a_ten, b_ten = kin.pcc_from_tendons_unchecked(-p.spool_radius * r.servo_angles[0],
                                                      p.routing_radius)
        est = kin.pcc_tip_unchecked(np.array([a_ten, a_imu]), np.array([b_ten, b_imu]),
                                    p.arm_length, base)
        axis = kin.quat_to_mat_unchecked(r.imu_quat[0])[:, 2]
        tilt = float(np.arccos(np.clip(axis @ R_tip[:, 2], -1.0, 1.0)))
        return est.tip_base[0], est.tip_base[1], [tilt]


def load_errors(tip_mass: float, episodes: int = 4, seed: int = 0,
                noise: SensorNoise | None = None, tendon_stiffness: float | None = None,
                hole_friction: float | None = None, **grid) -> BendErrors:
    """One settling of the grid at ``tip_mass`` (kg) read by ``episodes`` sensor episodes per
    bend (seeds ``seed``, ``seed + 1``, ...), pooled; ``grid``: ``static_bends``' arguments."""
    model = bench_model(tip_mass, tendon_stiffness, hole_friction)
    noise = SensorNoise() if noise is None else noise
    return pooled(static_bends(model, [(noise, seed + i) for i in range(episodes)], **grid))
