"""Record a paper baseline's rollouts as a Minari dataset (demonstrations for offline RL / BC).

Usage::

    python -m aecom_gym.baselines.record --env AeCoM/hover-bend-v0 --controller smc+tension \\
        --episodes 20 --dataset-id aecom/hover-bend/smc-tension-v0 \\
        [--seed 1000] [--author A] [--author-email E] [--overwrite] [--max-steps N]

(``python -m baselines.record ...`` is the same command in a source checkout.) The library
function is ``record(env_id, controller, episodes, dataset_id, seed=1000, ...)``; it returns the
``minari.MinariDataset``.

What is recorded. The env is ``gym.make(env_id)`` with its default arguments (``--max-steps N``
adds Gymnasium's ``TimeLimit`` of N steps, for short datasets and tests), wrapped in
``minari.DataCollector(env, record_infos=True)``. The controller is
``make_baseline(env, controller)`` (``aecom_gym.baselines.registry``: the env ID's
``BASELINES`` and ``ROUTINES``), run as the benchmark runs it: episode ``i`` is
``env.reset(seed=seed + i)`` (seeds 1000, 1001, ... by default, the benchmark's), then
``policy.reset()``, then ``action, _ = policy.predict(obs, deterministic=True)`` and
``env.step(action)`` until the episode terminates or truncates. Per episode the dataset holds
the observations (the reset one and one per step), the actions exactly as stepped (one copy of
the controller's array goes to ``env.step`` and is the one recorded), rewards, terminations,
truncations, the reset seed, and every info key (one entry per observation, the reset info
first): each ``reward_<term>`` (they sum to the reward), ``tension``, ``slack``, the task metric
and the rest of the env's info.

Metadata. ``env_spec`` (taken by ``DataCollector`` from the env: ID and kwargs, so
``minari.load_dataset(dataset_id).recover_environment()`` builds the same env) and
``eval_env_spec`` (``gym.make(env_id)``, the default env without ``--max-steps``);
``algorithm_name`` (the controller's name and what it is, ``algorithm_name(controller)``);
``author`` and ``author_email`` (defaults ``aecom_gym`` and ``unknown@example.invalid``, an
address that cannot exist, for "not given"); ``code_permalink``: the project declares no
public repository or homepage URL (neither README.md nor pyproject.toml has one), so it is the
source path of this module with the package version, ``CODE_PERMALINK``
(``--code-permalink`` sets a URL instead); ``description`` (env, controller, episodes, seeds,
step limit); ``requirements`` (``aecom-gym`` and ``mujoco`` at the versions that recorded it:
bit-for-bit replay needs the same MuJoCo; Minari warns on a mismatch when the env is recovered).

Where it is stored: where Minari puts datasets, ``$MINARI_DATASETS_PATH/<dataset_id>``
(default ``~/.minari/datasets``). An existing ``dataset_id`` is an error unless
``--overwrite``; the old dataset is deleted only once the new episodes are recorded. The
command ends with a summary: episodes, steps, mean return, seconds and the path.

Needs the ``datasets`` extra, ``pip install -e ".[datasets]"`` (``minari[create,hdf5]``:
``DataCollector`` needs jax, HDF5 is Minari's default storage).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import re
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import aecom_gym
from aecom_gym.baselines.registry import BASELINES, ROUTINES, make_baseline

__all__ = ["CODE_PERMALINK", "algorithm_name", "allowed_controllers", "check", "default_dataset_id",
           "main", "record"]

#: the code_permalink stored by default: no public repository URL is declared in the project
CODE_PERMALINK = f"aecom_gym/baselines/record.py (aecom-gym {aecom_gym.__version__})"
DEFAULT_AUTHOR = "aecom_gym"
DEFAULT_EMAIL = "unknown@example.invalid"
DEFAULT_SEED = 1000  # the benchmark's first seed

_SMC = "the paper's sliding-mode UAV control"
#: controller name -> what it is (the text after "name: " in algorithm_name)
DESCRIPTIONS = {
    "smc+tension": f"{_SMC} + tension-based slack-avoiding arm control (PCC inverse "
                   "kinematics with tension feedback)",
    "smc+tension+imu": f"{_SMC} + tension-based slack-avoiding arm control with the outer "
                       "loop on the IMU-PCC tip estimate",
    "smc+pcc-open-loop": f"{_SMC} + PCC feed-forward arm control, common mode fixed at the "
                         "keyframe pretension (the paper's comparison for slack avoidance)",
    "smc+tip-smc": f"{_SMC} + adaptive sliding-mode tip tracking on the IMU-PCC estimate, "
                   "over the tension loop",
    "grasp-fsm": "grasp state machine (approach, descend, close, lift, hold) over the "
                 "sliding-mode set-point flight controller, arm held by the tension loop",
    "smc+excite": f"{_SMC} + multisine bends and pretension steps over the tension loop "
                  "(the excitation for system identification, not a task controller)",
}
_ID = re.compile(r"^(?:[-_\w][-_\w/]*[-_\w]+/)?[-_\w]+?-v\d+$")  # Minari's, version required


def algorithm_name(controller: str) -> str:
    """``"<name>: <what it is> (aecom_gym.baselines)"``, the dataset's ``algorithm_name``."""
    return f"{controller}: {_what(controller)} (aecom_gym.baselines)"


def _what(controller: str) -> str:
    return DESCRIPTIONS.get(controller, "a baseline of aecom_gym.baselines.registry")


def allowed_controllers(env_id: str) -> list[str]:
    """The controller names ``make_baseline`` builds for ``env_id`` (baselines, routines)."""
    return sorted({**BASELINES.get(env_id, {}), **ROUTINES.get(env_id, {})})


def default_dataset_id(env_id: str, controller: str) -> str:
    """``aecom/<task>/<controller>-v0``, ``+`` written ``-`` (Minari's names allow no ``+``)."""
    task = env_id.split("/")[-1].removesuffix("-v0")
    return f"aecom/{task}/{controller.replace('+', '-')}-v0"


def _minari():
    """The ``minari`` module, with the extra to install when it or its create deps are missing."""
    try:
        import h5py  # noqa: F401 (Minari's default storage)
        import jax  # noqa: F401 (DataCollector's episode buffers)
        import minari
    except ImportError as err:
        raise ImportError(f"recording needs the datasets extra ({err}): "
                          'pip install -e ".[datasets]"') from err
    return minari


def check(env_id: str, controller: str, episodes: int, dataset_id: str, *,
          overwrite: bool = False, max_steps: int | None = None) -> None:
    """Raise ``ValueError`` (a message naming the allowed values) for input ``record`` refuses."""
    if env_id not in aecom_gym.ENV_IDS:
        raise ValueError(f"unknown env {env_id!r}; allowed: {', '.join(aecom_gym.ENV_IDS)}")
    allowed = allowed_controllers(env_id)
    if controller not in allowed:
        raise ValueError(f"unknown controller {controller!r} for {env_id}; allowed: "
                         f"{', '.join(allowed)}")
    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    if max_steps is not None and max_steps <= 0:
        raise ValueError(f"max steps must be positive, got {max_steps}")
    if not _ID.fullmatch(dataset_id):
        raise ValueError(f"malformed dataset id {dataset_id!r}: it must read "
                         "namespace/name-vN, e.g. aecom/hover-bend/smc-tension-v0 (letters, "
                         "digits, '-' and '_'; no '+')")
    path = _minari().storage.get_dataset_path(dataset_id)
    if path.exists() and not overwrite:
        raise ValueError(f"dataset {dataset_id} exists at {path}; pass --overwrite "
                         "(overwrite=True) to replace it, or choose another id or version")


def _rollouts(env: gym.Env, policy, seeds) -> list[float]:
    """One episode per seed, the benchmark's loop; the stepped action is the recorded one."""
    returns = []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        policy.reset()
        done, ret = False, 0.0
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            # a copy the controller cannot touch later: DataCollector keeps the array it is
            # given until the episode ends
            action = np.array(action, copy=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            ret += float(reward)
            done = terminated or truncated
        returns.append(ret)
    return returns


def _description(env_id, controller, episodes, seed, max_steps, env_kwargs) -> str:
    limit = (f"episodes cut at {max_steps} steps (TimeLimit)" if max_steps
             else "full episodes (the env's own time limit)")
    kwargs = f"env kwargs {env_kwargs}" if env_kwargs else "default env kwargs"
    return (f"{episodes} episode(s) of the baseline {controller} ({_what(controller)}) on "
            f"{env_id} ({kwargs}; {limit}). Episode i starts from env.reset(seed={seed} + i), "
            f"seeds {seed}..{seed + episodes - 1}; deterministic controller; actions as stepped; "
            "every info recorded (reward_* terms, tension, slack, task metric). Recorded with "
            "python -m aecom_gym.baselines.record.")


def _requirements() -> list[str]:
    out = []
    for package in ("aecom-gym", "mujoco"):
        try:
            out.append(f"{package}=={importlib.metadata.version(package)}")
        except importlib.metadata.PackageNotFoundError:  # a checkout on sys.path, not installed
            continue
    return out


def record(env_id: str, controller: str, episodes: int, dataset_id: str,
           seed: int = DEFAULT_SEED, *, author: str = DEFAULT_AUTHOR,
           author_email: str = DEFAULT_EMAIL, code_permalink: str = CODE_PERMALINK,
           max_steps: int | None = None, overwrite: bool = False, env_kwargs: dict | None = None):
    """Record ``episodes`` episodes of baseline ``controller`` on ``env_id`` as a Minari dataset.

    Args:
        env_id: a registered ``AeCoM/...`` ID.
        controller: a name of ``allowed_controllers(env_id)``.
        episodes: number of episodes; episode ``i`` uses ``env.reset(seed=seed + i)``.
        dataset_id: Minari ID, ``namespace/name-vN`` (``default_dataset_id`` gives one).
        seed: the first episode's seed.
        author, author_email, code_permalink: stored in the dataset's metadata.
        max_steps: a ``TimeLimit`` on each episode (``None``: the env's own limit).
        overwrite: replace an existing dataset of that ID (deleted after the recording).
        env_kwargs: extra ``gym.make`` arguments (stored in the env spec, recovered with it).

    Returns:
        The ``minari.MinariDataset``, stored under ``$MINARI_DATASETS_PATH`` (default
        ``~/.minari/datasets``).

    Raises:
        ValueError: what ``check`` refuses (unknown env or controller, episodes <= 0, a
            malformed or existing ID without ``overwrite``).
        ImportError: the ``datasets`` extra is not installed.
    """
    check(env_id, controller, episodes, dataset_id, overwrite=overwrite, max_steps=max_steps)
    minari = _minari()
    kwargs = dict(env_kwargs or {})
    limit = {} if max_steps is None else {"max_episode_steps": int(max_steps)}
    env = minari.DataCollector(gym.make(env_id, **kwargs, **limit), record_infos=True)
    eval_env = gym.make(env_id)
    try:
        policy = make_baseline(env, controller)
        _rollouts(env, policy, seed + np.arange(episodes))
        if minari.storage.get_dataset_path(dataset_id).exists():  # overwrite, checked above
            minari.delete_dataset(dataset_id)
        return env.create_dataset(
            dataset_id=dataset_id, eval_env=eval_env, algorithm_name=algorithm_name(controller),
            author=author, author_email=author_email, code_permalink=code_permalink,
            description=_description(env_id, controller, episodes, seed, max_steps, kwargs),
            requirements=_requirements())
    finally:
        eval_env.close()
        env.close()


def parse_args(argv) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m aecom_gym.baselines.record", description=__doc__.splitlines()[0],
        epilog="Stored under $MINARI_DATASETS_PATH (default ~/.minari/datasets). Needs the "
               'datasets extra: pip install -e ".[datasets]".')
    p.add_argument("--env", required=True, help=f"env ID, one of: {', '.join(aecom_gym.ENV_IDS)}")
    p.add_argument("--controller", required=True,
                   help="baseline name for that env, e.g. smc+tension (an unknown name lists "
                        "the allowed ones)")
    p.add_argument("--episodes", type=int, required=True)
    p.add_argument("--dataset-id", help="Minari ID, namespace/name-vN (default "
                   "aecom/<task>/<controller, '+' as '-'>-v0)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help="first episode's seed; episode i uses seed + i (default %(default)s)")
    p.add_argument("--author", default=DEFAULT_AUTHOR)
    p.add_argument("--author-email", default=DEFAULT_EMAIL)
    p.add_argument("--code-permalink", default=CODE_PERMALINK,
                   help="URL of the code that recorded it (default: this module's path)")
    p.add_argument("--max-steps", type=int, default=None,
                   help="cut each episode at N steps (TimeLimit); default: the env's own limit")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    args = p.parse_args(argv)
    if args.dataset_id is None and args.env in aecom_gym.ENV_IDS:
        args.dataset_id = default_dataset_id(args.env, args.controller)
    try:
        check(args.env, args.controller, args.episodes, args.dataset_id or "",
              overwrite=args.overwrite, max_steps=args.max_steps)
    except (ValueError, ImportError) as err:
        p.error(str(err))
    return args


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    start = time.perf_counter()
    dataset = record(args.env, args.controller, args.episodes, args.dataset_id, args.seed,
                     author=args.author, author_email=args.author_email,
                     code_permalink=args.code_permalink, max_steps=args.max_steps,
                     overwrite=args.overwrite)
    seconds = time.perf_counter() - start
    returns = [float(np.sum(ep.rewards)) for ep in dataset.iterate_episodes()]
    path = Path(_minari().storage.get_dataset_path(args.dataset_id))
    print(f"aecom_gym.baselines.record: {dataset.total_episodes} episodes, "
          f"{dataset.total_steps} steps, mean return {np.mean(returns):.2f} "
          f"+- {np.std(returns):.2f} ({args.controller} on {args.env}, seeds {args.seed}.."
          f"{args.seed + args.episodes - 1}), {seconds:.1f} s")
    print(f"aecom_gym.baselines.record: stored {args.dataset_id} at {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
