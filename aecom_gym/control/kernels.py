"""Per-tick kernels of the flight controller and its mixer: one compiled call a flight tick.

The classes (:mod:`aecom_gym.control.flight`, :mod:`aecom_gym.control.mixer`) hold the
parameters and the state; each tick they copy the inputs into one float64 buffer and call one
kernel here, which checks the inputs, loops over the N worlds and runs each world's scalar
code (the laws of ``flight.py``'s docstring). A world's row never reads another's, so its
thrusts are the same bits whatever N. ``NUMBA_DISABLE_JIT=1`` runs these very functions as
Python (:mod:`aecom_gym.kernels`).

The layouts below live in this file because the compiled code freezes them as constants and
numba's on-disk cache is invalidated only by an edit of the kernel's own file.

Buffers and tables (float64, C order):

================  ==========  ================================================================
array             shape       columns / rows
================  ==========  ================================================================
flight inputs     (N, 23)     ``FLIGHT_INPUTS``: p, v (m, m/s, world), q (body to world, need
                              not be unit), w (rad/s, body), p_d, v_d, a_d (m, m/s, m/s^2,
                              world), psi (rad)
rate inputs       (N, 7)      ``RATE_INPUTS``: collective (N), w_cmd, w (rad/s, body)
gains             (30,)       ``GAINS``: per-axis gains, the inertia J (row-major, kg m^2) and
                              the scalar limits (SI units, ``flight.py``'s gain table)
mixer table       (9, 4)      ``MIXER_ROWS``: per rotor, the columns of A^-1 (thrust per unit
                              [T, tau_x, tau_y, tau_z]), f_min, f_max (N), f_min / c and
                              f_max / c (c: the collective column); last row the scalars
                              [1 / span_c, max lo_c - boost, -room at the floor, 0]
thrusts (out)     (N, 4)      N, rotors 1..4
================  ==========  ================================================================
"""

from __future__ import annotations

import math

import numpy as np

from aecom_gym.kernels import kernel
from aecom_gym.kernels.quat import cross, mat_vec, quat_conj_mul, quat_mul

__all__ = ["FLIGHT_INPUTS", "GAINS", "MIXER_ROWS", "OK", "NOT_FINITE", "OVERFLOW", "RATE_INPUTS",
           "columns", "flight_tick", "mix_rows", "pack", "rates_tick"]


def columns(fields: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    """``{name: slice}`` of fields ``(name, width)`` laid side by side, in order."""
    out, start = {}, 0
    for name, width in fields:
        out[name] = slice(start, start + width)
        start += width
    return out


def pack(fields: tuple[tuple[str, int], ...], **values) -> np.ndarray:
    """The (sum of widths,) float64 vector of ``fields`` holding ``values`` (one per name)."""
    cols = columns(fields)
    out = np.zeros(cols[fields[-1][0]].stop)
    for name, cols_of in cols.items():
        out[cols_of] = np.ravel(values[name])
    return out


#: (name, width) of the flight controller's input columns: the measured state first, in the
#: order of the sim's flight readings (``envs.sensing_kernels.FLIGHT_OUT``, which the sim's
#: sensor model writes into the buffer in place), then the reference
FLIGHT_INPUTS = (("position", 3), ("velocity", 3), ("quaternion", 4), ("angular_velocity", 3),
                 ("position_ref", 3), ("velocity_ref", 3), ("acceleration_ref", 3),
                 ("yaw_ref", 1))
_FLIGHT_COLUMNS = columns(FLIGHT_INPUTS)
_P, _V, _Q, _W, _P_D, _V_D, _A_D, _YAW = (
    _FLIGHT_COLUMNS[name].start for name in ("position", "velocity", "quaternion",
                                             "angular_velocity", "position_ref", "velocity_ref",
                                             "acceleration_ref", "yaw_ref"))
#: (name, width) of ``rates_to_thrusts``'s input columns
RATE_INPUTS = (("collective", 1), ("rates_cmd", 3), ("angular_velocity", 3))
_R_T, _R_CMD, _R_W = (c.start for c in columns(RATE_INPUTS).values())
#: (name, width) of the gain vector; ck_q is c_q * k_q
GAINS = (("k_pos", 3), ("c_pos", 3), ("c_q", 3), ("ck_q", 3), ("c_rate", 3), ("inertia", 9),
         ("gravity", 1), ("adaptation_rate", 1), ("mass_min", 1), ("mass_max", 1),
         ("min_force_z", 1), ("tan_tilt", 1))
(_K_POS, _C_POS, _C_Q, _CK_Q, _C_RATE, _J, _G, _RATE, _M_MIN, _M_MAX, _MIN_UZ,
 _TAN_TILT) = (c.start for c in columns(GAINS).values())
#: rows of the mixer table
MIXER_ROWS = ("collective", "roll", "pitch", "yaw", "f_min", "f_max", "lo_c", "hi_c", "limits")
_MIX_T, _MIX_X, _MIX_Y, _MIX_Z, _F_LO, _F_HI, _LO_C, _HI_C, _LIMITS = range(len(MIXER_ROWS))

#: kernel status: inputs accepted; an input is NaN or inf; all finite, but their sum overflows
OK, NOT_FINITE, OVERFLOW = 0, 1, 2


@kernel
def _fmin(a, b):
    """``np.minimum`` of two floats: a NaN in either gives NaN."""
    return a if (a <= b or a != a) else b


@kernel
def _fmax(a, b):
    """``np.maximum`` of two floats: a NaN in either gives NaN."""
    return a if (a >= b or a != a) else b


@kernel
def _check(buf):
    """``OK``, ``NOT_FINITE`` or ``OVERFLOW`` for an (N, k) input buffer, before any state
    changes (a rejected call leaves the controller as it was)."""
    total = 0.0
    for i in range(buf.shape[0]):
        for j in range(buf.shape[1]):
            x = buf[i, j]
            if not math.isfinite(x):
                return NOT_FINITE
            total += x
    return OK if math.isfinite(total) else OVERFLOW


# --- mixer -------------------------------------------------------------------------------------


@kernel
def mix_row(collective, torque, t, out):
    """``out`` (4,) N: one world's rotor thrusts for a collective (N) and torque (3,) N m, from
    the mixer table ``t`` (9, 4); ``A^-1 [T; tau]`` where every rotor fits its range, else
    ``_saturate``."""
    fits = True
    for r in range(4):
        f = (t[_MIX_T, r] * collective + t[_MIX_X, r] * torque[0] + t[_MIX_Y, r] * torque[1]
             + t[_MIX_Z, r] * torque[2])
        out[r] = f
        fits = fits and t[_F_LO, r] <= f <= t[_F_HI, r]  # (NaN: does not fit)
    if not fits:
        _saturate(collective, torque[0], torque[1], torque[2], t, out)


@kernel
def _saturate(collective, tau_x, tau_y, tau_z, t, out):
    """``out`` (4,) N: the saturated thrusts, priority roll/pitch > collective > yaw
    (``mixer.py``'s docstring)."""
    # Roll/pitch scaled by beta = 1 / max(1, spread / span, -min g / room), g being each rotor's
    # roll/pitch thrust in units of collective: the largest beta at which the spread fits the
    # rotor range and the rotor it unloads most stays at its minimum with the collective at the
    # ceiling max(T_cmd + boost, T_floor) (both limits are linear in beta).
    g_min, g_max = math.inf, -math.inf
    for r in range(4):
        out[r] = t[_MIX_X, r] * tau_x + t[_MIX_Y, r] * tau_y  # roll/pitch thrust, N
        g = out[r] / t[_MIX_T, r]
        g_min, g_max = _fmin(g_min, g), _fmax(g_max, g)
    # -room = -(ceiling - max lo_c), at most -1e-12 (no 0 / 0)
    neg_room = _fmin(t[_LIMITS, 1] - collective, t[_LIMITS, 2])
    ratio = _fmax(g_min / neg_room, (g_max - g_min) * t[_LIMITS, 0])
    beta = 1.0 / _fmax(ratio, 1.0)
    # Collective: the value nearest the command that fits the scaled spread.
    t_lo, t_hi = -math.inf, math.inf
    for r in range(4):
        g = (out[r] / t[_MIX_T, r]) * beta
        t_lo, t_hi = _fmax(t_lo, t[_LO_C, r] - g), _fmin(t_hi, t[_HI_C, r] - g)
        out[r] *= beta
    c = _fmin(_fmax(collective, t_lo), t_hi)
    # Yaw last: clipped to the headroom left on the rotors it loads and unloads.
    pos, neg = math.inf, math.inf
    for r in range(4):
        f = c * t[_MIX_T, r] + out[r]
        out[r] = f
        up, down, y = t[_F_HI, r] - f, f - t[_F_LO, r], t[_MIX_Z, r]
        a = abs(y)
        if y > 0:
            pos, neg = _fmin(pos, up / a), _fmin(neg, down / a)
        else:
            pos, neg = _fmin(pos, down / a), _fmin(neg, up / a)
    yaw = _fmin(_fmax(tau_z, -_fmax(neg, 0.0)), _fmax(pos, 0.0))
    for r in range(4):
        out[r] = _fmin(_fmax(out[r] + yaw * t[_MIX_Z, r], t[_F_LO, r]), t[_F_HI, r])


@kernel
def mix_rows(collective, torque, table, out):
    """``out`` (N, 4) N: ``mix_row`` of collectives (N,) N and torques (N, 3) N m; unchecked."""
    for i in range(out.shape[0]):
        mix_row(collective[i], torque[i], table, out[i])


# --- flight controller -------------------------------------------------------------------------


@kernel
def _outer_loop(x, m_hat, dt, gains, force):
    """One world's outer loop: ``force`` (3,) N, the tilt-limited U, from its input row ``x``
    (``FLIGHT_INPUTS``) and mass estimate ``m_hat`` kg. Returns (the projected m_hat after
    ``dt`` s, kg; |U|, N)."""
    s_z, phi_z = 0.0, 0.0
    for j in range(3):
        k = gains[_K_POS + j]
        v_e = x[_V + j] - x[_V_D + j]
        s_p = v_e + k * (x[_P + j] - x[_P_D + j])
        phi = x[_A_D + j] - k * v_e
        if j == 2:  # gravity, and the only channel the mass law reads
            phi += gains[_G]
            s_z, phi_z = s_p, phi
        force[j] = m_hat * phi - gains[_C_POS + j] * s_p
    m_hat = m_hat - (dt * gains[_RATE]) * (s_z * phi_z)
    m_hat = _fmin(_fmax(m_hat, gains[_M_MIN]), gains[_M_MAX])
    # Limit the tilt and keep U_z > 0, where the attitude is defined.
    h2 = force[0] * force[0] + force[1] * force[1]
    u_z = force[2]
    tan_tilt = gains[_TAN_TILT]
    if not (u_z >= gains[_MIN_UZ] and h2 <= (tan_tilt * tan_tilt) * (u_z * u_z)):
        u_z = _fmax(u_z, gains[_MIN_UZ])
        scale = _fmin(1.0, u_z * tan_tilt / math.sqrt(h2 + 1e-30))
        force[0] *= scale
        force[1] *= scale
        force[2] = u_z
    norm_u = math.sqrt(force[0] * force[0] + force[1] * force[1] + force[2] * force[2])
    return m_hat, norm_u


@kernel
def _attitude_error(force, norm_u, yaw, q, scratch, q_e):
    """One world's collective thrust (N) for the force command ``force`` (3,) of norm
    ``norm_u``, the heading ``yaw`` rad and the attitude ``q`` (4,); writes the canonical unit
    error ``q_e = q_d* (x) q`` (4,), its vector part ~ theta / 2. ``scratch``: (12,)."""
    # q_d = q_tilt (x) q_yaw with q_tilt ~ [|U| + U_z, -U_y, U_x, 0]; the error is normalised
    # once, at the end (|q_d* (x) q| = |q_d| |q|).
    q_tilt, q_yaw, q_d = scratch[0:4], scratch[4:8], scratch[8:12]
    q_tilt[0], q_tilt[1], q_tilt[2], q_tilt[3] = force[2] + norm_u, -force[1], force[0], 0.0
    half = 0.5 * yaw
    q_yaw[0], q_yaw[1], q_yaw[2], q_yaw[3] = math.cos(half), 0.0, 0.0, math.sin(half)
    quat_mul(q_tilt, q_yaw, q_d)
    quat_conj_mul(q_d, q, q_e)
    norm2 = q_e[0] * q_e[0] + q_e[1] * q_e[1] + q_e[2] * q_e[2] + q_e[3] * q_e[3]
    scale = math.copysign(1.0 / math.sqrt(norm2), q_e[0])  # the sign of w: w >= 0
    lateral = q_e[1] * q_e[1] + q_e[2] * q_e[2]
    for j in range(4):
        q_e[j] *= scale
    # Collective U . (R e3) = |U| (R_d e3) . (R_d R_e e3) = |U| (1 - 2 (x_e^2 + y_e^2)).
    return norm_u * (1.0 - 2.0 * lateral / norm2)


@kernel
def _gyroscopic(gains, w, j_w, out):
    """``out = w x (J w)``, the gyroscopic torque both attitude laws start from (``j_w``: a
    (3,) scratch for ``J w``)."""
    mat_vec(gains[_J:_J + 9], w, j_w)
    cross(w, j_w, out)


@kernel
def flight_tick(buf, m_hat, dt, gains, table, out):
    """One tick of the sliding-mode controller for N worlds.

    Args:
        buf: (N, 23) inputs (``FLIGHT_INPUTS``).
        m_hat: (N,) kg, the mass estimates, updated in place (after the check).
        dt: s, time since the previous tick.
        gains: (30,) ``GAINS``.
        table: (9, 4) the mixer table.
        out: (N, 4) N, written with the rotor thrusts.

    Returns:
        ``OK``, or ``NOT_FINITE`` / ``OVERFLOW`` with nothing written.
    """
    status = _check(buf)
    if status != OK:
        return status
    s = np.empty(25)  # scratch: U, J w, the torque, the error quaternion, three more
    force, j_w, torque, q_e, quats = s[0:3], s[3:6], s[6:9], s[9:13], s[13:25]
    for i in range(buf.shape[0]):
        x = buf[i]
        m_hat[i], norm_u = _outer_loop(x, m_hat[i], dt, gains, force)
        collective = _attitude_error(force, norm_u, x[_YAW], x[_Q:_Q + 4], quats, q_e)
        # Inner loop: tau = w x (J w) - C_q (w + K_q q_e_vec).
        w = x[_W:_W + 3]
        _gyroscopic(gains, w, j_w, torque)
        for j in range(3):
            torque[j] -= gains[_C_Q + j] * w[j] + gains[_CK_Q + j] * q_e[1 + j]
        mix_row(collective, torque, table, out[i])
    return OK


@kernel
def rates_tick(buf, gains, table, out):
    """The CTBR rate loop for N worlds: ``tau = w x (J w) - c_rate (w - w_cmd)``, then the mixer.

    Args:
        buf: (N, 7) inputs (``RATE_INPUTS``).
        gains: (30,) ``GAINS``.
        table: (9, 4) the mixer table.
        out: (N, 4) N, written with the rotor thrusts.

    Returns:
        ``OK``, or ``NOT_FINITE`` / ``OVERFLOW`` with nothing written.
    """
    status = _check(buf)
    if status != OK:
        return status
    s = np.empty(6)
    j_w, torque = s[0:3], s[3:6]
    for i in range(buf.shape[0]):
        w = buf[i, _R_W:_R_W + 3]
        _gyroscopic(gains, w, j_w, torque)
        for j in range(3):
            torque[j] -= gains[_C_RATE + j] * (w[j] - buf[i, _R_CMD + j])
        mix_row(buf[i, _R_T], torque, table, out[i])
    return OK
