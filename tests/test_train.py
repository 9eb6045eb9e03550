"""train.py: short real training runs, resume, interrupt safety, bad options, reproducibility."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import train
from aecom_gym.baselines import training
from aecom_gym.deployment.policy import LearnedPolicy

ROOT = Path(__file__).resolve().parents[1]
FAST = ["--env", "AeCoM/hover-bend-v0", "--n-envs", "2", "--eval-freq", "1000",
        "--eval-episodes", "1", "--compare-episodes", "0", "--no-progress", "--no-video"]


def read_config(run: Path) -> dict:
    return json.loads((run / "config.json").read_text())


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_short_run_writes_loadable_model_and_resumes(tmp_path, algo):
    steps = 1024 if algo == "ppo" else 1200
    extra = [] if algo == "ppo" else ["--hyperparams", "learning_starts=200"]
    assert train.main([*FAST, "--algo", algo, "--timesteps", str(steps), "--out", str(tmp_path),
                       *extra]) == 0
    (run,) = tmp_path.iterdir()
    cfg = read_config(run)
    assert cfg["status"] == "finished" and cfg["num_timesteps"] >= steps
    # config.json records the table the run was given, not what SB3 wrote into it (use_sde)
    shipped = training.load_hyperparams(algo, "AeCoM/hover-bend-v0")
    assert cfg["hyperparams"] == shipped | ({} if algo == "ppo" else {"learning_starts": 200})
    for name in ("model.zip", "vecnormalize.pkl", "eval.csv", "eval.png"):
        assert (run / name).is_file(), name
    assert not (run / "eval.mp4").exists()  # --no-video
    assert any((run / "tb").iterdir())
    policy = LearnedPolicy(run)
    obs = np.zeros(policy.observation_size, np.float32)
    action, _ = policy.predict(obs)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1)
    before = np.load(run / "evaluations.npz")["timesteps"].tolist()
    # an off-policy run keeps its replay buffer, so a resume goes on learning from it
    assert (run / training.REPLAY_BUFFER).is_file() == (algo != "ppo")
    if algo != "ppo":
        from stable_baselines3.common.save_util import load_from_pkl

        buffer = load_from_pkl(run / training.REPLAY_BUFFER)
        assert buffer.size() * buffer.n_envs == steps  # every transition of the run
    assert train.main(["--resume", str(run), "--timesteps", str(2 * steps),
                       "--compare-episodes", "0", "--no-progress", "--no-video"]) == 0
    cfg = read_config(run)
    assert cfg["num_timesteps"] >= 2 * steps
    assert len(cfg["commands"]) == 2 and len(cfg["throughput"]) == 2
    if algo != "ppo":  # the resume went on with the saved buffer: it holds both sessions'
        buffer = load_from_pkl(run / training.REPLAY_BUFFER)
        assert buffer.size() * buffer.n_envs == 2 * steps
    # the resumed run keeps the earlier evaluations (before: only the new ones were kept)
    after = np.load(run / "evaluations.npz")
    assert len(before) >= 1 and after["timesteps"].tolist()[:len(before)] == before
    assert len(after["timesteps"]) > len(before)
    assert len(after["results"]) == len(after["ep_lengths"]) == len(after["timesteps"])


def test_same_seed_same_learning_curve(tmp_path):
    args = [*FAST, "--timesteps", "2048", "--seed", "3"]
    assert train.main([*args, "--out", str(tmp_path / "a")]) == 0
    assert train.main([*args, "--out", str(tmp_path / "b")]) == 0
    curves = []
    for side in "ab":
        (run,) = (tmp_path / side).iterdir()
        rows = (run / "eval.csv").read_text().splitlines()[1:]
        curves.append([row.split(",")[1] for row in rows])  # mean_return column
    assert len(curves[0]) == 2 and curves[0] == curves[1]


def test_callbacks_load_matplotlib_before_training(tmp_path):
    # a Ctrl-C inside a C extension's first initialisation surfaces as an ImportError, which no
    # handler saves the run on: the curve drawing's matplotlib must load before training starts
    code = (
        "import pathlib, sys, gymnasium as gym, aecom_gym\n"
        "from stable_baselines3.common.vec_env import DummyVecEnv\n"
        "from aecom_gym.baselines.training import make_callbacks\n"
        "assert 'matplotlib._path' not in sys.modules\n"
        "venv = DummyVecEnv([lambda: gym.make('AeCoM/hover-bend-v0')])\n"
        "make_callbacks({'n_envs': 1, 'eval_episodes': 1, 'eval_freq': 100, 'algo': 'ppo'},\n"
        f"               pathlib.Path({str(tmp_path)!r}), venv, [], 0.0)\n"
        "assert {'matplotlib._path', 'matplotlib.pyplot'} <= set(sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_ctrl_c_saves_model_and_resume_continues(tmp_path):
    cmd = [sys.executable, "train.py", *FAST, "--timesteps", "200000", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    eval_csv = None
    while time.time() < deadline:  # wait until training is under way (first evaluation)
        runs = list(tmp_path.iterdir())
        if runs and (runs[0] / "eval.csv").is_file():
            eval_csv = runs[0] / "eval.csv"
            break
        time.sleep(0.5)
    assert eval_csv is not None, proc.communicate(timeout=5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()[-2000:]
    run = eval_csv.parent
    cfg = read_config(run)
    assert cfg["status"] == "interrupted"
    assert 0 < cfg["num_timesteps"] < 200000
    LearnedPolicy(run)  # loadable
    stopped_at = cfg["num_timesteps"]
    assert train.main(["--resume", str(run), "--timesteps", str(stopped_at + 512),
                       "--compare-episodes", "0", "--no-progress", "--no-video"]) == 0
    assert read_config(run)["num_timesteps"] >= stopped_at + 512


def test_a_killed_run_resumes_from_its_newest_checkpoint(tmp_path):
    """SIGKILL leaves no save at the end, only the start's model.zip, the checkpoints and the
    evaluations written since: the resume loads the newest checkpoint, drops the evaluations
    past it and records the restart, and the finished curve has each evaluation once."""
    cmd = [sys.executable, "train.py", *FAST, "--timesteps", "200000", "--checkpoint-freq",
           "2000", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline, run = time.time() + 180, None
    while time.time() < deadline and proc.poll() is None:  # until the second checkpoint
        found = list(tmp_path.glob("*/checkpoints/model_vecnormalize_4000_steps.pkl"))
        if found:
            run = found[0].parents[1]
            break
        time.sleep(0.2)
    assert run is not None, proc.communicate(timeout=5)[1].decode()[-2000:]
    time.sleep(1.0)  # past the checkpoint, an evaluation or more, not yet the next checkpoint
    proc.kill()
    proc.wait(timeout=30)
    killed = read_config(run)
    assert killed["status"] == "running" and killed["num_timesteps"] == 0  # the start's save
    newest = max(int(p.name.split("_")[1])
                 for p in (run / "checkpoints").glob("model_*_steps.zip"))
    assert newest >= 4000
    assert train.main(["--resume", str(run), "--timesteps", str(newest + 2000),
                       "--compare-episodes", "0", "--no-progress", "--no-video"]) == 0
    cfg = read_config(run)
    assert cfg["status"] == "finished" and cfg["num_timesteps"] >= newest + 2000
    (restart,) = cfg["restarts"]
    assert restart["from"] == f"model_{newest}_steps.zip" and restart["env_steps"] == newest
    killed_session, resumed = cfg["throughput"]  # the killed session's training is counted
    assert killed_session["killed"] and killed_session["env_steps"] == newest
    assert killed_session["wall_s"] > 0 and "killed" not in resumed
    steps = [int(float(r["timesteps"])) for r in training.read_rows(run / "eval.csv")]
    assert steps == sorted(set(steps)) and steps[0] == 1000 and steps[-1] > newest
    with np.load(run / "evaluations.npz") as npz:
        assert npz["timesteps"].tolist() == steps


HB = "AeCoM/hover-bend-v0"


@pytest.mark.parametrize("argv,message", [
    (["--env", "AeCoM/nope-v0"], "unknown env 'AeCoM/nope-v0'; allowed: AeCoM/hover-bend-v0"),
    (["--env", HB, "--algo", "dqn"], "unknown algo 'dqn'; allowed: ppo"),
    (["--env", HB, "--env-kwargs", "action_mode"], "malformed --env-kwargs entry"),
    (["--env", HB, "--timesteps", "-5"], "--timesteps must be positive"),
    ([], "--env is required"),
    # before: tracebacks, and an empty run folder left behind
    (["--env", HB, "--hyperparams", "bogus_key=1"], "ppo has no hyperparameter 'bogus_key'"),
    (["--env", HB, "--hyperparams", "learning_rate=abc"], "learning_rate='abc': expected a "
                                                          "number"),
    (["--env", HB, "--env-kwargs", "bogus=1"], "--env-kwargs {'bogus': 1}"),
    (["--env", HB, "--seed", "-1"], "--seed must be >= 0"),
    (["--env", HB, "--torch-threads", "0"], "--torch-threads must be positive"),
])
def test_bad_options_one_line_error(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        train.main([*argv, "--out", str(tmp_path / "runs")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and err[-1].startswith("usage") is False
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("where", ["make_venv", "save_run"])
def test_ctrl_c_during_start_up_leaves_no_run_folder(tmp_path, capsys, monkeypatch, where):
    """Ctrl-C while the envs are built, or during the first save after the folder was made."""
    real = getattr(training, where)

    def interrupted(*args, **kwargs):
        if where == "save_run":
            real(*args, **kwargs)  # the folder and its files exist when the interrupt comes
        raise KeyboardInterrupt("SIGINT")

    monkeypatch.setattr(training, where, interrupted)
    assert train.main([*FAST, "--timesteps", "512", "--out", str(tmp_path / "runs")]) == 130
    assert "interrupted during start-up" in capsys.readouterr().err.strip().splitlines()[-1]
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_resume_of_non_run_folder_is_an_error(tmp_path, capsys):
    assert train.main(["--resume", str(tmp_path)]) == 2
    assert "not a train.py run folder" in capsys.readouterr().err


def test_env_kwargs_parse_literals():
    assert train.parse_env_kwargs(["action_mode=rotors", "tip_mass=(0, 0.02)",
                                   "sensor_noise=False"]) == {
        "action_mode": "rotors", "tip_mass": (0, 0.02), "sensor_noise": False}


def test_bare_zip_loads_with_its_algorithm(tmp_path):
    assert train.main([*FAST, "--algo", "ppo", "--timesteps", "512", "--out", str(tmp_path)]) == 0
    (run,) = tmp_path.iterdir()
    bare = tmp_path / "bare.zip"
    bare.write_bytes((run / "model.zip").read_bytes())
    policy = LearnedPolicy(bare)
    assert type(policy.model).__name__ == "PPO"
    assert policy.predict(np.zeros(policy.observation_size, np.float32))[0].shape == (4,)


def test_run_in_a_thread_reports_each_evaluation(tmp_path):
    """The callable entry point off the main thread (as in a Ray Tune trial): before, installing
    the signal handlers raised ValueError there."""
    import threading

    reports, errors = [], []
    cfg = training.TrainConfig(env="AeCoM/hover-bend-v0", timesteps=1024, n_envs=2,
                               eval_freq=512, eval_episodes=1, compare_episodes=0,
                               progress=False, video=False, run_dir=tmp_path / "exact")
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)

    def target():
        try:
            reports.append(training.run(cfg, report=reports.append))
        except BaseException as err:  # noqa: BLE001 (re-raised in the test's thread)
            errors.append(err)

    thread = threading.Thread(target=target)
    thread.start()
    thread.join()
    assert not errors, errors
    *rows, result = reports
    assert result == training.RunResult(tmp_path / "exact", "finished")
    assert [r["timesteps"] for r in rows] == [512, 1024]
    csv_returns = [float(line.split(",")[1])
                   for line in (tmp_path / "exact" / "eval.csv").read_text().splitlines()[1:]]
    assert [r["mean_return"] for r in rows] == csv_returns
    assert read_config(tmp_path / "exact")["done"] is True
    assert training.is_finished(tmp_path / "exact", 1024)
    assert not training.is_finished(tmp_path / "exact", 2048)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers


def test_writes_eval_video_of_the_final_policy(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    # 1 s episodes: the video is one evaluation episode, 50 steps at every 2nd step + reset
    argv = [a for a in FAST if a != "--no-video"]
    assert train.main([*argv, "--timesteps", "512", "--out", str(tmp_path),
                       "--env-kwargs", "episode_seconds=1.0"]) == 0
    (run,) = tmp_path.iterdir()
    with imageio.get_reader(run / "eval.mp4") as reader:
        frames = np.stack([np.asarray(f) for f in reader])  # (list(reader): len is inf)
    assert frames.shape == (26, *training.VIDEO_SIZE, 3)
    assert frames.std() > 10  # a picture, not a blank frame
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5  # the scene moves
    assert read_config(run)["done"] is True


@pytest.mark.parametrize("threads", [1, 2])
def test_a_run_sets_torch_threads(threads, monkeypatch):
    import torch

    def interrupted(config):
        raise KeyboardInterrupt

    before = torch.get_num_threads()
    monkeypatch.setattr(training, "start_run", interrupted)
    try:
        result = training.run(training.TrainConfig(env=HB, torch_threads=threads))
        assert result.status == "interrupted" and torch.get_num_threads() == threads
    finally:
        torch.set_num_threads(before)
