"""aecom_gym.baselines.search: random search with ASHA over an algorithm's declared space, as Ray
Tune trials of train.py's run; the shipped setting is the first trial, and the ranking, the
tables and best.yml agree with what the trials reported."""

import csv
import json

import numpy as np
import pytest
import yaml

pytest.importorskip("ray.tune")

from aecom_gym.baselines import search, training  # noqa: E402

HB = "AeCoM/hover-bend-v0"
TINY = ["--env", HB, "--algo", "ppo", "--samples", "3", "--timesteps", "1024", "--grace", "512",
        "--reduction", "2", "--eval-freq", "512", "--eval-episodes", "1", "--n-envs", "2",
        "--quiet"]


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    out = tmp_path_factory.mktemp("search")
    assert search.main([*TINY, "--out", str(out)]) == 0
    with (out / "search.csv").open() as f:
        return out, list(csv.DictReader(f))


@pytest.mark.parametrize("algo", sorted(search.SPACES))
def test_space_holds_the_shipped_setting_and_every_draw_is_a_valid_override(algo):
    from ray import tune  # noqa: F401 (the domains' sampling needs Tune)

    shipped = search.shipped_point(algo, HB)
    for name, (kind, *args) in search.SPACES[algo].items():
        if kind == "choice":
            assert shipped[name] in args[0], name
        else:
            assert args[0] <= shipped[name] <= args[1], name
    tuned = training.load_hyperparams(algo, HB)
    # the shipped point maps back onto the shipped table exactly
    assert tuned | search.to_overrides(algo, HB, shipped) == tuned
    rng = np.random.default_rng(0)
    for _ in range(20):
        point = {k: d.sample(random_state=rng) for k, d in search.tune_space(algo).items()}
        overrides = search.to_overrides(algo, HB, point)
        training.check_hyperparams(algo, tuned, overrides)
        width = point["net_width"]
        arch = overrides["policy_kwargs"]["net_arch"]
        assert arch == ({"pi": [width] * 2, "vf": [width] * 2} if algo == "ppo" else [width] * 2)


def test_each_trial_trains_its_setting_and_reports_the_recent_mean(searched):
    out, rows = searched
    assert len(rows) == 3
    shipped = search.shipped_point("ppo", HB)
    by_trial = {r["trial"]: r for r in rows}
    # the first trial is the shipped setting, and each run folder trained what its row says
    assert {k: type(v)(by_trial["t00000"][k]) for k, v in shipped.items()} == shipped
    for r in rows:
        cfg = json.loads((out / r["trial"] / "config.json").read_text())
        point = {k: type(v)(r[k]) for k, v in shipped.items()}
        expected = training.load_hyperparams("ppo", HB) | search.to_overrides("ppo", HB, point)
        assert cfg["hyperparams"] == expected
        with (out / r["trial"] / "eval.csv").open() as f:
            evals = [float(e["mean_return"]) for e in csv.DictReader(f)]
        reached = int(r["timesteps"])
        assert reached >= 512 and len(evals) == reached // 512
        assert float(r["recent_return"]) == pytest.approx(np.mean(evals[-search.RECENT:]))
        assert float(r["last_return"]) == pytest.approx(evals[-1])
        # a trial ASHA stopped may have evaluated once more before the stop reached it
        assert r["status"] in ("finished", "stopped early")
        done = cfg.get("done", False)
        assert (r["status"] == "finished") == done
        if done:
            assert reached == 1024


def test_ranking_and_best_yml(searched):
    out, rows = searched
    assert [int(r["rank"]) for r in rows] == [1, 2, 3]
    finished = [r for r in rows if r["status"] == "finished"]
    assert rows[0] in finished
    assert float(rows[0]["recent_return"]) == max(float(r["recent_return"]) for r in finished)
    assert rows[:len(finished)] == finished  # the trials stopped early come after
    best = yaml.safe_load((out / "best.yml").read_text())[HB]
    cfg = json.loads((out / rows[0]["trial"] / "config.json").read_text())
    assert best == cfg["hyperparams"]
    md = (out / "search.md").read_text()
    assert f"Best: {rows[0]['trial']}" in md and md.count("\n| ") == 4


def test_default_grace_is_an_evaluation_near_a_third_of_the_budget():
    args = search.parse_args(["--env", HB, "--timesteps", "100000"])
    assert args.grace == 30000 and args.timesteps == 100000
    assert search.parse_args(["--env", HB, "--timesteps", "20000"]).grace == 10000


@pytest.mark.parametrize("argv,message", [
    (["--env", "Nope-v0"], "unknown env"),
    (["--env", HB, "--algo", "a2c"], "unknown algo"),
    (["--env", HB, "--samples", "0"], "--samples must be positive"),
    (["--env", HB, "--reduction", "1"], "--reduction must be > 1"),
    (["--env", HB, "--timesteps", "1000", "--grace", "2000"], "--grace <= --timesteps"),
    (["--env", HB, "--grace", "5000", "--eval-freq", "10000"], "--eval-freq <= --grace"),
    (["--env", HB, "--timesteps", "45000"], "multiples of --eval-freq"),
    (["--env", HB, "--grace", "15000"], "multiples of --eval-freq"),
])
def test_bad_options_one_line_error(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        search.parse_args(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err
