"""UAV flight controller: hierarchical adaptive sliding-mode control (paper IV-A, DESIGN section 3).

Computes the four rotor thrusts (N, actuators ``rotor_1..4``) that make the UAV track a
position, velocity, acceleration and yaw reference, and adapts a mass estimate on the way.
``docs/design/flight-controller.md`` is the design note: the paper's law, and the measured
reasons for where this one deviates from it.

Frames and units: world z up, gravity along -z; body frame FLU; SI units. Quaternions are MuJoCo
order (w, x, y, z), body to world (``v_world = q v_body q*``).

Inputs (``__call__``; unbatched ``(3,)`` or a leading batch of N worlds ``(N, 3)``):

==================  =====  ===================================================================
input               unit   meaning
==================  =====  ===================================================================
position            m      UAV position ``p``, world
velocity            m/s    UAV velocity ``v``, world
quaternion          --     attitude ``q``, body to world (need not be unit)
angular_velocity    rad/s  body rates ``w``, body frame (a gyro, MuJoCo's ``qvel[3:6]``)
position_ref        m      ``p_d``, world
velocity_ref        m/s    ``v_d``, world (default 0)
acceleration_ref    m/s^2  ``a_d``, world, feed-forward (default 0)
yaw_ref             rad    heading set point ``psi`` (default 0)
dt                  s      time since the previous call (integrates the mass estimate)
==================  =====  ===================================================================

Output: rotor thrusts (4,) or (N, 4), N, inside ``[min_thrust, max_thrust]``; state: the mass
estimate ``m_hat`` (kg), a float or (N,).

Laws (errors are actual minus desired, ``p_e = p - p_d``, ``v_e = v - v_d``):

* outer loop: ``S_p = v_e + K_pos p_e``, ``phi = g e3 + a_d - K_pos v_e``,
  ``U = m_hat phi - C_pos S_p``; ``m_hat' = -lambda_m S_z phi_z`` (vertical components only),
  projected onto ``mass_bounds``;
* desired attitude: ``U`` limited to ``max_tilt`` from the vertical and to ``U_z > 0``;
  ``q_d = q_tilt (x) q_yaw(psi)`` with ``q_tilt`` turning ``e3`` onto ``U/|U|``
  (``sigma_c = sqrt(1/2 + U_z/(2|U|))``, vector ``[-U_y, U_x, 0] / (2 |U| sigma_c)``);
  collective thrust ``U . (R e3)``;
* inner loop: ``q_e = q_d* (x) q``, ``q_e_vec`` its vector part with the sign of its scalar part
  (``~ theta/2``); ``S_q = w + K_q q_e_vec``, ``tau = w x (J w) - C_q S_q``;
* CTBR (``rates_to_thrusts``): ``tau = w x (J w) - C_rate (w - w_cmd)``;
* mixer (:mod:`aecom_gym.control.mixer`): ``f = A^-1 [T; tau]``, saturated with priority
  roll/pitch > collective > yaw and a bounded collective rise.

Gains (constructor; the defaults were tuned on the AeCoM model at 100 Hz):

=======================  ==================  ===========  ====================================
gain                     default             unit         role
=======================  ==================  ===========  ====================================
k_pos                    2.5                 1/s          ``K_pos``, position weight of ``S_p``
c_pos                    10                  N s/m        ``C_pos``, force per m/s of ``S_p``
k_q                      (18, 18, 6)         1/s          ``K_q``, rate command per unit error
c_q                      (0.7, 0.7, 0.3)     N m s/rad    ``C_q``, torque per rad/s of ``S_q``
c_rate                   0.3                 N m s/rad    ``C_rate`` of the CTBR interface
adaptation_rate          0.2                 kg s^2/m^2   ``lambda_m``
mass_bounds              (0.75, 1.5) x mass  kg           projection interval of ``m_hat``
max_tilt                 0.6                 rad          tilt limit of ``U``
max_collective_boost     0                   N            mixer: collective rise for roll/pitch
collective_floor         weight / 2          N            mixer: collective always available
=======================  ==================  ===========  ====================================

Each tick is one call of a compiled kernel (:mod:`aecom_gym.control.kernels`, which runs the
laws above as one world's scalar code in a loop over the worlds); this class holds the gains, the
mixer table and the mass estimates. A world's thrusts do not depend on the other worlds in the
batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from aecom_gym.control.inputs import InputBuffer
from aecom_gym.control.kernels import (
    FLIGHT_INPUTS,
    GAINS,
    OK,
    RATE_INPUTS,
    columns,
    flight_tick,
    pack,
    rates_tick,
)
from aecom_gym.control.mixer import Mixer
from aecom_gym.control.params import FlightParams

__all__ = ["FlightParams", "SlidingModeFlightController"]

#: (name, width) of each input in the controller's one float64 buffer, in column order: the
#: order ``__call__`` takes them in (and checks them in)
_FIELDS = FLIGHT_INPUTS
_COLUMNS = columns(_FIELDS)
_ARGUMENTS = tuple(name for name, _ in _FIELDS)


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
    for the control laws and conventions, ``docs/design/flight-controller.md`` for the design.
    The defaults were tuned on the AeCoM model at 100 Hz (stable at 50 Hz as well) with the
    motor lag and the swinging arm.
    Gains are read once, at construction (they are packed into the kernels' gain vector); to
    change them, build a new controller.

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

        # what the kernels read: the gains, folded where the law multiplies two of them
        self._gains = pack(
            GAINS, k_pos=self.k_pos, c_pos=self.c_pos, c_q=self.c_q, ck_q=self.c_q * self.k_q,
            c_rate=self.c_rate, inertia=params.inertia, gravity=params.gravity,
            adaptation_rate=self.adaptation_rate, mass_min=lo, mass_max=hi,
            min_force_z=0.05 * params.mass * params.gravity, tan_tilt=math.tan(self.max_tilt))
        self.mixer = Mixer(params.allocation, params.min_thrust, params.max_thrust,
                           max_collective_boost=self.max_collective_boost,
                           collective_floor=self.collective_floor)
        self._inputs = InputBuffer(_FIELDS)
        self._rate_inputs = InputBuffer(RATE_INPUTS)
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
        batched = np.ndim(position) == 2
        n = len(position) if batched else 1
        self._inputs.fill(n, (position, velocity, quaternion, angular_velocity, position_ref,
                              velocity_ref, acceleration_ref, yaw_ref))
        thrusts = self._tick(dt)
        self._batched = batched
        return thrusts if batched else thrusts[0]

    def input_buffer(self, n: int) -> np.ndarray:
        """The (n, 23) float64 buffer that ``tick_filled`` reads, in ``FLIGHT_INPUTS`` columns
        (``__call__``'s arguments side by side, a world a row), for a caller that writes the
        inputs in place; its contents are whatever the last call left."""
        return self._inputs.rows(n)

    def tick_filled(self, dt: float) -> np.ndarray:
        """``__call__`` on the inputs as ``input_buffer`` holds them (N worlds): (N, 4) rotor
        thrusts, N; raises as ``__call__`` does."""
        thrusts = self._tick(dt)
        self._batched = True
        return thrusts

    def _tick(self, dt: float) -> np.ndarray:
        buf = self._inputs.buf
        n = buf.shape[0]
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite time in s, got {dt!r}")
        m_hat = self._m_hat
        if m_hat is None:
            m_hat = np.broadcast_to(self._m_init, (n,)).astype(float)
        elif m_hat.shape[0] != n:
            raise ValueError(
                f"a batch of {n} worlds, but the mass estimate has "
                f"{m_hat.shape[0]}; call reset() to change the batch size"
            )
        thrusts = np.empty((n, 4))
        status = flight_tick(buf, m_hat, float(dt), self._gains, self.mixer.table, thrusts)
        if status != OK:  # m_hat and thrusts untouched
            self._inputs.raise_rejected(status, _ARGUMENTS, "state and reference")
        self._m_hat = m_hat
        return thrusts

    def rates_to_thrusts(self, collective, rates_cmd, angular_velocity) -> np.ndarray:
        """CTBR interface: rotor thrusts (N) for a collective thrust and a body-rate command.

        ``tau = w x (J w) - c_rate (w - w_cmd)``, then the mixer. Stateless.

        Args:
            collective: N, total thrust along body z, scalar or (N,).
            rates_cmd: (3,) or (N, 3) rad/s, commanded body rates (FLU).
            angular_velocity: (3,) or (N, 3) rad/s, measured body rates.

        Returns:
            (4,) or (N, 4) rotor thrusts, batched if any input is.

        Raises:
            ValueError: on NaN/inf in an input or a shape that does not fit (naming it).
        """
        values = (collective, rates_cmd, angular_velocity)
        n, batched = 1, False
        for value, batched_ndim in zip(values, (1, 2, 2), strict=True):
            if np.ndim(value) == batched_ndim:
                n, batched = max(n, len(value)), True
        buf = self._rate_inputs.fill(n, values)
        thrusts = np.empty((n, 4))
        status = rates_tick(buf, self._gains, self.mixer.table, thrusts)
        if status != OK:
            self._rate_inputs.raise_rejected(status, [name for name, _ in RATE_INPUTS],
                                             "collective and rates")
        return thrusts if batched else thrusts[0]

    def mix(self, collective, torque) -> np.ndarray:
        """Rotor thrusts (N) for a collective thrust (N) and a body torque (N m).

        Exact (``A f = [T; tau]``) while every rotor stays in ``[min_thrust, max_thrust]``;
        otherwise saturated with priority roll/pitch > collective > yaw (``self.mixer``).

        Args:
            collective: N, scalar or (N,).
            torque: (3,) or (N, 3) N m, body frame.
        """
        collective = _finite("collective", collective)
        torque = _finite("torque", torque)
        batched = torque.ndim == 2 or collective.ndim == 1
        torque = np.atleast_2d(torque)
        n = max(torque.shape[0], collective.size)
        thrusts = self.mixer(np.broadcast_to(collective, (n,)), np.broadcast_to(torque, (n, 3)))
        return thrusts if batched else thrusts[0]
