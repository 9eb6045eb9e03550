"""The sim plant's per-step health checks of N worlds, as kernels: diverged physics, crashes.

``SimPlant.diverged`` and ``SimPlant.crashed`` call these once per control step; the limits
are ``plant.py``'s and ``view.py``'s (``DIVERGED_MARGIN``).
"""

from __future__ import annotations

from aecom_gym.kernels import kernel

#: rad/s or m/s: a generalized velocity beyond this is physics blowing up
MAX_SPEED = 1e3


@kernel
def runaway(qpos, qvel, limited_qpos, lo, hi, warnings, warnings0, out):
    """``out`` (N,) bool: a velocity at or above ``MAX_SPEED`` (or NaN), a limited joint (its
    qpos addresses ``limited_qpos``) outside [``lo``, ``hi``] (or NaN), or more MuJoCo warnings
    than at reset: ``warnings`` (N, nwarning) the counters now, ``warnings0`` (N,) their total
    at reset. Returns how many worlds are out (the step's one question about them all)."""
    count = 0
    for n in range(qpos.shape[0]):
        raised = 0
        for i in range(warnings.shape[1]):
            raised += warnings[n, i]
        bad = raised > warnings0[n]
        if not bad:
            for i in range(qvel.shape[1]):
                if not abs(qvel[n, i]) < MAX_SPEED:
                    bad = True
                    break
        if not bad:
            for j in range(limited_qpos.shape[0]):
                q = qpos[n, limited_qpos[j]]
                if not (q >= lo[j] and q <= hi[j]):
                    bad = True
                    break
        out[n] = bad
        count += bad
    return count


@kernel
def crashed(tension, load_limit, qpos, root, xmat_zz, setpoint, clearance, cos_tilt_limit,
            max_distance, out):
    """``out`` (N,) bool: a tension (N, 4) above ``load_limit`` N; with a free-flying UAV
    (``root`` >= 0, its free joint's qpos address) also its height below ``clearance`` m, its
    body z axis tilted past ``cos_tilt_limit`` (``xmat_zz`` (N,): R[2, 2]), or its distance
    from ``setpoint`` (N, 3) beyond ``max_distance`` m."""
    for n in range(tension.shape[0]):
        over = False
        for i in range(tension.shape[1]):
            if tension[n, i] > load_limit:
                over = True
        if root >= 0 and not over:
            d2 = 0.0
            for i in range(3):
                e = qpos[n, root + i] - setpoint[n, i]
                d2 += e * e
            over = (qpos[n, root + 2] < clearance or xmat_zz[n] < cos_tilt_limit
                    or d2 > max_distance * max_distance)
        out[n] = over
