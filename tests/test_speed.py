"""aecom_gym.studies.speed: its figures are consistent with the times they come from, its tables
show those figures, and ``--write`` replaces exactly the marked block of a page.

Times themselves are never bounded (the machine is shared): what is checked is that each is a
finite positive measurement and that every ratio, rate and share is the one its times give.
"""

import math
import os
import re
import shutil
import statistics
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import aecom_gym
from aecom_gym.studies import speed as bench
from aecom_gym.studies.speed import BLOCK_BEGIN, BLOCK_END, write_page
from aecom_gym.studies.speed_replay import _flying_actions, _hover_pilot, _replayed_block
from aecom_gym.tasks.actions import ACTION_MODES

PAGE = Path(__file__).resolve().parents[1] / "docs" / "performance.md"


@pytest.fixture(scope="module")
def quick():
    """One quick bench run, shared by the tests below: (measurements, formatted tables)."""
    m = bench.measure(quick=True)
    return m, bench.format_tables(m)


def _positive(x) -> bool:
    return math.isfinite(x) and x > 0


def _table_row(tables: str, first_cells: str) -> list[str]:
    """The cells of the table row that starts with ``first_cells`` (e.g. "A | arm")."""
    for line in tables.splitlines():
        if line.startswith(f"| {first_cells} |"):
            return [c.strip() for c in line.strip("|").split("|")]
    raise AssertionError(f"no row {first_cells!r}")


def test_env_rows_cover_every_id_and_mode_with_consistent_figures(quick):
    m, tables = quick
    assert [(r["env"], r["mode"]) for r in m["env"]] == bench.env_rows()
    assert {r["env"] for r in m["env"]} == set(aecom_gym.ENV_IDS)
    assert _positive(m["raw_s"])
    for r in m["env"]:
        dt = gym.make(r["env"]).unwrapped.dt
        assert _positive(r["step_us"]) and _positive(r["physics_us"]), r
        assert r["ratio"] == pytest.approx(r["step_us"] / r["physics_us"], rel=1e-12)
        assert r["overhead_us"] == pytest.approx(r["step_us"] - r["physics_us"], rel=1e-12)
        assert r["rtf"] == pytest.approx(dt / (1e-6 * r["step_us"]), rel=1e-12)
        assert _positive(r["naive_us"])
        assert r["over_naive"] == pytest.approx(r["step_us"] / r["naive_us"], rel=1e-12)
        cells = _table_row(tables, f"{r['env']} | {r['mode']}")
        assert cells[2:] == [f"{r['step_us']:.0f}", f"{r['physics_us']:.0f}", f"{r['ratio']:.2f}",
                             f"{r['overhead_us']:.0f}", f"{r['naive_us']:.0f}",
                             f"{r['over_naive']:.2f}", f"{r['rtf']:.0f}x"]
    assert _positive(m["make"]["make_ms"]) and _positive(m["make"]["reset_ms"])


def test_vector_and_scaling_rows_follow_from_their_rates(quick):
    m, tables = quick
    assert sorted(m["vector"]) == [1, 2, 8]
    one, one_physics = m["vector"][1]
    for n, (rate, physics_rate) in m["vector"].items():
        assert _positive(rate) and _positive(physics_rate)
        cells = _table_row(tables, f"{n} world{'s' if n > 1 else ''}")
        assert cells[1:] == [f"{rate:,.0f}", f"{1e6 / rate:,.0f}", f"{rate / one:.2f}x",
                             f"{physics_rate / one_physics:.2f}x",
                             f"{1e6 / rate / m['one_world_physics_us']:.2f}"]
    assert _table_row(tables, "1 world")[3] == "1.00x"
    assert _positive(m["scaling"]["back_to_back"]) and _positive(m["scaling"]["with_gap"])
    assert f"| calls {m['gap_us']:.0f} us apart" in tables


def test_ppo_rows_hopper_really_ran_and_the_ratio_is_theirs(quick):
    m, tables = quick
    assert sorted(m["ppo"]) == [1, 8]
    ratios = re.findall(r"\| ratio hover-bend / Hopper-v5 \| ([0-9.]+) \|", tables)
    for (ours, hopper), printed in zip(m["ppo"].values(), ratios, strict=True):
        assert (ours["env"], hopper["env"]) == ("AeCoM/hover-bend-v0", "Hopper-v5")
        for r in (ours, hopper):
            assert _positive(r["steps_per_s"]), r
            assert 0 < r["env_share"] <= 1, r
        assert printed == f"{ours['steps_per_s'] / hopper['steps_per_s']:.2f}"


def test_write_replaces_exactly_the_marked_block(tmp_path):
    page = tmp_path / "performance.md"
    shutil.copy(PAGE, page)
    original = page.read_text()
    before, after = original.split(BLOCK_BEGIN)[0], original.split(BLOCK_END)[1]
    write_page(page, "| new | table |\n|---|---|\n")
    text = page.read_text()
    assert text == f"{before}{BLOCK_BEGIN}\n| new | table |\n|---|---|\n{BLOCK_END}{after}"
    write_page(page, "| new | table |\n|---|---|\n")
    assert page.read_text() == text  # idempotent: no second block, nothing appended


@pytest.mark.parametrize("text", ["# no markers\n", f"{BLOCK_BEGIN}\n{BLOCK_BEGIN}\n{BLOCK_END}\n",
                                  f"{BLOCK_END}\nx\n{BLOCK_BEGIN}\n"])
def test_write_refuses_a_page_without_one_ordered_block(tmp_path, text):
    page = tmp_path / "page.md"
    page.write_text(text)
    with pytest.raises(ValueError):
        write_page(page, "tables")
    assert page.read_text() == text


def test_main_write_puts_the_tables_in_the_page_and_prints_them(quick, tmp_path, monkeypatch,
                                                                capsys):
    m, tables = quick
    monkeypatch.setattr(bench, "measure", lambda quick: m)  # the fixture's run, not a new one
    page = tmp_path / "performance.md"
    shutil.copy(PAGE, page)
    bench.main(["--quick", "--write", str(page)])
    text = page.read_text()
    assert capsys.readouterr().out.strip() == tables
    assert text.split(BLOCK_BEGIN)[1].split(BLOCK_END)[0] == f"\n{tables}\n"
    assert text.split(BLOCK_BEGIN)[0] == PAGE.read_text().split(BLOCK_BEGIN)[0]
    assert text.split(BLOCK_END)[1] == PAGE.read_text().split(BLOCK_END)[1]


def test_main_write_checks_the_page_before_measuring(tmp_path, monkeypatch, capsys):
    def fail(quick):
        raise AssertionError("measured although the page has no block")

    monkeypatch.setattr(bench, "measure", fail)
    page = tmp_path / "README.md"
    page.write_text("# no markers\n")
    for target in (page, tmp_path / "missing.md"):
        with pytest.raises(SystemExit) as exit_info:
            bench.main(["--quick", "--write", str(target)])
        assert exit_info.value.code == 2 and "--write" in capsys.readouterr().err
    assert page.read_text() == "# no markers\n"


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


@pytest.mark.parametrize("env_id, mode", [("AeCoM/hover-bend-v0", "arm"),
                                           ("AeCoM/hover-bend-v0", "rotors"),
                                           ("AeCoM/aerial-grasp-v0", "arm+setpoint"),
                                           ("AeCoM/varying-tip-load-v0", "ctbr")])
def test_physics_replay_is_the_physics_the_env_ran(env_id, mode):
    """The "its physics" and "naive physics" columns replay exactly what the env's steps
    handed MuJoCo (the episode's drawn robot, each step's hole-friction bounds and
    coefficients, the controls, the floor gate), so both end where the env ended, bit for bit,
    in two episodes in a row; a replay with the reset's zero friction bounds would time a model
    without its friction rows."""
    block, _ = _replayed_block(env_id, mode, 25)
    for _ in range(2):
        env_s, physics_s, naive_s = block()
        assert env_s > 0 and physics_s > 0 and naive_s > 0
        # the env's physics skips work, never changes it: the naive replay ends there too
        assert np.array_equal(block.end["env"], block.end["replay"])
        assert np.array_equal(block.end["env"], block.end["naive"])


def test_cost_split_parts_add_up_to_the_step(quick):
    m, tables = quick
    from aecom_gym.studies.speed_split import PARTS

    assert set(m["split"]) == set(aecom_gym.ENV_IDS)
    for env_id, parts in m["split"].items():
        assert _positive(parts["total"]) and _positive(parts["physics"]), env_id
        assert _positive(parts["friction bounds"]) and parts["friction rows"] >= 0, env_id
        for k in ("sensing", "flight control", "task", "plant checks"):
            assert _positive(parts[k]), (env_id, k)
        assert math.isclose(sum(parts[k] for k in PARTS), parts["total"], rel_tol=1e-9)
        row = _table_row(tables, env_id.split("/", 1)[1])
        assert row[-1] == f"{parts['total']:.0f}"


def test_method_split_charges_each_method_once(capsys):
    from aecom_gym.studies import speed_split

    split = speed_split.method_split("AeCoM/circle-trace-v0", steps=40)
    assert math.isclose(sum(v for k, v in split.items() if k != "total"), split["total"],
                        rel_tol=1e-9)
    methods = [k for k in split if k not in ("outside", "total")]
    assert methods[0] == "SingleWorld._mj_step"  # the physics, biggest first
    assert {"CircleTraceTask.reward", "SensorModel.read", "EpisodeCore.end_step",
            "CapstanFriction.apply_world"} <= set(methods)
    assert all(split[k] > 0 for k in methods)  # every wrapped method ran
    speed_split.main(["AeCoM/hover-bend-v0", "--steps", "5"])
    assert "| SingleWorld._mj_step |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        speed_split.main(["--steps", "0"])


def test_physics_in_env_times_the_envs_mj_step_against_its_replay(capsys):
    """The env's own mj_step calls and their replay, over the same control steps: both
    positive and of one order (the env skips work the replay does, never adds substeps)."""
    from aecom_gym.studies import speed_split

    ours, naive = speed_split.physics_in_env("AeCoM/hover-bend-v0", steps=30)
    assert _positive(ours) and _positive(naive)
    assert 0.2 < ours / naive < 5.0
    speed_split.main(["AeCoM/circle-trace-v0", "--physics", "--steps", "5"])
    assert "the naive replay" in capsys.readouterr().out


def test_physics_in_env_counts_only_replays_that_end_in_the_envs_state(monkeypatch):
    """A replay that is not the env's physics (here: one substep short) never counts, so the
    measure says so instead of timing it."""
    from aecom_gym.studies import speed_split

    replayed = speed_split.replayed
    monkeypatch.setattr(speed_split, "replayed",
                        lambda m, d, s, b, n: replayed(m, d, s, b, n - 1))
    with pytest.raises(RuntimeError, match="0 of 3 replays ended in the env's state"):
        speed_split.physics_in_env("AeCoM/hover-bend-v0", steps=3)


def test_timer_cost_replays_the_visited_states_timed_and_paused(capsys, monkeypatch):
    from aecom_gym.envs.timers import PAUSE
    from aecom_gym.studies import speed_split

    on, off = speed_split.timer_cost("AeCoM/hover-bend-v0", steps=10, rounds=2)
    assert _positive(on) and _positive(off)
    assert 0.2 < off / on < 5.0
    speed_split.main(["AeCoM/circle-trace-v0", "--timers", "--steps", "5"])
    assert "paused, ratio" in capsys.readouterr().out
    monkeypatch.setattr(PAUSE, "_slot", None)
    with pytest.raises(RuntimeError, match="does not export mjcb_time"):
        speed_split.timer_cost("AeCoM/hover-bend-v0", steps=2, rounds=1)


def test_first_use_cold_compiles_and_warm_loads(quick):
    m, tables = quick
    cold, warm = m["first_use"]
    assert _positive(warm) and cold > warm  # the cold run compiles every kernel
    assert f"{cold:.1f} s / {warm:.2f} s" in tables


def test_against_measures_a_tree_and_tabulates_medians():

    from aecom_gym.studies import speed_against

    # this tree against itself, taking turns in blocks of 10 steps; the twin's envs made with a
    # kwarg (--env-kwargs), this one's with the defaults
    outs = speed_against.pair({"this": speed_against.ROOT, "twin": speed_against.ROOT}, "this",
                              20, "-", block=10, kwargs={"twin": {"hole_friction": 0.0}})
    run = outs["this"]
    assert run["env_kwargs"] == {} and outs["twin"]["env_kwargs"] == {"hole_friction": 0.0}
    turns = sorted([(t, "this") for t in run["turn_starts"]]
                   + [(t, "twin") for t in outs["twin"]["turn_starts"]])
    assert len(turns) == 2 * len(run["turn_starts"]) > 20
    assert [who for _, who in turns] == ["this", "twin"] * len(run["turn_starts"])
    assert set(run["ids"]) == set(aecom_gym.ENV_IDS) and _positive(run["vector"])
    assert len(run["ids"]["AeCoM/hover-bend-v0"]["blocks"]) == 2  # 20 steps in blocks of 10
    assert len(run["vector_blocks"]) == len(run["vector_physics_blocks"]) >= 4
    # this tree's MuJoCo stepping is part of its world-step: its rate is the faster
    assert _positive(run["vector_physics"]) and run["vector_physics"] > run["vector"]
    for row in run["ids"].values():
        # A ratio of two 10-step timings on a shared machine can land either side of
        # 1.0, so the test checks that it is measured, not what it is.
        assert _positive(row["steps_per_s"]) and _positive(row["over_physics"])
        assert _positive(row["over_untimed"])
        # both naive replays are the physics each step ran: they end where the env ended
        assert row["replay_exact"] == 1.0
    fake = {"rev": "abc", "rounds": 3, "steps": 10, "first_use": {"this": (9.0, 1.0),
                                                                   "abc": (0.5, 0.5)},
            "runs": {"this": [run, run, run], "abc": [run, run, run]},
            "raw_mj_step_us": (12.25, 19.5)}
    table = speed_against.format_table(fake)
    assert "took 12.2 us before the rounds and 19.5 us after." in table
    assert "made with" not in table  # no --env-kwargs: nothing to name
    named = speed_against.format_table({**fake, "env_kwargs": {"hole_friction": 0.0}})
    assert ("This checkout's envs are made with `hole_friction=0.0` (first use aside); `abc`'s "
            "with its defaults.") in named
    hover = run["ids"]["AeCoM/hover-bend-v0"]["steps_per_s"]
    assert f"| AeCoM/hover-bend-v0, steps/s | {hover:,.0f}" in table
    assert "| 1.00x (1.00-1.00) |" in table
    over = run["ids"]["AeCoM/aerial-grasp-v0"]["over_physics"]
    assert (f"| AeCoM/aerial-grasp-v0, env.step / naive physics (steps whose replays ended in "
            f"the env's state bit for bit, the rest left out: 100% / 100%) | {over:.3f} "
            f"({over:.2f}-{over:.2f}) | "
            f"{over:.3f} ({over:.2f}-{over:.2f}) | |") in table
    untimed = run["ids"]["AeCoM/hover-bend-v0"]["over_untimed"]
    assert (f"| AeCoM/hover-bend-v0, env.step / untimed naive physics (MuJoCo's profiling timers "
            f"paused, as the env's step pauses them) | {untimed:.3f} ({untimed:.2f}-"
            f"{untimed:.2f}) |") in table
    # the ceiling row: this checkout's MuJoCo stepping alone over the other's vector env
    physics = run["vector_physics"]
    ceiling = statistics.median(p / v for p, v in zip(run["vector_physics_blocks"],
                                                      run["vector_blocks"], strict=True))
    assert (f"its MuJoCo stepping alone, world-steps/s (against the other's whole vector env) | "
            f"{physics:,.0f} | {run['vector']:,.0f} | {ceiling:.2f}x "
            f"({ceiling:.2f}-{ceiling:.2f}) |") in table


def test_env_kwargs_need_against_and_must_be_valid(capsys):
    from aecom_gym.studies import speed

    for argv, message in ((["--env-kwargs", "hole_friction=0"], "--env-kwargs needs --against"),
                          (["--against", "HEAD", "--env-kwargs", "hole_friction=-1"],
                           "hole_friction must be a finite number >= 0"),
                          (["--against", "HEAD", "--env-kwargs", "no_such_kwarg=1"],
                           "unexpected keyword argument 'no_such_kwarg'")):
        with pytest.raises(SystemExit):
            speed.main(argv)
        assert message in capsys.readouterr().err


def test_against_an_unknown_revision_says_so():
    from aecom_gym.studies import speed_against

    with pytest.raises(SystemExit, match="--against no-such-rev"):
        speed_against.checkout("no-such-rev", Path("/tmp") / "aecom-no-such-rev")


def test_core_drift_samples_every_core_and_correlates(capsys):
    from aecom_gym.studies import core_drift

    runs = core_drift.sample(0.5, cores=2)
    assert len(runs) == 2 and all(r.shape[1] == 2 and len(r) >= 3 for r in runs)
    assert all(_positive(float(r[:, 1].min())) for r in runs)
    x = np.arange(100.0) % 7
    assert core_drift.autocorrelation(x, 7) == pytest.approx(1.0)
    assert math.isnan(core_drift.autocorrelation(np.ones(10), 1))
    assert -1.0 <= core_drift.cross_correlation(*runs) <= 1.0
    # pinned within the process's own affinity mask, unpinned where it allows one CPU
    assert core_drift.pins(3, [2, 5]) == ["2", "5", "2"]
    assert core_drift.pins(2, [3]) == core_drift.pins(2, None) == ["-", "-"]
    if hasattr(os, "sched_getaffinity"):
        assert core_drift.pinnable_cores() == sorted(os.sched_getaffinity(0))
    core_drift.main(["--seconds", "0.3"])
    assert "corr. at lag 1" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        core_drift.main(["--seconds", "0"])
