"""UAV flight controller: hierarchical adaptive sliding-mode control (paper IV-A, DESIGN section 3).

Frames and units: world z up, gravity along -z; body frame FLU; SI units (m, s, kg, N, N m, rad).
Quaternions are MuJoCo order (w, x, y, z) and rotate body vectors into the world
(``v_world = q v_body q*``). Body rates are in the body frame, as a gyro (and MuJoCo's free-joint
``qvel[3:6]``) reports them.

Errors are "actual minus desired": ``p_e = p - p_d``, ``v_e = v - v_d``; the attitude error is
``q_e = q_d* (x) q`` (the rotation from the desired to the actual body frame, in body axes), its
vector part taken with the sign of its scalar part (shortest way round, ``q_e_vec ~ theta / 2``),
and ``w_e = w - w_d`` with ``w_d = 0`` (no rate feed-forward).

Outer loop (position). With ``m p'' = U_act - m g e3`` and ``phi = g e3 + a_d - K_pos v_e``:

    S_p = v_e + K_pos p_e,     U = m_hat phi - C_pos S_p,     m_hat' = -lambda_m S_z phi_z

(``S_z``, ``phi_z``: the vertical components). With ``U_act = U``, ``m S_p' = U - m phi = (m_hat -
m) phi - C_pos S_p``, one equation per axis (``K_pos``, ``C_pos`` are diagonal). Vertical: ``V_z =
m S_z^2 / 2 + (m_hat - m)^2 / (2 lambda_m)`` has ``V_z' = -c_z S_z^2 + (m_hat - m)(S_z phi_z +
m_hat'/lambda_m) = -c_z S_z^2 <= 0``, so ``S_z``, ``m_hat`` stay bounded and ``S_z -> 0``
(Barbalat, for smooth bounded references); then ``(m_hat - m) phi_z -> 0``, and ``phi_z ~ g`` near
the set point (it cannot vanish while ``|a_d,z - k_z v_e,z| < g``), so ``m_hat -> m``: gravity is
the persistent excitation. Horizontal: ``m S_xy' = -C_xy S_xy + (m_hat - m) phi_xy`` is an
exponentially stable filter driven by ``(m_hat - m) phi_xy``, i.e. ISS: ``|S_xy|`` is ultimately
bounded by ``max |m_hat - m| |phi_xy| / c_xy`` (the projection bounds ``m_hat - m``) and goes to 0
with ``m_hat - m`` (cascade). ``S_p -> 0`` then gives ``p_e' = -K_pos p_e``.

Given up against the full-vector law ``m_hat' = -lambda_m S_p . phi`` (one joint ``V``, ``V' =
-S_p^T C_pos S_p``): the horizontal error no longer speeds up the estimate, and the xy convergence
is by cascade rather than by a single Lyapunov function. Gained: ``S_xy . phi_xy = -k |v_e,xy|^2 +
...`` has a negative mean whenever the horizontal velocity error is not zero, and outside the model
(``U_act != U``: an attitude that lags a fast-changing ``U``, a saturated mixer) that error is not
a mass error. With a set point that reverses every 20 ms (random exploration, env slew 0.5 m/s) it
drove the full-vector estimate 20 to 50 % above the true mass (to ``m_max`` in some runs) within 15
s and held the UAV 7 to 9 cm above its set point on average, 23 cm at most; vertical-only: mean
within 4 mm for x/y set-point changes, +2.5 cm with z changes too (there ``-k_z v_e,z^2`` plays the
same part in ``S_z phi_z``, much weaker against ``g S_z``).

The estimate is projected (clipped) onto ``[m_min, m_max]``: at a bound the update is stopped only
when it points outwards, and then the dropped term ``(m_hat - m) S_z phi_z`` is <= 0 if the true
mass lies inside the bounds, so the argument survives. A sagging UAV (``S_z < 0``, ``phi_z ~ g``)
raises ``m_hat``: the mass estimate doubles as the integral action along z (including the lift lost
to tilt).

Desired attitude. ``U`` is the desired thrust vector ``T R e3``. The tilt that turns ``e3`` onto
``u = U/|U|`` is ``[sigma_c, -u_y, u_x, 0] / ...``, i.e. ``sigma_c = sqrt(1/2 + U_z / (2|U|))``,
``q_c = [-U_y, U_x, 0] / (2 |U| sigma_c)``. DESIGN writes ``[U_y, -U_x, 0]``: that is the same
rotation as a passive (world-to-body) quaternion; with MuJoCo's active convention it is the
conjugate, used here. The yaw set point is composed on the right (``q_d = q_tilt (x) q_yaw``), so
the body z axis is exactly ``u`` and the heading is ``psi`` up to the tilt. ``U`` is first limited
to ``max_tilt`` from the vertical (shrinking its horizontal part) and to a positive ``U_z``. The
collective thrust is ``U . (R e3)``, the part of the desired force the body can produce now.

Inner loop (attitude), with ``J`` the whole robot's inertia about its centre of mass:

    S_q = w_e + K_q q_e_vec,     tau = w x (J w) - C_q S_q

so ``J w' = -C_q S_q``: the rate converges to the "attitude rate command" ``-K_q q_e_vec``. The
CTBR interface (``rates_to_thrusts``) is the same law with the commanded rate given directly:
``tau = w x (J w) - C_rate (w - w_cmd)``.

Mixer. ``[T, tau_x, tau_y, tau_z] = A f`` with ``A`` built from the rotor positions (about the
centre of mass) and yaw coefficients; ``f = A^-1 [T; tau]`` is precomputed. A world whose ``f``
stays in ``[f_min, f_max]`` gets it exactly. Otherwise priority goes roll/pitch, then collective,
then yaw, with the collective free to move down but only boundedly up: roll/pitch torque is scaled
down (one factor, so its direction is kept) just enough that its thrust spread fits the rotor range
and that no rotor has to go below its minimum with the collective at the ceiling
``max(T_cmd + max_collective_boost, T_floor)``; the collective is then moved to the nearest value
that fits the scaled spread, and the yaw torque is clipped to what the remaining headroom allows.
``T_floor`` is ``collective_floor`` (default half the nominal weight, 8.5 N on AeCoM) or, if more,
the least collective that keeps every rotor at its minimum or above (0 N on AeCoM). So the applied
collective never exceeds ``max(T_cmd + max_collective_boost, T_floor)``, and ``T_floor`` is below
the weight: saturation can slow a descent, never cause a climb.

Why the bound: AeCoM hovers on 4.2 N of each rotor's 12 N. With an unbounded move (airmode, the
old mixer) a roll/pitch demand wider than the 4.2 N below hover pushed the collective up, towards
the 24 N mid-range, and while the attitude demand stays saturated (a set point that reverses
faster than the attitude loop can follow) that is a steady extra thrust the altitude loop cannot
take back: ~21 N applied for ~2 N commanded, a 2 m/s climb until fly-away. ``max_collective_boost =
0`` (the default) is PX4's mixer with airmode off; a small positive boost is a limited airmode. The
cost: near hover the roll/pitch authority is that of the 4.2 N below hover (2.7 N m) instead of
the full range (3.8 N m). The floor is there for large attitude errors, where ``U . (R e3)`` and
with it the command go to 0: without it (``collective_floor=0``) a 90 deg roll error lost 2.8 m of
height and a 120 deg one did not recover; with it 0.5 m and 0.9 m (airmode: 0.3 m and 0.7 m).

Every method takes unbatched inputs (``(3,)``) or a leading batch axis of N worlds (``(N, 3)``),
without a Python loop over worlds; the mass estimate then has shape ``(N,)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aecom_gym.kinematics import CONJ_HAMILTON, bilinear_table

__all__ = ["FlightParams", "SlidingModeFlightController"]


# Bilinear maps as tables: outer(a, b).reshape(-1) @ table.
# conj(p) (x) q, Hamilton product (w, x, y, z).
_QUAT_CONJ_MUL = CONJ_HAMILTON.reshape(16, 4)
# [t0, t1, t2, 0] (x) [c, 0, 0, s] = [t0 c, t1 c + t2 s, t2 c - t1 s, t0 s]: tilt then yaw.
_TILT_YAW = bilinear_table(
    [(0, 0, 0, 1), (1, 0, 1, 1), (2, 1, 1, 1), (2, 0, 2, 1), (1, 1, 2, -1), (0, 1, 3, 1)],
    (3, 2, 4),
).reshape(6, 4)
# a x b.
_CROSS = bilinear_table(
    [(0, 1, 2, 1), (1, 0, 2, -1), (1, 2, 0, 1), (2, 1, 0, -1), (2, 0, 1, 1), (0, 2, 1, -1)],
    (3, 3, 3),
)
# U -> [U_z, -U_y, U_x]: adding |U| to the first entry gives the unnormalised tilt quaternion.
_TILT = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]).T
_HALF_YAW_SHIFT = np.array([0.0, 0.5 * np.pi])  # cos(psi/2 - pi/2) = sin(psi/2)
# (argument name, first column, width) in the input buffer:
# [p (0:3), v (3:6), p_d (6:9), v_d (9:12), a_d (12:15), q (15:19), w (19:22), yaw (22)].
_INPUTS = (
    ("position", 0, 3), ("velocity", 3, 3), ("quaternion", 15, 4), ("angular_velocity", 19, 3),
    ("position_ref", 6, 3), ("velocity_ref", 9, 3), ("acceleration_ref", 12, 3),
    ("yaw_ref", 22, 1),
)  # fmt: skip


@dataclass(frozen=True, eq=False)
class FlightParams:
    """Physical parameters the flight controller uses, derived from the MuJoCo model.

    Attributes:
        mass: kg, the whole robot (UAV, arm, payload).
        inertia: (3, 3) kg m^2, the whole robot about its centre of mass, body axes.
        rotor_positions: (4, 3) m, rotor thrust points relative to the centre of mass, body axes.
        yaw_coefficients: (4,) N m per N, the reaction torque about body z per newton of thrust.
        min_thrust, max_thrust: (4,) N, the rotor command range.
        gravity: m/s^2, the magnitude of gravity (along -z in the world).
    """

    mass: float
    inertia: np.ndarray
    rotor_positions: np.ndarray
    yaw_coefficients: np.ndarray
    min_thrust: np.ndarray
    max_thrust: np.ndarray
    gravity: float

    @classmethod
    def from_model(cls, model, keyframe: str = "hover") -> FlightParams:
        """Read the parameters from a compiled AeCoM model, with the arm in ``keyframe``.

        The rotors are the actuators ``rotor_1..4`` (site transmissions on body ``uav``); their
        thrust must act along body z. Mass and inertia are the ``uav`` subtree's.
        """
        import mujoco

        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key(keyframe).id)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        uav = model.body("uav").id
        mass = float(model.body_subtreemass[uav])
        rot_uav = data.xmat[uav].reshape(3, 3)

        in_tree = np.zeros(model.nbody, dtype=bool)  # the uav subtree; parents precede children
        in_tree[uav] = True
        for b in range(uav + 1, model.nbody):
            in_tree[b] = in_tree[model.body_parentid[b]]
        bodies = np.flatnonzero(in_tree)
        m = model.body_mass[bodies]
        com = data.subtree_com[uav]
        r = data.xipos[bodies] - com
        rot = data.ximat[bodies].reshape(-1, 3, 3)
        # Each body's principal inertia rotated to the world, plus its parallel-axis term.
        inertia = np.einsum("bij,bj,bkj->ik", rot, model.body_inertia[bodies], rot)
        inertia += np.einsum(
            "b,bij->ij",
            m,
            (r * r).sum(axis=1)[:, None, None] * np.eye(3) - r[:, :, None] * r[:, None, :],
        )
        inertia = rot_uav.T @ inertia @ rot_uav

        ids = [model.actuator(f"rotor_{i}").id for i in range(1, 5)]
        sites = model.actuator_trnid[ids, 0]
        if np.any(model.site_bodyid[sites] != uav):
            raise ValueError("rotor actuators must act on sites of body 'uav'")
        positions, axes, yaw = [], [], []
        for a, s in zip(ids, sites, strict=True):
            site_rot = np.empty(9)
            mujoco.mju_quat2Mat(site_rot, model.site_quat[s])
            site_rot = site_rot.reshape(3, 3)
            positions.append(model.site_pos[s])
            axes.append(site_rot @ model.actuator_gear[a, :3])
            yaw.append((site_rot @ model.actuator_gear[a, 3:])[2])
        if not np.allclose(axes, [0.0, 0.0, 1.0]):
            raise ValueError(f"rotor thrust axes must be body +z, got {np.asarray(axes)}")
        com_body = rot_uav.T @ (com - data.xpos[uav])
        return cls(
            mass=mass,
            inertia=0.5 * (inertia + inertia.T),
            rotor_positions=np.asarray(positions) - com_body,
            yaw_coefficients=np.asarray(yaw),
            min_thrust=model.actuator_ctrlrange[ids, 0].copy(),
            max_thrust=model.actuator_ctrlrange[ids, 1].copy(),
            gravity=float(-model.opt.gravity[2]),
        )

    @property
    def allocation(self) -> np.ndarray:
        """A (4, 4): ``[T, tau_x, tau_y, tau_z] = A f`` for rotor thrusts f (N)."""
        x, y = self.rotor_positions[:, 0], self.rotor_positions[:, 1]
        return np.stack([np.ones(4), y, -x, self.yaw_coefficients])


def _rows(x: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``x @ matrix`` for a batch of rows, one (1, k) @ (k, m) product per row.

    A plain 2-D ``@`` lets BLAS pick its kernel by the number of rows (gemv for one row, gemm
    for more), so a world's thrusts would depend, in the last bits, on how many worlds share
    the call; as a stack of single rows every world gets the same kernel.
    """
    return (x[:, None, :] @ matrix)[:, 0]


def _gains(value, name: str) -> np.ndarray:
    out = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(out) & (out > 0)):
        raise ValueError(f"{name} must be positive and finite (scalar or 3 values), got {value!r}")
    return out


def _finite(name: str, value) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    if not np.isfinite(out).all():
        raise ValueError(f"{name} contains NaN or inf")
    return out


class SlidingModeFlightController:
    """Hierarchical adaptive sliding-mode position/attitude controller with a rotor mixer.

    ``controller(position, velocity, quaternion, angular_velocity, position_ref, ..., dt=...)``
    returns the four rotor thrusts (N) for the actuators ``rotor_1..4``. See the module docstring
    for the control laws, the conventions and the Lyapunov argument. The defaults were tuned on
    the AeCoM model at 100 Hz (stable at 50 Hz as well) with the motor lag and the swinging arm.
    Gains are read once, at construction (they are folded into precomputed matrices); to change
    them, build a new controller.

    Args:
        params: physical parameters, usually ``FlightParams.from_model(model)``.
        k_pos: 1/s, position-error weight of ``S_p`` (one value or x, y, z); once ``S_p`` is 0
            the position error decays at this rate.
        c_pos: N s/m, force per m/s of ``S_p``; ``S_p`` decays at ``c_pos / mass``.
        k_q: 1/s, attitude-error weight of ``S_q``: rate command (rad/s) per unit of quaternion
            vector error (``~ theta / 2``), roll, pitch, yaw.
        c_q: N m s/rad, torque per rad/s of ``S_q``.
        c_rate: N m s/rad, torque per rad/s of rate error in ``rates_to_thrusts``. Lower than
            ``c_q`` by default: a CTBR command arrives as a step, and with the 40 ms motor lag a
            stiffer rate loop overshoots (0.3: ~6 %; 0.7: ~20 %).
        adaptation_rate: kg s^2/m^2, ``lambda_m`` of the mass update law (0 freezes it).
        mass_bounds: (m_min, m_max) kg, the projection interval of the mass estimate (default
            0.75 to 1.5 times ``params.mass``).
        max_tilt: rad, the largest tilt of the desired thrust vector from the vertical.
        initial_mass: kg, the mass estimate after construction and ``reset()`` (default
            ``params.mass``).
        max_collective_boost: N, how far the mixer may raise the collective above the command to
            make room for roll/pitch torque when a rotor would go below its minimum (0: never,
            like PX4 with airmode off; more torque authority near hover, but each newton is a
            climb the altitude loop must fight while the attitude demand saturates; ``inf``: the
            unbounded "airmode" that let saturation fly the UAV away).
        collective_floor: N, a collective the mixer may always raise to for roll/pitch room,
            whatever the command (default half the nominal weight): attitude authority at low
            or zero commanded thrust, as when the attitude error is large and ``U . (R e3)``
            small. Must be below the weight, so that it cannot make the UAV climb.
    """

    def __init__(
        self,
        params: FlightParams,
        *,
        k_pos: Sequence[float] | float = 2.5,
        c_pos: Sequence[float] | float = 10.0,
        k_q: Sequence[float] | float = (18.0, 18.0, 6.0),
        c_q: Sequence[float] | float = (0.7, 0.7, 0.3),
        c_rate: Sequence[float] | float = 0.3,
        adaptation_rate: float = 0.2,
        mass_bounds: tuple[float, float] | None = None,
        max_tilt: float = 0.6,
        initial_mass: float | None = None,
        max_collective_boost: float = 0.0,
        collective_floor: float | None = None,
    ):
        self.params = params
        self.k_pos, self.c_pos = _gains(k_pos, "k_pos"), _gains(c_pos, "c_pos")
        self.k_q, self.c_q = _gains(k_q, "k_q"), _gains(c_q, "c_q")
        self.c_rate = _gains(c_rate, "c_rate")
        if not (math.isfinite(adaptation_rate) and adaptation_rate >= 0):
            raise ValueError(f"adaptation_rate must be >= 0, got {adaptation_rate!r}")
        if not 0 < max_tilt < math.pi / 2:
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {max_tilt!r}")
        if not max_collective_boost >= 0:  # inf allowed: unbounded ("airmode")
            raise ValueError(f"max_collective_boost must be >= 0 N, got {max_collective_boost!r}")
        self.max_collective_boost = float(max_collective_boost)
        floor = 0.5 * params.mass * params.gravity if collective_floor is None else collective_floor
        if not (math.isfinite(floor) and 0 <= floor < params.mass * params.gravity):
            raise ValueError(f"collective_floor must be in [0, weight) N, got {floor!r}")
        self.collective_floor = float(floor)
        lo, hi = mass_bounds if mass_bounds is not None else (0.75 * params.mass, 1.5 * params.mass)
        if not 0 < lo <= hi:
            raise ValueError(f"mass_bounds must satisfy 0 < m_min <= m_max, got {(lo, hi)}")
        m0 = float(params.mass if initial_mass is None else initial_mass)
        if not lo <= m0 <= hi:
            raise ValueError(f"initial_mass {m0} kg outside mass_bounds {(lo, hi)}")
        self.adaptation_rate, self.max_tilt = float(adaptation_rate), float(max_tilt)
        self.mass_bounds, self.initial_mass = (float(lo), float(hi)), m0

        # x @ outer_map for x = [p, v, p_d, v_d, a_d] gives [a_d - K v_e, S_p, C_pos S_p].
        k, eye, zero = np.diag(self.k_pos), np.eye(3), np.zeros((3, 3))
        s_map = np.vstack([k, eye, -k, -eye, zero])
        phi_map = np.vstack([zero, -k, zero, k, eye])
        self._outer_map = np.hstack([phi_map, s_map, s_map * self.c_pos])
        self._g_e3 = np.array([0.0, 0.0, params.gravity])
        self._ck_q = self.c_q * self.k_q
        # (w (x) w) @ gyro_map = w x (J w).
        cross = _CROSS
        self._gyro_map = np.einsum("jki,kl->jli", cross, params.inertia).reshape(9, 3)

        mix = np.linalg.inv(params.allocation)  # rotor thrusts per unit [T, tau_x, tau_y, tau_z]
        self._mix_c = mix[:, 0].copy()
        if np.any(self._mix_c <= 0):
            raise ValueError(
                "every rotor must carry part of the collective (centre of mass "
                "inside the rotor polygon)"
            )
        self._mix_rp = np.ascontiguousarray(mix[:, 1:3].T)  # (2, 4)
        self._mix_y = mix[:, 3].copy()
        self._mix_matrix = np.ascontiguousarray(mix.T)  # [T, tau] rows -> rotor thrusts
        self._f_lo = np.asarray(params.min_thrust, dtype=float)
        self._f_hi = np.asarray(params.max_thrust, dtype=float)
        self._lo_c, self._hi_c = self._f_lo / self._mix_c, self._f_hi / self._mix_c
        # The widest roll/pitch spread (in collective units) that fits every rotor's range at once.
        self._span_c = float(self._hi_c.min() - self._lo_c.max())
        if self._span_c <= 0:
            raise ValueError("rotor thrust ranges too narrow to share a collective")
        self._inv_span_c = 1.0 / self._span_c
        # Terms of the mixer's roll/pitch limit: -room = -(ceiling - max lo_c), the ceiling being
        # max(T_cmd + boost, T_floor) with T_floor = max(collective_floor, max lo_c).
        lo_c_max = float(self._lo_c.max())
        self._lo_boost = lo_c_max - self.max_collective_boost
        self._neg_floor_room = min(lo_c_max - max(lo_c_max, self.collective_floor), -1e-12)
        self._yaw_up, self._yaw_abs = self._mix_y > 0, np.abs(self._mix_y)
        self._tan_tilt = math.tan(self.max_tilt)
        self._tan2_tilt = self._tan_tilt**2
        self._min_uz = 0.05 * params.mass * params.gravity
        self._buf = np.empty((1, 23))
        self._batched = False
        self._m_init: float | np.ndarray = m0
        self._m_hat: np.ndarray | None = None

    # --- adaptive state ----------------------------------------------------------------------

    def reset(self, initial_mass=None, worlds=None) -> None:
        """Reset the mass estimate.

        Args:
            initial_mass: kg, scalar or (N,), clipped to ``mass_bounds`` (default: the
                constructor's ``initial_mass``).
            worlds: index or boolean mask of the worlds to reset. Default: all, and the next call
                may use a new batch size.
        """
        m0 = self.initial_mass if initial_mass is None else _finite("initial_mass", initial_mass)
        m0 = np.clip(m0, *self.mass_bounds)
        if worlds is None:
            self._m_init = float(m0) if np.ndim(m0) == 0 else m0
            self._m_hat = None if np.ndim(m0) == 0 else np.array(m0, dtype=float, ndmin=1)
        elif self._m_hat is not None:
            self._m_hat[worlds] = m0[worlds] if np.ndim(m0) else m0

    @property
    def mass_estimate(self) -> float | np.ndarray:
        """kg: the current mass estimate, (N,) after batched calls, a float after unbatched."""
        if self._m_hat is None:
            return self._m_init if np.ndim(self._m_init) == 0 else self._m_init.copy()
        batched = self._batched or len(self._m_hat) > 1  # (reset with N values: batched)
        return self._m_hat.copy() if batched else float(self._m_hat[0])

    # --- the loops ---------------------------------------------------------------------------

    def __call__(
        self,
        position,
        velocity,
        quaternion,
        angular_velocity,
        position_ref,
        velocity_ref=0.0,
        acceleration_ref=0.0,
        yaw_ref=0.0,
        *,
        dt: float,
    ) -> np.ndarray:
        """Rotor thrusts (N), (4,) or (N, 4), that track the reference; updates the mass estimate.

        The batch size N is taken from ``position``: (3,) is one world, (N, 3) are N worlds; the
        references may be unbatched and are then shared by all worlds.

        Args:
            position: (3,) or (N, 3) m, world.
            velocity: m/s, world.
            quaternion: (4,) or (N, 4), body-to-world attitude (w, x, y, z), need not be unit.
            angular_velocity: rad/s, body frame.
            position_ref, velocity_ref, acceleration_ref: m, m/s, m/s^2, world.
            yaw_ref: rad, heading set point, scalar or (N,).
            dt: s, time since the previous call (integrates the mass estimate).

        Raises:
            ValueError: on NaN/inf in an input (naming it), a shape that does not fit, dt <= 0,
                or a batch size other than the mass estimate's (``reset()`` first).
        """
        buf = self._gather(
            position,
            velocity,
            quaternion,
            angular_velocity,
            position_ref,
            velocity_ref,
            acceleration_ref,
            yaw_ref,
        )
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite time in s, got {dt!r}")
        n = buf.shape[0]
        m_hat = self._m_hat
        if m_hat is None:
            m_hat = np.broadcast_to(self._m_init, (n,)).astype(float)
        elif m_hat.shape[0] != n:
            raise ValueError(
                f"a batch of {n} worlds, but the mass estimate has "
                f"{m_hat.shape[0]}; call reset() to change the batch size"
            )

        # Outer loop: sliding surface, force command, projected mass adaptation.
        lin = _rows(buf[:, 0:15], self._outer_map)  # [a_d - K v_e, S_p, C_pos S_p]
        phi = lin[:, 0:3] + self._g_e3
        force = m_hat[:, None] * phi - lin[:, 6:9]
        m_hat = m_hat - (dt * self.adaptation_rate) * (lin[:, 5] * phi[:, 2])  # vertical only
        self._m_hat = np.minimum(np.maximum(m_hat, self.mass_bounds[0]), self.mass_bounds[1])

        # Limit the tilt (and keep U_z > 0, where the attitude is defined). Skipped when no world
        # needs it; where one does, the others get a factor of exactly 1, so the result is the same.
        f2 = force * force
        h2 = f2[:, 0] + f2[:, 1]
        u_z = force[:, 2]
        if not ((u_z >= self._min_uz).all() and (h2 <= self._tan2_tilt * f2[:, 2]).all()):
            u_z = np.maximum(u_z, self._min_uz)
            scale = np.minimum(1.0, u_z * self._tan_tilt / np.sqrt(h2 + 1e-30))
            force[:, 0:2] *= scale[:, None]
            force[:, 2] = u_z
            f2 = force * force
        norm_u = np.sqrt(f2.sum(axis=1))

        # Attitude set point q_d = q_tilt (x) q_yaw with q_tilt ~ [|U| + U_z, -U_y, U_x, 0], and
        # the error q_e = q_d* (x) q, normalised once at the end (|q_d* (x) q| = |q_d| |q|).
        tilt = _rows(force, _TILT)
        tilt[:, 0] += norm_u
        yaw = np.cos(buf[:, 22:23] * 0.5 - _HALF_YAW_SHIFT)  # [cos(psi/2), sin(psi/2)]
        q_d = _rows((tilt[:, :, None] * yaw[:, None, :]).reshape(n, 6), _TILT_YAW)
        q_e = _rows((q_d[:, :, None] * buf[:, None, 15:19]).reshape(n, 16), _QUAT_CONJ_MUL)
        q_e2 = q_e * q_e
        norm2 = q_e2.sum(axis=1)
        q_e_vec = q_e[:, 1:4] * np.copysign(1.0 / np.sqrt(norm2), q_e[:, 0])[:, None]

        # Collective U . (R e3) = |U| (R_d e3) . (R_d R_e e3) = |U| (1 - 2 (x_e^2 + y_e^2)).
        collective = norm_u * (1.0 - 2.0 * (q_e2[:, 1] + q_e2[:, 2]) / norm2)

        # Inner loop: tau = w x (J w) - C_q (w + K_q q_e_vec).
        w = buf[:, 19:22]
        torque = _rows((w[:, :, None] * w[:, None, :]).reshape(n, 9), self._gyro_map)
        torque -= self.c_q * w + self._ck_q * q_e_vec
        thrusts = self._mix(collective, torque)
        return thrusts if self._batched else thrusts[0]

    def rates_to_thrusts(self, collective, rates_cmd, angular_velocity) -> np.ndarray:
        """CTBR interface: rotor thrusts (N) for a collective thrust and a body-rate command.

        ``tau = w x (J w) - c_rate (w - w_cmd)``, then the mixer. Stateless.

        Args:
            collective: N, total thrust along body z, scalar or (N,).
            rates_cmd: (3,) or (N, 3) rad/s, commanded body rates (FLU).
            angular_velocity: (3,) or (N, 3) rad/s, measured body rates.

        Returns:
            (4,) or (N, 4) rotor thrusts, batched if any input is.
        """
        collective = _finite("collective", collective)
        rates_cmd = _finite("rates_cmd", rates_cmd)
        w = _finite("angular_velocity", angular_velocity)
        batched = w.ndim == 2 or rates_cmd.ndim == 2 or collective.ndim == 1
        w = np.atleast_2d(w)
        n = max(w.shape[0], np.atleast_2d(rates_cmd).shape[0], collective.size)
        w = np.broadcast_to(w, (n, 3))
        torque = _rows((w[:, :, None] * w[:, None, :]).reshape(n, 9), self._gyro_map)
        torque -= self.c_rate * (w - rates_cmd)
        thrusts = self._mix(np.broadcast_to(collective, (n,)), torque)
        return thrusts if batched else thrusts[0]

    def mix(self, collective, torque) -> np.ndarray:
        """Rotor thrusts (N) for a collective thrust (N) and a body torque (N m).

        Exact (``A f = [T; tau]``) while every rotor stays in ``[min_thrust, max_thrust]``;
        otherwise saturated with priority roll/pitch > collective > yaw (module docstring).

        Args:
            collective: N, scalar or (N,).
            torque: (3,) or (N, 3) N m, body frame.
        """
        collective = _finite("collective", collective)
        torque = _finite("torque", torque)
        batched = torque.ndim == 2 or collective.ndim == 1
        torque = np.atleast_2d(torque)
        n = max(torque.shape[0], collective.size)
        thrusts = self._mix(np.broadcast_to(collective, (n,)), np.broadcast_to(torque, (n, 3)))
        return thrusts if batched else thrusts[0]

    # --- internals ---------------------------------------------------------------------------

    def _gather(
        self,
        position,
        velocity,
        quaternion,
        angular_velocity,
        position_ref,
        velocity_ref,
        acceleration_ref,
        yaw_ref,
    ) -> np.ndarray:
        # One buffer holds every input: one float64 conversion and one finiteness check.
        self._batched = np.ndim(position) == 2
        n = len(position) if self._batched else 1
        if self._buf.shape[0] != n:
            self._buf = np.empty((n, 23))
        buf = self._buf
        try:
            buf[:, 0:3] = position
            buf[:, 3:6] = velocity
            buf[:, 6:9] = position_ref
            buf[:, 9:12] = velocity_ref
            buf[:, 12:15] = acceleration_ref
            buf[:, 15:19] = quaternion
            buf[:, 19:22] = angular_velocity
            buf[:, 22] = yaw_ref
        except (ValueError, TypeError):
            values = dict(
                zip(
                    [name for name, _, _ in _INPUTS],
                    (
                        position,
                        velocity,
                        quaternion,
                        angular_velocity,
                        position_ref,
                        velocity_ref,
                        acceleration_ref,
                        yaw_ref,
                    ),
                    strict=True,
                )
            )
            for name, col, width in _INPUTS:
                try:
                    buf[:, col : col + width] = np.reshape(values[name], (-1, width))
                except (ValueError, TypeError) as err:
                    shape = f"({width},) or ({n}, {width})" if width > 1 else f"() or ({n},)"
                    raise ValueError(
                        f"{name} must have shape {shape}, got {np.shape(values[name])}"
                    ) from err
            raise
        if not math.isfinite(np.add.reduce(buf, axis=None)):
            for name, col, width in _INPUTS:
                if not np.isfinite(buf[:, col : col + width]).all():
                    raise ValueError(f"{name} contains NaN or inf")
            raise ValueError("state and reference too large to be physical (their sum overflows)")
        return buf

    def _mix(self, collective: np.ndarray, torque: np.ndarray) -> np.ndarray:
        exact = _rows(np.concatenate([collective[:, None], torque], axis=1), self._mix_matrix)
        if (exact >= self._f_lo).all() and (exact <= self._f_hi).all():
            return exact
        # Saturated somewhere (worlds that fit keep their exact thrusts, see the end).
        # Roll/pitch first, scaled by one factor beta <= 1 (along the commanded direction) to the
        # largest value for which (a) their thrust spread fits the rotor range, beta spread <=
        # span, and (b) the rotor they unload most stays at or above its minimum with the
        # collective at the ceiling, beta (-min g) <= ceiling - max lo_c (exact when all rotors
        # share one lo_c, as with min_thrust 0; else conservative, like span). Both are linear in
        # beta, so beta = 1 / max(1, spread / span, -min g / room).
        f_rp = _rows(torque[:, 0:2], self._mix_rp)
        g = f_rp / self._mix_c  # rotor thrust from roll/pitch, in units of collective
        g_min = g.min(axis=1)
        spread = g.max(axis=1) - g_min
        # -room = -(max(T_cmd + boost, T_floor) - max lo_c), at most -1e-12 (no 0 / 0).
        neg_room = np.minimum(self._lo_boost - collective, self._neg_floor_room)
        ratio = np.maximum(g_min / neg_room, spread * self._inv_span_c)
        beta = (1.0 / np.maximum(ratio, 1.0))[:, None]
        f_rp = f_rp * beta
        g *= beta
        # Collective: the value nearest the command that fits the scaled spread (at most ceiling).
        t_lo = (self._lo_c - g).max(axis=1)
        t_hi = (self._hi_c - g).min(axis=1)
        f = np.minimum(np.maximum(collective, t_lo), t_hi)[:, None] * self._mix_c + f_rp
        # Yaw last: clipped to the headroom left on the rotors it loads and unloads.
        up, down = self._f_hi - f, f - self._f_lo
        pos = (np.where(self._yaw_up, up, down) / self._yaw_abs).min(axis=1)
        neg = (np.where(self._yaw_up, down, up) / self._yaw_abs).min(axis=1)
        tau_z = np.minimum(np.maximum(torque[:, 2], -np.maximum(neg, 0.0)), np.maximum(pos, 0.0))
        f += tau_z[:, None] * self._mix_y
        f = np.minimum(np.maximum(f, self._f_lo), self._f_hi)
        if len(f) > 1:  # a batch: the worlds that fit get their exact thrusts
            fits = ((exact >= self._f_lo) & (exact <= self._f_hi)).all(axis=1)
            np.copyto(f, exact, where=fits[:, None])
        return f
