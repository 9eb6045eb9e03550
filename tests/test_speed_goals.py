"""The goals over several ``bench --against`` runs (``aecom_gym.studies.speed_goals``)."""

import pytest

from aecom_gym.studies import speed, speed_against, speed_goals

IDS = ("AeCoM/hover-bend-v0", "AeCoM/aerial-grasp-v0")


def run(speedup: float, naive: tuple[float, float], vector: float, warm: float) -> dict:
    """A fake ``compare`` result of two rounds: this checkout's blocks ``speedup`` times the
    other's (the vector env's ``vector`` times, its physics twice that), its naive ratios
    ``naive`` (per ID), the second round's 0.1 higher."""
    def side(scale, over):
        v = 50.0 * (vector if scale != 1 else 1.0)
        return [{"ids": {i: {"blocks": [100.0 * scale] * 3, "steps_per_s": 100.0 * scale,
                             "over_physics": over[k] + 0.1 * r, "over_untimed": over[k] + 0.2,
                             "replay_exact": 1.0} for k, i in enumerate(IDS)},
                 "vector_blocks": [v] * 2, "vector": v,
                 "vector_physics_blocks": [100.0 * vector] * 2, "vector_physics": 100.0 * vector}
                for r in range(2)]
    return {"rev": "abc", "rounds": 2, "steps": 30, "raw_mj_step_us": (12.0, 14.5),
            "runs": {"this": side(speedup, naive), "abc": side(1, (2.0, 2.0))},
            "first_use": {"this": (9.0, warm), "abc": (1, 1)}, "end": "12:00 UTC"}


def test_figures_are_the_medians_of_a_run():
    f = speed_goals.figures(run(1.2, (1.2, 1.3), 0.8, 1.5), speed_against.round_ratios)
    assert f["single"] == {IDS[0]: pytest.approx(1.2), IDS[1]: pytest.approx(1.2)}
    assert f["naive"] == {IDS[0]: pytest.approx(1.25), IDS[1]: pytest.approx(1.35)}
    assert f["vector"] == pytest.approx(0.8) and f["ceiling"] == pytest.approx(1.6)
    assert f["warm"] == 1.5 and f["host"] == (12.0, 14.5)


def test_summary_counts_the_runs_at_each_goal():
    runs = [speed_goals.figures(m, speed_against.round_ratios) for m in
            (run(1.2, (1.1, 1.3), 0.8, 1.5), run(0.9, (1.1, 1.1), 1.1, 3.5),
             run(1.1, (1.3, 1.0), 0.9, 2.0))]
    table = speed_goals.summary_table(runs)
    assert "The goals over 3 runs (single env and naive ratio per ID: hover-bend / " \
           "aerial-grasp)" in table
    assert "| 1 12:00 UTC | 12.0 / 14.5 | 1.20 / 1.20 | 1.150 / 1.350 | 0.80 | 1.60 | 1.50 |" \
           in table
    # naive medians over runs: hover-bend 1.15, 1.15, 1.35; aerial-grasp 1.35, 1.15, 1.05
    assert "| median (range) | | 1.10 (0.90-1.20) / 1.10 (0.90-1.20) | 1.150 (1.150-1.350) / " \
           "1.150 (1.050-1.350) | 0.90 (0.80-1.10) | 1.80 (1.60-2.20) | 2.00 (1.50-3.50) |" in table
    assert "| runs at the goal | | 2 of 3 / 2 of 3 | 2 of 3 / 2 of 3 | 1 of 3 | | 2 of 3 |" \
           in table
    assert "Every ID at the naive-ratio goal at once: 1 of 3 runs." in table


def test_runs_need_against_and_must_be_positive(capsys):
    for argv, message in ((["--runs", "3"], "--runs needs --against"),
                          (["--against", "HEAD", "--runs", "0"],
                           "--rounds, --steps and --runs must be positive integers")):
        with pytest.raises(SystemExit):
            speed.main(argv)
        assert message in capsys.readouterr().err


def test_an_interrupted_series_prints_the_goals_of_the_runs_that_ended(monkeypatch, capsys):
    calls = []

    def compare(*args):
        calls.append(args)
        if len(calls) == 2:
            raise KeyboardInterrupt  # Ctrl-C during the second run
        return run(1.2, (1.1, 1.3), 0.8, 1.5)

    monkeypatch.setattr(speed_against, "compare", compare)
    with pytest.raises(KeyboardInterrupt):
        speed_against.main("abc", 2, 10, None, runs=3)
    out = capsys.readouterr().out
    assert "Run 1 of 3, ended" in out and "Run 2 of 3" not in out
    assert "The goals over 1 run (single env" in out
    assert "Every ID at the naive-ratio goal at once: 0 of 1 run." in out
