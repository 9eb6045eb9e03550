"""The flight controller's in-place inputs: the sim plant's path to it."""

from __future__ import annotations

import numpy as np
import pytest

from aecom_gym.control import FlightParams, SlidingModeFlightController
from aecom_gym.model import load_model


def test_a_buffer_filled_in_place_flies_as_the_call():
    """``input_buffer`` + ``tick_filled`` (the sim plant's path: its sensor model writes the
    measured state into the buffer) gives ``__call__``'s thrusts and mass estimates, bit for
    bit, and rejects a non-finite input naming it."""
    params = FlightParams.from_model(load_model())
    rng = np.random.default_rng(2)
    n = 3
    q = rng.normal(size=(n, 4))
    args = dict(position=rng.normal(size=(n, 3)), velocity=rng.normal(size=(n, 3)),
                quaternion=q, angular_velocity=rng.normal(size=(n, 3)),
                position_ref=rng.normal(size=(n, 3)), velocity_ref=rng.normal(size=(n, 3)),
                acceleration_ref=rng.normal(size=(n, 3)), yaw_ref=rng.normal(size=n))
    called, filled = (SlidingModeFlightController(params) for _ in range(2))
    for c in (called, filled):
        c.reset(np.full(n, params.mass))
    want = called(**args, dt=0.02)
    buf = filled.input_buffer(n)
    assert buf.shape == (n, 23)
    start = 0
    for value in args.values():  # FLIGHT_INPUTS: __call__'s order, side by side
        width = 1 if value.ndim == 1 else value.shape[1]
        buf[:, start:start + width] = value.reshape(n, width)
        start += width
    got = filled.tick_filled(0.02)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(filled.mass_estimate, called.mass_estimate)
    buf[1, 7] = np.nan  # world 1's quaternion
    with pytest.raises(ValueError, match="quaternion contains NaN"):
        filled.tick_filled(0.02)
