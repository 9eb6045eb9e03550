"""The paper's claim measured against the simulator: IMU-PCC vs tendon-PCC under tip loads."""

import numpy as np
import pytest

from aecom_gym.validation import static_bend_errors


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def errors():
    return {g: static_bend_errors(g / 1000.0) for g in (0, 20, 50)}


def test_grid_is_taut(errors):
    # the common-mode loop keeps every tendon loaded, so the comparison is not about slack
    for e in errors.values():
        assert e.min_tension.min() > 0.5


def test_no_load_both_estimators_within_a_few_mm(errors):
    e = errors[0]
    assert rms(e.imu_error) < 4e-3
    assert rms(e.tendon_error) < 6e-3
    assert max(e.imu_error.max(), e.tendon_error.max()) < 8e-3


def test_imu_pcc_more_accurate_at_50g(errors):
    e = errors[50]
    assert rms(e.imu_error) < rms(e.tendon_error)


def test_tendon_pcc_degrades_with_load(errors):
    rms_by_load = [rms(errors[g].tendon_error) for g in (0, 20, 50)]
    assert rms_by_load == sorted(rms_by_load)
    assert rms_by_load[-1] > 1.3 * rms_by_load[0]
