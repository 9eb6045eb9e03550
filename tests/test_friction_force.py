"""The hole friction as a force without solver rows (aecom_gym.studies.friction_force): it
slides like the rows, costs less, and does not stick, which is why the model keeps the rows."""

import mujoco
import numpy as np
import pytest

from aecom_gym.friction import CapstanFriction
from aecom_gym.studies import friction_force, hysteresis


@pytest.fixture(scope="module")
def forms():
    return friction_force.formulations((2000.0,))


def _bent(model, refresh):
    """MjData of the bench ``model`` after 0.6 s of tendon 1 winding in by 6 mm, its friction
    applied by ``refresh`` every 20 steps."""
    data = mujoco.MjData(model)
    profile = 0.01 * np.arange(600) / 1000 / hysteresis.STROKE
    hysteresis.drive(model, 0, profile, refresh, 20, every=len(profile), data=data)
    return data


def test_the_force_carries_the_rows_bounds_as_ranges_and_adds_no_solver_rows(forms):
    rows, _ = forms["rows (the model)"]
    force, refresh = forms["force, c = 2000 N s/m"]
    with_rows = _bent(rows, hysteresis.rows_refresh(rows))
    with_force = _bent(force, refresh)
    holes = CapstanFriction(rows).friction_tendons.reshape(-1)
    assert (rows.tendon_frictionloss[holes] > 0).sum() >= 10  # the bent arm has rows
    assert not force.tendon_frictionloss.any()  # the force model's friction loss stays 0
    bound = force.actuator_forcerange[refresh.actuators, 1]
    assert (bound > 0).sum() >= 10 and np.array_equal(
        force.actuator_forcerange[refresh.actuators, 0], -bound)
    pushed = with_force.actuator_force[refresh.actuators]
    assert np.abs(pushed).max() > 0.01 and (np.abs(pushed) <= bound + 1e-12).all()
    # every friction row is gone: the rows model solves them, the force model does not
    frictional = with_rows.efc_type == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON
    assert frictional.sum() >= 10
    assert not (with_force.efc_type[:with_force.nefc]
                == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON).any()


def test_the_force_slides_like_the_rows_on_the_bench_cycle(forms):
    rows = hysteresis.cycle(model=forms["rows (the model)"][0]).width()
    force = hysteresis.cycle(model=forms["force, c = 2000 N s/m"][0],
                             refresh=forms["force, c = 2000 N s/m"][1]).width()
    # within the 10 % that the model's friction must keep, both the width's max and mean
    assert force == pytest.approx(rows, rel=0.1)


def test_only_the_rows_hold_a_load_below_the_bound(forms):
    rows = friction_force.hold_gap(*forms["rows (the model)"])
    force = friction_force.hold_gap(*forms["force, c = 2000 N s/m"])
    off = friction_force.hold_gap(*forms["no friction"])
    # both approaches leave the same gap when the spool stops ...
    assert force[0] == pytest.approx(rows[0], rel=0.1) and rows[0] > 20 * abs(off[0])
    # ... and after the hold the rows keep much of it, the force hardly any
    assert rows[1] > 0.3 * rows[0] and force[1] < 0.2 * rows[1]


def test_the_force_settles_the_validation_bends_as_no_friction_does():
    # four bends at no load, one sensor episode: the validation table's bends, a small grid
    shift = friction_force.validation_shift((2000.0,), loads_g=(0,), episodes=1,
                                            alphas=np.deg2rad([30.0, 60.0]),
                                            betas=np.deg2rad([0.0, 90.0]))
    assert shift["rows (the model)"] == 0.0  # the rows' table against itself
    off, force = shift["no friction"], shift["force, c = 2000 N s/m"]
    # the friction moves these bends' table by more than the 0.2 mm the issue allows, and a
    # friction that creeps over the 5 s of settling moves it nearly as far as none at all
    assert off > 0.2 and force > 0.2 and force > 0.6 * off
