"""Loading a trained policy for deployment: a ``train.py`` run folder, an SB3 ``.zip``, or an
ONNX file written by ``python -m aecom_gym.deployment.export``.

A ``LearnedPolicy`` takes the raw observation of the env (simulated or hardware) and returns
the deterministic action in [-1, 1], with the same ``reset()`` / ``__call__`` / ``predict``
interface as the classical baselines.

- A run folder or a ``.zip`` loads the SB3 model and applies the observation normalisation
  saved with the run. Needs the ``train`` extra (stable-baselines3, torch).
- A ``.onnx`` file runs the exported graph, normalisation inside, with onnxruntime: numpy and
  onnxruntime only, no torch or SB3 imported (the ``deploy`` extra). Its actions match the SB3
  policy it came from to 1e-5 (the export checks that before it writes the file). A run folder
  always loads SB3, even with a ``policy.onnx`` in it: pass the ``.onnx`` path to use that.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np

from aecom_gym.deployment.checkpoints import checkpoint_steps, normalisation_of

ALGOS = ("ppo", "sac", "td3")
#: the exported graph's input and output (``aecom_gym.deployment.export``)
ONNX_INPUT, ONNX_OUTPUT = "observation", "action"
#: ``metadata_props`` keys of an exported graph
META_ENV, META_ALGO, META_NAME, META_CONFIG = ("aecom_gym.env", "aecom_gym.algo",
                                               "aecom_gym.name", "aecom_gym.config")


def _algo_class(name: str, where: Path):
    if name not in ALGOS:
        raise ValueError(f"{where}: unknown algo {name!r}; allowed: {', '.join(ALGOS)}")
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[name]


class LearnedPolicy:
    """A trained policy with its observation normalisation.

    Args:
        path: a run folder written by ``train.py`` (``model.zip``, ``vecnormalize.pkl``,
            ``config.json``), one of its checkpoints (``checkpoints/model_<N>_steps.zip``,
            with the normalisation saved beside it; named ``<run> @<N>``), a bare ``.zip``
            (then the algorithm is read from the file and no normalisation is applied unless
            ``vecnormalize.pkl`` sits next to it), an
            exported ``.onnx`` (``python -m aecom_gym.deployment.export``; onnxruntime only),
            or a DAgger run folder (``model.pt``, ``config.json``:
            ``aecom_gym.baselines.dagger``'s ``GraspNet``).

    Attributes:
        name, env_id, algo: the run's (``env_id`` None when unknown).
        config: the run's ``config.json`` (an ONNX file carries a copy), or ``{}``.
        observation_size, action_size: the flat observation and action sizes.
        model: the SB3 model (None otherwise); ``session``: the onnxruntime session (None
            otherwise); ``net``: a DAgger run's ``GraspNet`` (None otherwise).
    """

    def __init__(self, path: str | Path):
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no trained policy at {path} (a run folder, a .zip or an "
                                    "exported .onnx)")
        self.model = self.session = None
        self._mean = self._std = self._clip = None
        self.net = None
        if path.is_file() and path.suffix == ".onnx":
            self._load_onnx(path)
        elif path.is_dir() and (path / "model.pt").is_file():
            if (path / "model.zip").is_file():
                raise ValueError(f"{path} holds both a train.py model (model.zip) and a DAgger "
                                 "network (model.pt): one run per folder")
            self._load_net(path)
        else:
            self._load_sb3(path)

    def _load_sb3(self, path: Path) -> None:
        run = path if path.is_dir() else path.parent
        zip_path = path / "model.zip" if path.is_dir() else path
        if not zip_path.is_file():
            raise FileNotFoundError(f"{zip_path} not found: is {path} a train.py run folder?")
        stats = run / "vecnormalize.pkl"
        checkpoint = checkpoint_steps(zip_path)
        if checkpoint is not None:  # a run's checkpoint: the run is the folder above
            run = run.parent
            stats = normalisation_of(zip_path, checkpoint)
            if not stats.is_file():
                raise FileNotFoundError(f"{zip_path}: its normalisation {stats.name} is missing")
        config = run / "config.json"
        self.config = json.loads(config.read_text()) if config.is_file() else {}
        self.name = self.config.get("name", zip_path.stem)
        if checkpoint is not None:
            self.name = f"{self.name} @{checkpoint:,}"
        self.env_id = self.config.get("env")
        self.algo = self.config.get("algo") or _guess_algo(zip_path)
        self.model = _algo_class(self.algo, config).load(zip_path, device="cpu")
        if stats.is_file():
            with stats.open("rb") as f:
                vecnorm = pickle.load(f)
            if vecnorm.norm_obs:
                self._mean = vecnorm.obs_rms.mean.astype(np.float32)
                self._std = np.sqrt(vecnorm.obs_rms.var + vecnorm.epsilon).astype(np.float32)
                self._clip = float(vecnorm.clip_obs)
        self.observation_size = int(np.prod(self.model.observation_space.shape))
        self.action_size = int(np.prod(self.model.action_space.shape))

    def _load_net(self, path: Path) -> None:
        # a DAgger run (aecom_gym.baselines.dagger): the network normalises inside
        from aecom_gym.baselines.grasp_net import GraspNet

        self.config = json.loads((path / "config.json").read_text())
        self.name = self.config.get("name", path.name)
        self.env_id, self.algo = self.config.get("env"), self.config.get("algo", "dagger")
        self.net = GraspNet.load(path / "model.pt")
        self.observation_size = int(self.net.spec["obs_dim"])
        self.action_size = int(self.net.spec["action_dim"])

    def _load_onnx(self, path: Path) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise ImportError(f"running {path} needs onnxruntime: pip install "
                              "\"aecom-gym[deploy]\"") from exc
        options = ort.SessionOptions()
        # one observation per tick through a small MLP: more threads only add hand-offs
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), options,
                                                providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime's own error types
            raise ValueError(f"{path} is not a readable ONNX file: {exc}") from None
        (inp,), (out,) = self.session.get_inputs(), self.session.get_outputs()
        if inp.name != ONNX_INPUT or out.name != ONNX_OUTPUT or len(inp.shape) != 2 \
                or not isinstance(inp.shape[1], int) or not isinstance(out.shape[1], int):
            raise ValueError(f"{path} is not an aecom_gym export: needs input "
                             f"{ONNX_INPUT!r} [batch, obs] and output {ONNX_OUTPUT!r} "
                             f"[batch, act], has {inp.name!r} {inp.shape} and {out.name!r} "
                             f"{out.shape}")
        meta = self.session.get_modelmeta().custom_metadata_map
        self.config = json.loads(meta.get(META_CONFIG) or "{}")
        self.name = meta.get(META_NAME) or path.stem
        self.env_id = meta.get(META_ENV) or None
        self.algo = meta.get(META_ALGO) or None
        self.observation_size, self.action_size = inp.shape[1], out.shape[1]

    def reset(self) -> None:
        """Stateless (MLP policies)."""

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The run's observation normalisation (the identity for an ONNX file: its graph
        normalises inside)."""
        if self._mean is None:
            return obs
        return np.clip((obs - self._mean) / self._std, -self._clip, self._clip)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """Actions for ``obs`` of shape ``(obs,)`` or ``(batch, obs)``: ``((act,)`` or
        ``(batch, act)`` float32, None)``. An ONNX file is deterministic only."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[-1] != self.observation_size:
            raise ValueError(f"policy {self.name} expects observations of size "
                             f"{self.observation_size}, got {obs.shape[-1]}")
        if self.net is not None:  # deterministic: the network is its mean action
            rows = obs.reshape(-1, obs.shape[-1])
            action = np.stack([self.net.act(o) for o in rows]).astype(np.float32)
            return action.reshape(*obs.shape[:-1], self.action_size), None
        if self.session is None:
            action, _ = self.model.predict(self.normalize(obs), deterministic=deterministic)
            return action, None
        if not deterministic:
            raise ValueError(f"policy {self.name} is an exported ONNX graph: deterministic "
                             "actions only")
        action = self.session.run([ONNX_OUTPUT], {ONNX_INPUT: obs.reshape(-1, obs.shape[-1])})
        return action[0].reshape(*obs.shape[:-1], self.action_size), None

    def __call__(self, obs) -> np.ndarray:
        return self.predict(obs)[0]


def policy_env_id(path: str | Path) -> str | None:
    """The env ID a policy was trained on: from a run's ``config.json`` (next to a ``.zip``)
    or an exported ``.onnx``'s metadata; None when unknown (or nothing is there)."""
    path = Path(path)
    if path.is_file() and path.suffix == ".onnx":
        try:
            return LearnedPolicy(path).env_id
        except (ImportError, ValueError):
            return None
    config = (path if path.is_dir() else path.parent) / "config.json"
    return json.loads(config.read_text()).get("env") if config.is_file() else None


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
