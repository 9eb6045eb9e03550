"""Loading a trained policy (a ``train.py`` run folder or an SB3 ``.zip``) for deployment.

A ``LearnedPolicy`` applies the observation normalisation saved with the run, so it takes the
raw observation of the env (simulated or hardware) and returns an action in [-1, 1], with the
same ``reset()`` / ``__call__`` / ``predict`` interface as the classical baselines.
Needs the ``train`` extra (stable-baselines3, torch).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np

ALGOS = ("ppo", "sac", "td3")


def _algo_class(name: str):
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[name]


class LearnedPolicy:
    """A trained SB3 policy with its observation normalisation.

    Args:
        path: a run folder written by ``train.py`` (``model.zip``, ``vecnormalize.pkl``,
            ``config.json``) or a bare ``.zip`` (then the algorithm is read from the file and no
            normalisation is applied unless ``vecnormalize.pkl`` sits next to it).
    """

    def __init__(self, path: str | Path):
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no trained policy at {path} (a run folder or a .zip)")
        run = path if path.is_dir() else path.parent
        zip_path = path / "model.zip" if path.is_dir() else path
        if not zip_path.is_file():
            raise FileNotFoundError(f"{zip_path} not found: is {path} a train.py run folder?")
        config = run / "config.json"
        self.config = json.loads(config.read_text()) if config.is_file() else {}
        self.name = self.config.get("name", zip_path.stem)
        self.env_id = self.config.get("env")
        algo = self.config.get("algo") or _guess_algo(zip_path)
        self.model = _algo_class(algo).load(zip_path, device="cpu")
        self._mean = self._std = None
        stats = run / "vecnormalize.pkl"
        if stats.is_file():
            with stats.open("rb") as f:
                vecnorm = pickle.load(f)
            if vecnorm.norm_obs:
                self._mean = vecnorm.obs_rms.mean.astype(np.float32)
                self._std = np.sqrt(vecnorm.obs_rms.var + vecnorm.epsilon).astype(np.float32)
                self._clip = float(vecnorm.clip_obs)
        self.observation_size = int(np.prod(self.model.observation_space.shape))

    def reset(self) -> None:
        """Stateless (MLP policies)."""

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self._mean is None:
            return obs
        return np.clip((obs - self._mean) / self._std, -self._clip, self._clip)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[-1] != self.observation_size:
            raise ValueError(f"policy {self.name} expects observations of size "
                             f"{self.observation_size}, got {obs.shape[-1]}")
        action, _ = self.model.predict(self.normalize(obs), deterministic=deterministic)
        return action, None

    def __call__(self, obs) -> np.ndarray:
        return self.predict(obs)[0]


def _guess_algo(zip_path: Path) -> str:
    """The algorithm of a bare SB3 zip, from the module of its saved policy class."""
    import zipfile

    with zipfile.ZipFile(zip_path) as z:
        data = json.loads(z.read("data"))
    module = data.get("policy_class", {}).get("__module__", "")
    for algo in ("sac", "td3"):  # their policies live in their own modules
        if module.startswith(f"stable_baselines3.{algo}"):
            return algo
    if module == "stable_baselines3.common.policies":  # ActorCriticPolicy: PPO (or A2C)
        return "ppo"
    raise ValueError(f"cannot tell the algorithm of {zip_path} (policy module {module!r}); "
                     "pass a train.py run folder")
