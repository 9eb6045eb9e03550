"""aecom_gym.baselines.statistics (IQM, stratified bootstrap, probability of improvement,
performance profiles) and the benchmark over training seeds (``benchmark --runs``)."""

import csv
import math

import numpy as np
import pytest

pytest.importorskip("scipy")

from aecom_gym.baselines import benchmark, training  # noqa: E402
from aecom_gym.baselines import statistics as st  # noqa: E402

HB = "AeCoM/hover-bend-v0"


def test_iqm_of_known_arrays():
    assert st.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert st.iqm([1.0, 2.0, 3.0, 100.0]) == pytest.approx(2.5)
    assert st.iqm(np.arange(1, 13)) == pytest.approx(6.5)  # mean of 4..9
    assert st.pooled_iqm(np.arange(1, 5), np.arange(5, 9)) == pytest.approx(4.5)


def test_interval_contains_the_iqm_and_narrows_with_more_seeds():
    rng = np.random.default_rng(3)
    widths = []
    for n in (5, 20, 80):
        x = rng.normal(100.0, 10.0, size=n)
        centre, low, high = st.iqm_interval(x)
        assert centre == pytest.approx(st.iqm(x))
        assert low < centre < high
        widths.append(high - low)
    assert widths[0] > widths[1] > widths[2]
    assert widths[2] < 10  # ~2 * 1.96 * 10 / sqrt(0.8 * 80)


def test_stratified_bootstrap_resamples_within_each_stratum():
    small, large = np.arange(4.0), 1000.0 + np.arange(6.0)
    seen = []

    def mean_of_all(a, b, axis=-1):
        seen.append((a, b))
        return np.concatenate([a, b], axis=-1).mean(axis=-1)

    centre, low, high = st.stratified_interval([small, large], mean_of_all, n_resamples=2000)
    assert centre == pytest.approx(np.mean(np.r_[small, large]))
    # every resample keeps 4 values of the small task and 6 of the large, drawn from their own
    a, b = seen[-1]
    assert a.shape == (2000, 4) and b.shape == (2000, 6)
    assert np.isin(a, small).all() and np.isin(b, large).all()
    assert low < centre < high and high - low < 3  # the scale gap does not enter the interval
    # pooled into one stratum, resamples mix the tasks: an interval of hundreds
    _, low1, high1 = st.stratified_interval([np.r_[small, large]],
                                            lambda x, axis=-1: x.mean(axis=-1),
                                            n_resamples=2000)
    assert high1 - low1 > 300
    # one stratum of the default statistic is iqm_interval
    assert st.stratified_interval([large]) == st.iqm_interval(large)


def test_interval_edge_cases():
    centre, low, high = st.iqm_interval([3.0])
    assert centre == 3.0 and math.isnan(low) and math.isnan(high)
    assert st.iqm_interval([4.0, 4.0, 4.0]) == (4.0, 4.0, 4.0)
    assert st.iqm_interval([10.0, 20.0]) == pytest.approx((15.0, 10.0, 20.0))
    x = np.random.default_rng(1).normal(size=10)
    assert st.iqm_interval(x) == st.iqm_interval(x)  # reproducible


def test_probability_of_improvement():
    rng = np.random.default_rng(0)
    y = rng.normal(0.0, 1.0, size=10)
    x_runs = 10.0 + rng.normal(size=(4, 5))  # 4 runs x 5 episodes, all above every y
    assert st.probability_of_improvement(x_runs.ravel(), y) == 1.0
    assert st.improvement_interval(x_runs, y) == (1.0, 1.0, 1.0)
    assert st.improvement_interval(y[None, :] - 10.0, y)[0] == 0.0
    same = rng.normal(size=20)
    assert st.probability_of_improvement(same, same) == 0.5  # ties count a half
    assert st.probability_of_improvement([1.0, 3.0], [2.0]) == 0.5
    assert st.probability_of_improvement([1.0, 2.0, 3.0], [2.0]) == 0.5
    # identical distributions: near 0.5, its interval around it
    p, low, high = st.improvement_interval(rng.normal(size=(8, 10)), rng.normal(size=40))
    assert abs(p - 0.5) < 0.15 and low < p < high and low < 0.5 < high


def test_improvement_interval_resamples_whole_runs():
    # run 0 always wins, run 1 always loses: resampling runs (not episodes) decides the spread
    x_runs = np.array([[5.0] * 10, [-5.0] * 10])
    p, low, high = st.improvement_interval(x_runs, np.zeros(10))
    assert p == 0.5 and low == 0.0 and high == 1.0


def test_performance_profile():
    scores = np.array([0.2, 0.5, 0.5, 0.9, 1.3])
    taus = np.linspace(-1.0, 2.0, 61)
    profile = st.performance_profile(scores, taus)
    assert np.all(np.diff(profile) <= 0)  # non-increasing in tau
    assert np.all(profile[taus < scores.min()] == 1.0)
    assert np.all(profile[taus >= scores.max()] == 0.0)
    assert st.performance_profile(scores, [0.5])[0] == pytest.approx(0.4)  # strictly above
    centre, low, high = st.profile_interval(scores, [0.0, 0.5, 1.0])
    assert np.allclose(centre, st.performance_profile(scores, [0.0, 0.5, 1.0]))
    assert np.all(low <= centre) and np.all(centre <= high)
    assert st.normalise([0.0, 5.0, 10.0], random=0.0, best=10.0).tolist() == [0.0, 0.5, 1.0]


def _result(policy, env, returns):
    return benchmark.Result(policy, env, returns=list(returns), metric=[1.0] * len(returns),
                            slack_time=[0.0] * len(returns))


def test_seeds_report_across_envs_is_stratified(tmp_path):
    from aecom_gym.baselines import seeds

    ct = "AeCoM/circle-trace-v0"
    results, runs = [], {}
    for env, scale in ((HB, 1.0), (ct, 100.0)):  # the same task scores, very different scales
        results += [_result("random", env, [0.0, 0.0]),
                    _result("smc+tension", env, [10 * scale, 10 * scale]),
                    _result("my.zip", env, [3 * scale, 3 * scale])]
        for s, ret in enumerate((5.0, 8.0, 15.0)):
            name = f"{env}_ppo_s{s}"
            results.append(_result(name, env, [ret * scale, ret * scale]))
            runs[name] = {"algo": "ppo", "seed": s, "env_kwargs": {}}
    results.append(_result("variant_s0", HB, [1.0, 2.0]))
    runs["variant_s0"] = {"algo": "ppo", "seed": 0, "env_kwargs": {"episode_seconds": 1.0}}
    labels = {env: label for env, (_, _, label) in benchmark.TASK_METRICS.items()}
    md = seeds.write_seeds(results, runs, tmp_path, labels, seed=1000)
    with (tmp_path / "seeds.csv").open() as f:
        rows = list(csv.DictReader(f))
    (overall,) = [r for r in rows if r["env"] == seeds.ALL_ENVS]
    strata = [np.array([0.5, 0.8, 1.5])] * 2
    assert float(overall["normalised_iqm"]) == pytest.approx(0.9)  # 0.5, 0.8, 0.8, 1.5 kept
    assert (float(overall["normalised_ci_low"]), float(overall["normalised_ci_high"])) == \
        pytest.approx(st.stratified_interval(strata)[1:])
    assert overall["interval_over"] == "6 training runs in 2 envs, stratified by env"
    kinds = {(r["env"], r["policy"]): r["kind"] for r in rows}
    assert kinds[(ct, "my.zip")] == "policy" and kinds[(ct, "smc+tension")] == "baseline"
    (variant,) = [r for r in rows if r["env"].startswith(HB + " ")]
    assert variant["env"] == HB + ' {"episode_seconds": 1.0}' and variant["n"] == "1"
    assert variant["interval_over"] == "1 training seed" and variant["improvement"] == ""
    ppo_ct = next(r for r in rows if r["env"] == ct and r["policy"] == "ppo")
    assert float(ppo_ct["improvement"]) == pytest.approx(1 / 3)  # one run of 3 beats it
    assert ppo_ct["seeds"] == "0 1 2" and ppo_ct["improvement_over"] == "smc+tension"
    assert "| **ppo** | 6 training runs in 2 envs, stratified by env | 0.90 [" in md
    assert "(no interval)" in md  # the variant's one seed


def test_reward_shaped_runs_join_the_baselines_and_budgets_get_their_own_rows(tmp_path):
    """A run trained with ``reward=...`` only is compared with the registered env's baselines
    under a name that says so; one algorithm at two budgets gives a row per budget."""
    from aecom_gym.baselines import seeds

    grasp = "AeCoM/aerial-grasp-v0"
    assert seeds.split_kwargs({"reward": "staged", "object_range": 0.1}) == (
        {"object_range": 0.1}, {"reward": "staged"})
    results = [_result("random", grasp, [0.0, 0.0]), _result("grasp-fsm", grasp, [10.0, 10.0])]
    runs = {}
    for s, steps in ((0, 300_000), (1, 300_000), (2, 1_000_000)):
        name = f"hb_s{s}_{steps}"
        results.append(_result(name, HB, [float(s), float(s)]))
        runs[name] = {"algo": "ppo", "seed": s, "env_kwargs": {}, "timesteps": steps}
    results.append(_result("grasp_s0", grasp, [12.0, 12.0]))
    runs["grasp_s0"] = {"algo": "ppo", "seed": 0, "env_kwargs": {"reward": "staged"},
                        "timesteps": 500_000}
    labels = {env: label for env, (_, _, label) in benchmark.TASK_METRICS.items()}
    seeds.write_seeds(results, runs, tmp_path, labels)
    with (tmp_path / "seeds.csv").open() as f:
        rows = {(r["env"], r["policy"]): r for r in csv.DictReader(f)}
    shaped = rows[(grasp, "ppo reward=staged")]
    assert shaped["improvement_over"] == "grasp-fsm" and float(shaped["improvement"]) == 1.0
    assert rows[(HB, "ppo @300k")]["seeds"] == "0 1" and rows[(HB, "ppo @1M")]["seeds"] == "2"
    # an algorithm's budgets are listed smallest first, whatever order the runs came in
    reordered = [results[-2], *results[2:-2][::-1], *results[:2]]
    order = [g.policy for g in seeds.group(reordered, runs) if g.env == HB]
    assert order == ["ppo @300k", "ppo @1M"]


def test_budget_curve_points_are_the_iqm_over_each_budgets_runs(tmp_path):
    """Runs of one algorithm at three budgets give a budget curve: a table row and a plotted
    point per budget, each the IQM over that budget's runs with its interval, normalised by
    the env's random policy and best baseline; an algorithm at one budget gives none."""
    from aecom_gym.baselines import seeds

    results = [_result("random", HB, [0.0, 0.0]), _result("smc+tension", HB, [100.0, 100.0])]
    runs = {}
    for steps, rets in ((300_000, (40.0, 50.0, 60.0)), (1_000_000, (70.0, 75.0, 95.0)),
                        (3_000_000, (80.0, 90.0, 99.0))):
        for s, ret in enumerate(rets):
            name = f"hb_s{s}_{steps}"
            results.append(_result(name, HB, [ret - 1.0, ret + 1.0]))
            runs[name] = {"algo": "ppo", "seed": s, "env_kwargs": {}, "timesteps": steps}
    results.append(_result("sac_s0", HB, [30.0, 30.0]))
    runs["sac_s0"] = {"algo": "sac", "seed": 0, "env_kwargs": {}, "timesteps": 100_000}
    labels = {env: label for env, (_, _, label) in benchmark.TASK_METRICS.items()}
    md = seeds.write_seeds(results, runs, tmp_path, labels)
    points = seeds.budget_points(seeds.group(results, runs))
    assert list(points) == [HB] and list(points[HB]) == ["ppo"]  # SAC: one budget, no curve
    assert [g.steps for g in points[HB]["ppo"]] == [300_000, 1_000_000, 3_000_000]
    section = md[md.index("## Budget curve"):md.index("## Training runs")]
    rows = [line for line in section.splitlines() if line.startswith("| hover-bend")]
    assert len(rows) == 3
    low, high = st.iqm_interval(np.array([40.0, 50.0, 60.0]))[1:]
    assert f"| 300,000 | 0 1 2 | 50.0 [{low:.1f}, {high:.1f}] |" in rows[0]
    # three runs: the IQM keeps all three (mean 80), over random 0 and best baseline 100
    assert "| 80.0 [70.0, 95.0] |" in rows[1] and rows[1].endswith("| 0.80 [0.70, 0.95] |")
    assert (tmp_path / "budget_curve.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    for seed in (0, 1):
        result = training.run(training.TrainConfig(
            env=HB, seed=seed, timesteps=1024, n_envs=2, eval_freq=1024, eval_episodes=1,
            checkpoint_freq=512, compare_episodes=0, progress=False, video=False, out=out))
        assert result.status == "finished"
    return out


def test_policies_of_one_name_in_two_folders_get_a_row_each(two_runs, tmp_path):
    import shutil

    other = tmp_path / "other" / "hover-bend_ppo_s0"
    shutil.copytree(two_runs / "hover-bend_ppo_s0", other)
    out = tmp_path / "bench"
    benchmark.main(["--policies", str(two_runs / "hover-bend_ppo_s0"), str(other), "--envs", HB,
                    "--episodes", "1", "--no-baselines", "--out", str(out)])
    with (out / "benchmark.csv").open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    first, second = rows["hover-bend_ppo_s0"], rows["hover-bend_ppo_s0 (other)"]
    assert first["return_mean"] == second["return_mean"]  # the same model, the same episodes
    with pytest.raises(SystemExit):  # a third of that name in a folder named alike: an error
        benchmark.main(["--policies", str(two_runs / "hover-bend_ppo_s0"), str(other),
                        str(other), "--envs", HB, "--episodes", "1", "--no-baselines",
                        "--out", str(out)])


def test_benchmark_over_training_seeds(two_runs, tmp_path, capsys):
    out = tmp_path / "bench"
    benchmark.main(["--runs", str(two_runs), "--episodes", "2", "--out", str(out)])
    with (out / "seeds.csv").open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    ppo = rows["ppo"]
    assert ppo["env"] == HB and ppo["kind"] == "learned" and ppo["seeds"] == "0 1"
    assert ppo["n"] == "2" and ppo["interval_over"] == "2 training seeds"
    with (out / "benchmark.csv").open() as f:  # each run's own row, same episodes
        per_run = {r["policy"]: r for r in csv.DictReader(f)}
    means = [float(per_run[f"hover-bend_ppo_s{s}"]["return_mean"]) for s in (0, 1)]
    assert float(ppo["return_iqm"]) == pytest.approx(np.mean(means))  # IQM of 2: the mean
    assert float(ppo["return_ci_low"]) == pytest.approx(min(means))
    assert float(ppo["return_ci_high"]) == pytest.approx(max(means))
    baselines = [r for r in rows.values() if r["kind"] == "baseline"]
    assert {"smc+tension", "smc+tension+imu"} <= {r["policy"] for r in baselines}
    assert all(r["interval_over"] == "2 evaluation episodes" for r in baselines)
    assert rows["random"]["interval_over"] == "2 evaluation episodes"
    best = max(baselines, key=lambda r: float(per_run[r["policy"]]["return_mean"]))
    assert ppo["improvement_over"] == best["policy"]
    assert 0.0 <= float(ppo["improvement_ci_low"]) <= float(ppo["improvement"]) \
        <= float(ppo["improvement_ci_high"]) <= 1.0
    assert ppo["normalised_iqm"] != "" and best["normalised_iqm"] != ""
    assert float(best["normalised_iqm"]) == pytest.approx(1.0)  # IQM of 2: the mean
    assert float(rows["random"]["normalised_iqm"]) == pytest.approx(0.0, abs=1e-9)
    md = (out / "seeds.md").read_text()
    assert "| **ppo** | learned | 2 training seeds |" in md
    assert f"| {best['policy']} | baseline | 2 evaluation episodes |" in md
    assert "scipy.stats.bootstrap" in md
    assert (out / "performance_profiles.png").stat().st_size > 5000
    assert (out / "learning_curves.png").stat().st_size > 5000
    assert "## Training runs" in md and "| hover-bend_ppo_s1 | 1024 |" in md
    assert "# Benchmark over training seeds" in capsys.readouterr().out


def test_checkpoints_scored_as_budgets_give_the_budget_curve(two_runs, tmp_path, capsys):
    """``--budgets 512`` scores each run's 512-step checkpoint, with the normalisation saved
    beside it, as a run of that budget: a row per budget, the curve, and the training table
    of the runs alone."""
    import pickle

    from aecom_gym.deployment.policy import LearnedPolicy

    ckpt = two_runs / "hover-bend_ppo_s0" / "checkpoints"
    early = LearnedPolicy(ckpt / "model_512_steps.zip")
    assert early.name == "hover-bend_ppo_s0 @512" and early.config["seed"] == 0
    with (ckpt / "model_vecnormalize_512_steps.pkl").open("rb") as f:
        np.testing.assert_allclose(early._mean, pickle.load(f).obs_rms.mean, rtol=1e-6)
    assert not np.allclose(early._mean, LearnedPolicy(two_runs / "hover-bend_ppo_s0")._mean)
    out = tmp_path / "bench"
    benchmark.main(["--runs", str(two_runs), "--budgets", "512", "--envs", HB,
                    "--episodes", "2", "--out", str(out)])
    with (out / "seeds.csv").open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    assert rows["ppo @512"]["seeds"] == "0 1" and rows["ppo @1.024k"]["seeds"] == "0 1"
    md = (out / "seeds.md").read_text()
    assert md.startswith("# Benchmark over training seeds\n\n2 runs and 2 of their checkpoints")
    section = md[md.index("## Budget curve"):md.index("## Training runs")]
    assert "| hover-bend-v0 | ppo | 512 | 0 1 |" in section
    assert "| hover-bend-v0 | ppo | 1,024 | 0 1 |" in section
    table = md[md.index("## Training runs"):]
    assert table.count("| hover-bend_ppo_s") == 2 and "@" not in table
    assert (out / "budget_curve.png").stat().st_size > 5000
    for argv, message in ((["--budgets", "700"], "has no checkpoint at 700 env steps"),
                          (["--budgets", "5000"], "has no checkpoints up to it"),
                          (["--budgets", "0"], "--budgets must be positive")):
        with pytest.raises(SystemExit):
            benchmark.main(["--runs", str(two_runs), *argv, "--out", str(tmp_path / "x")])
        assert message in capsys.readouterr().err
    with pytest.raises(SystemExit):
        benchmark.main(["--budgets", "512", "--out", str(tmp_path / "x")])
    assert "--budgets scores the checkpoints of --runs" in capsys.readouterr().err


def test_learning_curves_take_the_iqm_of_the_runs_at_each_evaluation():
    from aecom_gym.baselines.curves import aggregate

    short = (np.array([10.0, 20.0]), np.array([1.0, 2.0]))
    longer = [(np.array([10.0, 20.0, 30.0]), np.array([v, v + 1, v + 2])) for v in (3.0, 5.0)]
    t, centre, low, high = aggregate([short, *longer])
    assert t.tolist() == [10.0, 20.0, 30.0]
    assert centre.tolist() == pytest.approx([3.0, 4.0, 6.0])  # 30: the two longer runs only
    assert low.tolist() == [1.0, 2.0, 5.0] and high.tolist() == [5.0, 6.0, 7.0]


def test_runs_option_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        benchmark.main(["--runs", str(tmp_path), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    assert "neither a train.py run folder" in capsys.readouterr().err


def test_runs_of_one_name_in_two_sweeps_are_told_apart_by_their_folder(two_runs, tmp_path):
    import shutil

    copy = tmp_path / "budget-1m" / "hover-bend_ppo_s0"
    shutil.copytree(two_runs / "hover-bend_ppo_s0", copy)
    runs, folders = benchmark.load_runs([two_runs / "hover-bend_ppo_s0", copy])
    assert sorted(runs) == ["hover-bend_ppo_s0", "hover-bend_ppo_s0 (budget-1m)"]
    assert folders["hover-bend_ppo_s0 (budget-1m)"] == copy.resolve()
    again = tmp_path / "other" / "budget-1m" / "hover-bend_ppo_s0"  # a folder of that name too
    shutil.copytree(copy, again)
    with pytest.raises(ValueError, match="two runs named hover-bend_ppo_s0 \\(budget-1m\\)"):
        benchmark.load_runs([two_runs / "hover-bend_ppo_s0", copy, again])
