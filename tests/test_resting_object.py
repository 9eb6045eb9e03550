"""The resting-object study (``aecom_gym.studies.resting_object``): its variants time what they
name and leave the env's model as it was, and the cube it watches rests without ever coming to
a fixed point, which is what rules out a bit-identical skip of its contact."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from aecom_gym.studies import resting_object
from aecom_gym.studies.resting_object import SHARE, Rest, contact_cost, rest


def test_contact_cost_times_both_variants_and_restores_the_options(monkeypatch):
    made = []
    real_make = gym.make

    def make(*args, **kwargs):
        made.append(real_make(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(resting_object.gym, "make", make)
    cost = contact_cost(steps=4, blocks=2)
    assert cost["with contacts"] > 0 and cost["collision detection off"] > 0
    share = (cost["with contacts"] - cost["collision detection off"]) / cost["with contacts"]
    assert cost[SHARE] == pytest.approx(share)
    model = made[0].unwrapped.model
    assert not model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def test_the_resting_cube_creeps_and_stays_on_its_table():
    r = rest(steps=80, seed=0)
    assert r.speed.shape == (80,)
    s = r.summary(settle=20)
    # settled: far slower than anything a sensor resolves, yet never exactly still
    assert s["largest speed"] < 1e-6
    assert s["smallest speed"] > 0.0
    assert r.unchanged == 0
    assert abs(r.height) < 1e-3  # on the table, not fallen or lifted


def test_an_unchanged_pose_is_counted():
    r = Rest(np.array([1e-3, 0.0, 0.0]), unchanged=2, height=0.0)
    assert r.summary(settle=1) == {"steps": 2.0, "largest speed": 0.0, "smallest speed": 0.0,
                                   "unchanged steps": 2.0, "height over the table (m)": 0.0}


def test_main_refuses_a_rollout_shorter_than_the_settling(capsys):
    with pytest.raises(SystemExit):
        resting_object.main(["--steps", "10"])
    assert "more than the 20 settling steps" in capsys.readouterr().err
