"""python -m aecom_gym.bench --quick prints every row (times are printed, never asserted)."""

from aecom_gym.bench import README_BEGIN, README_END, main, write_readme


def test_quick_bench_prints_every_row(capsys, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\n")
    main(["--quick", "--readme", str(readme)])
    out = capsys.readouterr().out
    for row in ("mj_step in flight", "AeCoM/hover-bend-v0 | arm |", "AeCoM/circle-trace-v0 | ctbr",
                "AeCoM/aerial-grasp-v0 | arm+setpoint", "AeCoM/varying-tip-load-v0 | rotors",
                "gym.make", "| reset |", "| 1 world |", "| 2 worlds |", "| 8 worlds |",
                "one world's physics", "PPO, 1 env", "PPO, 8 envs", "Hopper-v5 |",
                "ratio hover-bend / Hopper-v5"):
        assert row in out, row
    assert "nan" not in out.split("PPO, 1 env")[1]  # Hopper really ran
    assert out.count("ratio hover-bend / Hopper-v5") == 2  # with 1 env and with 8
    text = readme.read_text()
    assert README_BEGIN in text and README_END in text and "8 worlds" in text
    write_readme(readme, "new table")  # replaces the block, does not append a second one
    assert readme.read_text().count(README_BEGIN) == 1 and "new table" in readme.read_text()
