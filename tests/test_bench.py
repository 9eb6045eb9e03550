"""python -m aecom_gym.bench --quick prints every row (times are printed, never asserted)."""

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym  # noqa: F401  (registers the IDs)
from aecom_gym.bench import (
    README_BEGIN,
    README_END,
    _flying_actions,
    _hover_pilot,
    main,
    write_readme,
)
from aecom_gym.envs.actions import ACTION_MODES


def test_quick_bench_prints_every_row(capsys, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\n")
    main(["--quick", "--readme", str(readme)])
    out = capsys.readouterr().out
    for row in ("mj_step in flight", "AeCoM/hover-bend-v0 | arm |", "AeCoM/circle-trace-v0 | ctbr",
                "AeCoM/aerial-grasp-v0 | arm+setpoint", "AeCoM/varying-tip-load-v0 | rotors",
                "gym.make", "| reset |", "| 1 world |", "| 2 worlds |", "| 8 worlds |",
                "one world's physics", "calls back to back", "us apart (busy Python",
                "PPO, 1 env", "PPO, 8 envs", "Hopper-v5 |",
                "ratio hover-bend / Hopper-v5"):
        assert row in out, row
    assert "nan" not in out.split("PPO, 1 env")[1]  # Hopper really ran
    assert out.count("ratio hover-bend / Hopper-v5") == 2  # with 1 env and with 8
    text = readme.read_text()
    assert README_BEGIN in text and README_END in text and "8 worlds" in text
    write_readme(readme, "new table")  # replaces the block, does not append a second one
    assert readme.read_text().count(README_BEGIN) == 1 and "new table" in readme.read_text()


@pytest.mark.parametrize("env_id, mode", [("AeCoM/hover-bend-v0", m) for m in ACTION_MODES]
                         + [("AeCoM/aerial-grasp-v0", "arm+setpoint")])
def test_bench_actions_keep_every_mode_flying(env_id, mode):
    """The bench times flight: its random arm commands plus its hover pilot (rotors, ctbr)
    keep the UAV near its start for the whole block, in every action mode."""
    env = gym.make(env_id, action_mode=mode).unwrapped
    env.reset(seed=0)
    start = env.data.qpos[0:3].copy()
    pilot = _hover_pilot(env)
    assert (pilot is None) == (mode in ("arm", "arm+setpoint"))
    for action in _flying_actions(env, 300):
        if pilot is not None:
            action[:4] = pilot(env.data)
        _, _, terminated, _, _ = env.step(action)
        assert not terminated
    assert np.linalg.norm(env.data.qpos[0:3] - start) < 0.15
