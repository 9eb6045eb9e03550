"""The reversing-bend experiment (``aecom_gym.studies.reversing``)."""

import numpy as np
import pytest

from aecom_gym.envs.config import NO_SENSOR_NOISE
from aecom_gym.studies import reversing


@pytest.fixture(scope="module")
def runs():
    kw = {"episodes": 1, "betas_deg": (0.0,), "noise": NO_SENSOR_NOISE}
    return {"friction": reversing.run(**kw), "none": reversing.run(hole_friction=0.0, **kw)}


def test_paths_reverse_and_label_the_way_in_and_out(runs):
    through, around = runs["friction"]
    assert (through.path, around.path) == ("through", "around")
    np.testing.assert_allclose(np.rad2deg(through.alpha), [0, 20, 40, 20, 0, -20, -40, -20, 0])
    assert through.way_in.tolist() == [True, True, True, False, False, True, True, False, False]
    assert through.in_out_pairs() == [(1, 3), (0, 4), (5, 7), (0, 8)]
    assert around.in_out_pairs() == [(1, 3)]  # 40 deg reached from 0 and from 60
    assert np.all(through.min_tension > 0.5)  # the tension loop held every rope taut
    assert "| no friction" in reversing.table({"no friction": runs["none"]})


def test_friction_separates_the_way_in_from_the_way_out(runs):
    """Without friction the arm's shape depends on the command only, so tendon-PCC errs the
    same on the way in and out; the holes' capstan friction makes the arm lag behind its
    command both ways, and the two ways differ."""
    with_friction = reversing.summarise(runs["friction"])
    without = reversing.summarise(runs["none"])
    assert without.tendon_gap < 0.02
    assert with_friction.tendon_gap > without.tendon_gap + 0.05


def test_gear_play_is_inert_while_the_ropes_stay_taut(runs):
    """With 3 deg of gear play and a 3-step dead zone (twice the randomisation's top), the
    tension loop keeps each rope taut, so each spool rests on one flank of its play: the
    estimates move by well under the friction's own in/out difference."""
    kw = {"episodes": 1, "betas_deg": (0.0,), "noise": NO_SENSOR_NOISE}
    played = reversing.run(**kw, **reversing.CONFIGURATIONS["friction + 3x servo play"])
    assert all(np.all(r.min_tension > 0.5) for r in played)
    ideal, slack = reversing.summarise(runs["friction"]), reversing.summarise(played)
    assert abs(slack.tendon_in - ideal.tendon_in) < 0.1
    assert abs(slack.tendon_out - ideal.tendon_out) < 0.1
    assert abs(slack.tendon_gap - ideal.tendon_gap) < 0.05
    assert slack != ideal  # yet the play was there: the spools' path differs


def test_bad_bend_raises():
    with pytest.raises(ValueError, match="bend_deg"):
        reversing.run(bend_deg=90.0)
