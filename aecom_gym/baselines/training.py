"""Training machinery behind ``train.py`` and ``python -m aecom_gym.baselines.sweep`` (the
``train`` extra).

    from aecom_gym.baselines.training import TrainConfig, run
    result = run(TrainConfig(env="AeCoM/hover-bend-v0", timesteps=50_000, out=Path("runs")))
    result.run_dir, result.status          # runs/hover-bend_ppo_s0, "finished"

``run`` builds (or resumes) a run folder, trains to the budget, and at the end writes the
comparison with the baselines (``comparison.md``, ``comparison/``) and ``eval.mp4`` (one
evaluation episode of the final policy). Called from the main thread it turns SIGINT and
SIGTERM into a saved, resumable run; from any other thread (a Ray Tune trial) it leaves signal
handling to its host, which cannot install handlers there.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import inspect
import json
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import yaml

from aecom_gym.baselines.curves import pyplot, write_curve
from aecom_gym.baselines.resume import drop_evaluations_after, killed_session, latest_save
from aecom_gym.deployment import checkpoints

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
#: the algorithms with a replay buffer, saved beside the model and with each checkpoint
OFF_POLICY = ("sac", "td3")
REPLAY_BUFFER = "replay_buffer.pkl"
#: keys of a hyperparameter table that are this script's, not the algorithm's
RUN_KEYS = ("n_timesteps", "n_envs", "normalize", "policy", "noise_type", "noise_std")


#: the frame size of ``eval.mp4`` (height, width), and its frame rate (every 2nd step at 50 Hz)
VIDEO_SIZE = (240, 320)
VIDEO_FPS = 25


@dataclass
class TrainConfig:
    """One training run, as ``train.py``'s flags give it (``None``: the tuned value).

    Args:
        env: env ID (not needed with ``resume``).
        algo: ``ppo``, ``sac`` or ``td3``.
        timesteps: total env steps of the run (with ``resume``: the new total).
        seed: the run's seed (the evaluation envs use ``seed + 10000``).
        n_envs: parallel training envs.
        env_kwargs: arguments of ``gym.make``.
        hyperparams: overrides of the tuned hyperparameters.
        out: parent folder of a new run folder (named ``<task>_<algo>_s<seed>``, ``_2``... if
            taken).
        run_dir: this exact folder for a new run instead of the next free name under ``out``.
        resume: continue this run folder.
        eval_freq: env steps between evaluations.
        eval_episodes: episodes per evaluation.
        checkpoint_freq: env steps between checkpoints (``checkpoints/``): where a run killed
            outright resumes (``aecom_gym.baselines.resume``).
        compare_episodes: episodes per policy in the final comparison (0 skips it).
        progress: show SB3's progress bar.
        vec: ``native`` (the threaded vector env) or ``dummy`` (SB3's DummyVecEnv).
        video: write ``eval.mp4`` at the end.
        command: the command line recorded in ``config.json``.
        bc_dataset: a Minari dataset ID: a new PPO run is first fitted to its demonstrations
            (``aecom_gym.baselines.imitation``).
        bc_epochs: passes over the demonstrations of that fit.
        torch_threads: torch's intra-op threads. 1 by default: for these small MLPs a second
            thread costs about as much in synchronisation as it computes (PPO on hover-bend, 4
            envs, 5 alternating pairs on the 2-core VM: median 999 env steps/s with 1 thread,
            915 with 2), and the physics threads then keep the cores.
    """

    env: str | None = None
    algo: str = "ppo"
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    env_kwargs: dict = field(default_factory=dict)
    hyperparams: dict = field(default_factory=dict)
    out: Path = Path("runs")
    run_dir: Path | None = None
    resume: Path | None = None
    eval_freq: int = 10000
    eval_episodes: int = 5
    checkpoint_freq: int = 50000
    compare_episodes: int = 10
    progress: bool = True
    vec: str = "native"
    video: bool = True
    command: str = ""
    torch_threads: int = 1
    bc_dataset: str | None = None
    bc_epochs: int = 30


@dataclass(frozen=True)
class RunResult:
    """``run_dir`` None: interrupted during start-up, no folder written. ``status``:
    ``finished``, ``interrupted`` or ``failed`` (as in ``config.json``)."""

    run_dir: Path | None
    status: str


class NotARunFolder(ValueError):
    """``resume`` names a folder without ``config.json`` and ``model.zip``."""


def run(config: TrainConfig, report: Callable[[dict], None] | None = None) -> RunResult:
    """Train one run to its budget; see the module docstring.

    Args:
        config: the run.
        report: called after every evaluation with its row of ``eval.csv`` (``timesteps``,
            ``mean_return``, ``std_return``, ``mean_length``, ``wall_s``).

    Raises:
        NotARunFolder: ``config.resume`` is not a run folder.
    """
    import torch

    torch.set_num_threads(config.torch_threads)
    with _interrupts_save():
        try:
            started = start_run(config)
        except KeyboardInterrupt:
            return RunResult(None, "interrupted")
        if started is None:
            raise NotARunFolder(f"{config.resume} is not a train.py run folder "
                                "(needs config.json and model.zip)")
        return train_run(started, config, report)


def _terminate(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def _interrupts_save():
    """SIGINT and SIGTERM raise KeyboardInterrupt (so the model is saved), on the main thread
    only: Python installs handlers nowhere else, and a host running us in a thread (Ray Tune)
    has its own. SIGINT explicitly too: a process started in the background of a script
    inherits SIGINT as ignored, and Ctrl-C / kill -INT must still save the model."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _terminate) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def is_finished(run_dir: Path, timesteps: int | None = None) -> bool:
    """Whether ``run_dir`` is a run that finished (to ``timesteps``, if given) and wrote its
    end products: what a re-run of the sweep skips."""
    config = run_dir / "config.json"
    if not config.is_file() or not (run_dir / "model.zip").is_file():
        return False
    cfg = json.loads(config.read_text())
    return (cfg.get("status") == "finished" and cfg.get("done", False)
            and (timesteps is None or cfg.get("num_timesteps", 0) >= timesteps))


def load_hyperparams(algo: str, env_id: str) -> dict:
    table = yaml.safe_load((HYPERPARAMS / f"{algo}.yml").read_text())
    return dict(table.get(env_id, table["default"]))


def algo_class(algo: str):
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


def check_hyperparams(algo: str, tuned: dict, overrides: dict) -> None:
    """Raise ``ValueError`` (one line) for an override ``algo`` does not take, or a text where
    the tuned (or SB3 default) value is a number."""
    params = inspect.signature(algo_class(algo).__init__).parameters
    allowed = (set(params) - {"self", "policy", "env", "seed", "device", "tensorboard_log",
                              "verbose", "_init_setup_model"}) | set(RUN_KEYS)
    for key, value in overrides.items():
        if key not in allowed:
            raise ValueError(f"--hyperparams {key}={value!r}: {algo} has no hyperparameter "
                             f"{key!r}; allowed: {', '.join(sorted(allowed))}")
        default = tuned.get(key, params[key].default if key in params else None)
        if _is_number(default) and not _is_number(value):
            raise ValueError(f"--hyperparams {key}={value!r}: expected a number, like the "
                             f"default {default!r}")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_env_kwargs(env_id: str, env_kwargs: dict) -> None:
    """Raise ``ValueError`` (one line) if ``gym.make(env_id, **env_kwargs)`` refuses them."""
    try:
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--env-kwargs {env_kwargs}: {exc}") from None


def make_venv(env_id: str, n_envs: int, seed: int, env_kwargs: dict, native: bool = True):
    """Training envs: the native vector env (physics on MuJoCo threads, bit-identical to single
    envs) behind SB3's VecEnv interface, or SB3's DummyVecEnv of single envs."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    if native:
        from aecom_gym.sb3 import SB3VecEnv

        venv = SB3VecEnv(env_id, num_envs=n_envs, **env_kwargs)
    else:
        venv = DummyVecEnv([lambda: gym.make(env_id, **env_kwargs)] * n_envs)
    venv.seed(seed)
    return VecMonitor(venv)


def build_model(config: dict, venv, run_dir: Path):
    from stable_baselines3.common.noise import NormalActionNoise

    # a deep copy: SB3's off-policy algorithms write into policy_kwargs (use_sde), which would
    # then reach config.json as if it had been set
    hp = copy.deepcopy({k: v for k, v in config["hyperparams"].items() if k not in RUN_KEYS})
    algo = config["algo"]
    if algo == "td3":
        n = venv.action_space.shape[0]
        std = config["hyperparams"].get("noise_std", 0.1)
        hp["action_noise"] = NormalActionNoise(np.zeros(n), std * np.ones(n))
    return algo_class(algo)(config["hyperparams"]["policy"], venv, seed=config["seed"],
                            device="cpu", tensorboard_log=str(run_dir / "tb"), verbose=0, **hp)


def run_name(env_id: str, algo: str, seed: int) -> str:
    """``AeCoM/hover-bend-v0``, ``ppo``, 0 -> ``hover-bend_ppo_s0``."""
    return f"{env_id.split('/')[1].removesuffix('-v0')}_{algo}_s{seed}"


def new_run_dir(out: Path, env_id: str, algo: str, seed: int) -> Path:
    base = run_name(env_id, algo, seed)
    run, k = out / base, 1
    while run.exists():
        k += 1
        run = out / f"{base}_{k}"
    return run


def make_callbacks(config: dict, run_dir: Path, eval_venv, rows: list[dict], t0: float,
                   report: Callable[[dict], None] | None = None):
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

    # loaded before training: a Ctrl-C inside a C extension's initialisation (matplotlib's, at
    # the first curve drawing) surfaces as an ImportError, and the run would end unsaved
    pyplot()

    class CurveWriter(BaseCallback):
        """After each evaluation: append a row to eval.csv, redraw eval.png, report the row."""

        def _on_step(self) -> bool:
            ev = self.parent
            rows.append({"timesteps": int(self.num_timesteps),
                         "mean_return": float(np.mean(ev.evaluations_results[-1])),
                         "std_return": float(np.std(ev.evaluations_results[-1])),
                         "mean_length": float(np.mean(ev.evaluations_length[-1])),
                         "wall_s": round(time.perf_counter() - t0, 1)})
            write_curve(run_dir, rows)
            if report is not None:
                report(dict(rows[-1]))
            return True

    n_envs = config["n_envs"]
    eval_cb = EvalCallback(eval_venv, n_eval_episodes=config["eval_episodes"],
                           eval_freq=max(config["eval_freq"] // n_envs, 1), deterministic=True,
                           callback_after_eval=CurveWriter(), log_path=str(run_dir), verbose=0)
    earlier = run_dir / "evaluations.npz"
    if earlier.is_file():  # a resumed run: keep the evaluations before it
        with np.load(earlier) as npz:
            eval_cb.evaluations_timesteps = [int(t) for t in npz["timesteps"]]
            eval_cb.evaluations_results = [list(r) for r in npz["results"]]
            eval_cb.evaluations_length = [list(n) for n in npz["ep_lengths"]]
    ckpt = CheckpointCallback(save_freq=max(config.get("checkpoint_freq", 50000) // n_envs, 1),
                              save_path=str(run_dir / checkpoints.FOLDER),
                              name_prefix=checkpoints.PREFIX, save_vecnormalize=True,
                              save_replay_buffer=config["algo"] in OFF_POLICY)
    return [eval_cb, ckpt]


def save_run(model, venv, run_dir: Path, config: dict, status: str) -> None:
    # write to temporary names, then rename: an interrupt mid-save never leaves a broken file
    tmp = run_dir / "model.tmp.zip"
    model.save(tmp)
    tmp.replace(run_dir / "model.zip")
    if config["algo"] in OFF_POLICY:  # its replay buffer, so that a resume goes on with it
        model.save_replay_buffer(run_dir / "replay_buffer.tmp.pkl")
        (run_dir / "replay_buffer.tmp.pkl").replace(run_dir / REPLAY_BUFFER)
    venv.save(str(run_dir / "vecnormalize.tmp.pkl"))
    (run_dir / "vecnormalize.tmp.pkl").replace(run_dir / "vecnormalize.pkl")
    config["status"] = status
    config["num_timesteps"] = int(model.num_timesteps)
    (run_dir / "config.json").write_text(json.dumps(config, indent=2))


def read_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def replay_buffer_of(model_path: Path, steps: int) -> Path:
    """The replay buffer saved with ``model_path``: ``replay_buffer.pkl`` beside a run's
    ``model.zip``, ``model_replay_buffer_<steps>_steps.pkl`` beside a checkpoint."""
    if model_path.name == "model.zip":
        return model_path.with_name(REPLAY_BUFFER)
    return checkpoints.replay_buffer_of(model_path, steps)


def resume_point(run_dir: Path, config: dict) -> tuple[Path, Path, int]:
    """The model and normalisation a resumed run loads (``aecom_gym.baselines.resume``): a
    killed run's newest checkpoint, its evaluations past that dropped, the restart recorded in
    ``config["restarts"]`` and the killed session's training up to it in ``throughput``."""
    started_at = config.get("num_timesteps", 0)
    model_path, norm_path, steps = latest_save(run_dir, started_at)
    dropped = drop_evaluations_after(run_dir, steps)
    if model_path.name != "model.zip" or dropped:
        lost = killed_session(run_dir, started_at, steps)
        if lost is not None:
            config.setdefault("throughput", []).append(lost)
        config.setdefault("restarts", []).append(
            {"from": model_path.name, "env_steps": steps, "evaluations_dropped": dropped})
        print(f"{run_dir.name} was killed: resuming from {model_path.name} at {steps} env "
              f"steps ({dropped} later evaluations dropped)", file=sys.stderr)
    return model_path, norm_path, steps


def start_run(cfg: TrainConfig) -> SimpleNamespace | None:
    """The run's config, folder, envs and model; the folder is written only once they are
    built, and removed again if the first save is interrupted (a new run leaves no empty or
    half-written folder). None: ``resume`` of a folder that is not a run."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)  # small MLPs: threads only contend with the physics threads
    if cfg.resume:
        run_dir = Path(cfg.resume)
        if not (run_dir / "config.json").is_file() or not (run_dir / "model.zip").is_file():
            return None
        config = json.loads((run_dir / "config.json").read_text())
        config["commands"].append(cfg.command)
        config.pop("done", None)  # until this session's end products are written
        if cfg.timesteps:
            config["timesteps"] = cfg.timesteps
    else:
        hp = load_hyperparams(cfg.algo, cfg.env) | cfg.hyperparams
        config = {
            "name": None, "env": cfg.env, "algo": cfg.algo, "seed": cfg.seed,
            "timesteps": cfg.timesteps or hp["n_timesteps"],
            "n_envs": cfg.n_envs or hp["n_envs"], "env_kwargs": cfg.env_kwargs,
            "eval_freq": cfg.eval_freq, "eval_episodes": cfg.eval_episodes,
            "checkpoint_freq": cfg.checkpoint_freq, "hyperparams": hp, "commands": [cfg.command],
        }
        run_dir = cfg.run_dir or new_run_dir(cfg.out, cfg.env, cfg.algo, cfg.seed)
        config["name"] = run_dir.name
    env_id, seed, n_envs = config["env"], config["seed"], config["n_envs"]
    norm = config["hyperparams"].get("normalize", {})
    venv = make_venv(env_id, n_envs, seed, config["env_kwargs"], native=cfg.vec == "native")
    # the evaluation episodes run side by side, one a world, on the native vector env (SB3's
    # evaluate_policy gives each world one episode): ~3x faster than one after the other
    native = cfg.vec == "native"
    eval_venv = make_venv(env_id, config["eval_episodes"] if native else 1, seed + 10_000,
                          config["env_kwargs"], native=native)
    if cfg.resume:
        model_path, norm_path, steps = resume_point(run_dir, config)
        venv = VecNormalize.load(str(norm_path), venv)
        model = algo_class(config["algo"]).load(model_path, env=venv, device="cpu")
        buffer = replay_buffer_of(model_path, steps)
        if config["algo"] in OFF_POLICY and buffer.is_file():
            model.load_replay_buffer(buffer)
        rows = read_rows(run_dir / "eval.csv")
    else:
        venv = VecNormalize(venv, gamma=config["hyperparams"].get("gamma", 0.99), **norm)
        model = build_model(config, venv, run_dir)
        rows = []
        if cfg.bc_dataset:
            from aecom_gym.baselines.imitation import clone_into

            clone_into(model, venv, config, cfg.bc_dataset, cfg.bc_epochs)
    eval_venv = VecNormalize(eval_venv, training=False, norm_obs=norm.get("norm_obs", True),
                             norm_reward=False)
    created = not run_dir.exists()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        save_run(model, venv, run_dir, config, "running")
    except BaseException:
        if created:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    return SimpleNamespace(config=config, run_dir=run_dir, venv=venv, eval_venv=eval_venv,
                           model=model, rows=rows)


def train_run(run: SimpleNamespace, cfg: TrainConfig, report=None) -> RunResult:
    """Learn to the configured budget; an interrupt saves the model (status interrupted).
    Finished: the comparison and ``eval.mp4``, then ``done`` in ``config.json``."""
    config, run_dir, model, venv = run.config, run.run_dir, run.model, run.venv
    remaining = config["timesteps"] - model.num_timesteps
    t0 = time.perf_counter()
    start_steps = model.num_timesteps
    status = "failed"  # until learn() returns
    print(f"training {config['algo']} on {config['env']} for {remaining} steps -> {run_dir}")
    try:
        if remaining > 0:
            callbacks = make_callbacks(config, run_dir, run.eval_venv, run.rows, t0, report)
            model.learn(remaining, callback=callbacks, progress_bar=cfg.progress,
                        reset_num_timesteps=False, tb_log_name="tb")
        status = "finished"
    except KeyboardInterrupt:
        status = "interrupted"
        print("\ninterrupted: saving the model", file=sys.stderr)
    finally:
        wall = time.perf_counter() - t0
        steps = model.num_timesteps - start_steps
        config.setdefault("throughput", []).append(
            {"env_steps": int(steps), "wall_s": round(wall, 1),
             "env_steps_per_s": round(steps / wall, 1) if wall > 0 else None})
        save_run(model, venv, run_dir, config, status)
    print(f"{status}: {model.num_timesteps} steps, {steps / max(wall, 1e-9):.0f} env steps/s "
          f"({config['n_envs']} envs, {wall:.0f} s); saved {run_dir}")
    if status != "finished":
        return RunResult(run_dir, status)
    if cfg.compare_episodes > 0:
        from aecom_gym.baselines.benchmark import compare_run

        table = compare_run(run_dir, episodes=cfg.compare_episodes)
        (run_dir / "comparison.md").write_text(table + "\n")
        print(table)
    if cfg.video:
        write_eval_video(run_dir, seed=config["seed"] + 10_000)
    config["done"] = True
    (run_dir / "config.json").write_text(json.dumps(config, indent=2))
    return RunResult(run_dir, status)


def write_eval_video(run_dir: Path, seed: int) -> Path | None:
    """``eval.mp4``: one deterministic episode of the run's final policy, on the evaluation
    envs' seed. Skipped with a log line where rendering or video writing is unavailable."""
    from aecom_gym.deployment.policy import LearnedPolicy
    from aecom_gym.studies.play import record, render_env, write_video

    path = run_dir / "eval.mp4"
    policy = LearnedPolicy(run_dir)
    try:
        env = render_env(policy.env_id, VIDEO_SIZE, **policy.config.get("env_kwargs", {}))
        try:
            frames = record(env, policy, seed=seed, fps=VIDEO_FPS)
        finally:
            env.close()
        write_video(path, frames, VIDEO_FPS)
    except (ImportError, RuntimeError, OSError) as err:  # no GL context, no imageio-ffmpeg
        print(f"eval.mp4 skipped: {type(err).__name__}: {err}", file=sys.stderr)
        return None
    print(f"wrote {path} ({len(frames)} frames)")
    return path
