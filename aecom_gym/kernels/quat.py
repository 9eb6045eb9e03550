"""Quaternion and small-vector helpers for kernels: (w, x, y, z) order, on 1-D arrays.

They write into ``out`` (a preallocated row or a scratch array) instead of returning new
arrays, so a kernel's loop over worlds allocates nothing. Called from another kernel, numba
inlines them; under ``NUMBA_DISABLE_JIT=1`` they are plain Python. Rotation matrices act on
column vectors, ``v_parent = R @ v_child``, and are stored row-major in 9 numbers.
"""

from __future__ import annotations

import math

from aecom_gym.kernels import kernel


@kernel
def quat_mul(a, b, out):
    """``out = a (x) b``, the Hamilton product (``out`` may not alias ``a`` or ``b``)."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@kernel
def canonical(q, out):
    """``out`` = ``q`` or ``-q`` (the same rotation), whichever has ``w >= 0``: the sign follows
    ``w``'s sign bit, so ``w = -0.0`` flips too (``out`` may be ``q``)."""
    flip = math.copysign(1.0, q[0]) < 0.0
    for i in range(4):
        out[i] = -q[i] if flip else q[i]


@kernel
def quat_conj_mul(a, b, out):
    """``out = conj(a) (x) b``: the rotation from frame a to frame b, in a."""
    out[0] = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    out[1] = a[0] * b[1] - a[1] * b[0] - a[2] * b[3] + a[3] * b[2]
    out[2] = a[0] * b[2] + a[1] * b[3] - a[2] * b[0] - a[3] * b[1]
    out[3] = a[0] * b[3] - a[1] * b[2] + a[2] * b[1] - a[3] * b[0]


@kernel
def quat_to_mat(q, out):
    """``out`` (9,) = R(q / |q|), row-major."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 1.0 / (w * w + x * x + y * y + z * z)
    out[0] = (w * w + x * x - y * y - z * z) * s
    out[1] = 2.0 * (x * y - w * z) * s
    out[2] = 2.0 * (x * z + w * y) * s
    out[3] = 2.0 * (x * y + w * z) * s
    out[4] = (w * w - x * x + y * y - z * z) * s
    out[5] = 2.0 * (y * z - w * x) * s
    out[6] = 2.0 * (x * z - w * y) * s
    out[7] = 2.0 * (y * z + w * x) * s
    out[8] = (w * w - x * x - y * y + z * z) * s


@kernel
def small_rotation(v0, v1, v2, out):
    """``out`` = the unit quaternion of the rotation vector ``(v0, v1, v2)`` rad."""
    angle = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    half = 0.5 * angle
    scale = math.sin(half) / angle if angle > 1e-12 else 0.5
    out[0] = math.cos(half)
    out[1] = v0 * scale
    out[2] = v1 * scale
    out[3] = v2 * scale


@kernel
def mat_vec(R, v, out):
    """``out = R @ v`` for a row-major (9,) ``R``."""
    for i in range(3):
        out[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2]


@kernel
def mat_t_vec(R, v, out):
    """``out = R^T @ v`` for a row-major (9,) ``R``."""
    for i in range(3):
        out[i] = R[i] * v[0] + R[3 + i] * v[1] + R[6 + i] * v[2]


@kernel
def cross(a, b, out):
    """``out = a x b`` (``out`` may not alias ``a`` or ``b``)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
