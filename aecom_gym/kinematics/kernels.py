"""The PCC and frame maths of the per-step estimators, as scalar kernels.

The observation's estimators (``aecom_gym.tasks.estimate``) run these once per world and
control step. They are the scalar form of ``aecom_gym.kinematics``' numpy functions, which
remain the public, validated API for arrays of any shape; ``tests/test_kernels.py`` checks
each kernel against its numpy counterpart. Angles in rad, lengths in m, quaternions
(w, x, y, z).
"""

from __future__ import annotations

import math

from aecom_gym.kernels import kernel
from aecom_gym.kinematics.pcc import _BETA_EPS, _TAYLOR_ALPHA


@kernel
def plane_angle(y, x, alpha):
    """The bending plane ``atan2(y, x)`` in (-pi, pi], 0 where ``alpha`` is below 1e-12 (the
    plane is then meaningless)."""
    if alpha < _BETA_EPS:
        return 0.0
    beta = math.atan2(y, x)
    return math.pi if beta == -math.pi else beta


@kernel
def pcc_from_axis(z0, z1, z2):
    """(alpha, beta) of a tip whose z axis in the base frame is ``(z0, z1, z2)`` (any positive
    scale): ``atan2(hypot(z0, z1), z2)``, precise near 0 where ``arccos(z2)`` is not."""
    alpha = math.atan2(math.hypot(z0, z1), z2)
    return alpha, plane_angle(z1, z0, alpha)


@kernel
def pcc_from_tendons(dl, radius):
    """(alpha, beta) from the four tendons' length changes ``dl`` (4,) m (tendons at 0, 90,
    180, 270 deg) routed at ``radius`` m."""
    k = 0.5 / radius
    c = (dl[2] - dl[0]) * k
    s = (dl[1] - dl[3]) * k
    alpha = math.hypot(c, s)
    return alpha, plane_angle(s, c, alpha)


@kernel
def pcc_tip_position(alpha, cos_beta, sin_beta, length, out):
    """``out`` (3,) m: the tip of a constant-curvature arc of ``length`` bent by ``alpha`` in
    the plane at beta, in its base frame (Taylor branch of sin(a)/a, (1 - cos a)/a below
    alpha = 1e-2)."""
    sa = math.sin(alpha)
    h = math.sin(0.5 * alpha)
    va = 2.0 * h * h  # 1 - cos(a) without cancellation
    if abs(alpha) < _TAYLOR_ALPHA:
        a2 = alpha * alpha
        f_sin = (a2 * (a2 - 20.0) + 120.0) / 120.0
        f_vers = alpha * (a2 * (a2 - 30.0) + 360.0) / 720.0
    else:
        f_sin, f_vers = sa / alpha, va / alpha
    radial = length * f_vers
    out[0] = radial * cos_beta
    out[1] = radial * sin_beta
    out[2] = length * f_sin
