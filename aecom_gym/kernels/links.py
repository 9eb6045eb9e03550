"""Latency links for kernels: a (slots, k) buffer of samples in flight, the newest last.

A sensor or bus with a delay of ``slots - 1`` steps holds its samples in one of these; each
step pushes the newest in at the end and the oldest, delivered, drops out of the front.
"""

from __future__ import annotations

from aecom_gym.kernels import kernel


@kernel
def push_row(buf, row):
    """The link ``buf`` (slots, k) moves on by one: every sample one slot towards the front,
    the oldest out, ``row`` (k,) in last."""
    last = buf.shape[0] - 1
    for j in range(last):
        for k in range(buf.shape[1]):
            buf[j, k] = buf[j + 1, k]
    for k in range(buf.shape[1]):
        buf[last, k] = row[k]
