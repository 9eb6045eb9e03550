"""The native vector env: N AeCoM worlds whose physics steps on MuJoCo's own threads.

    envs = gym.make_vec("AeCoM/hover-bend-v0", num_envs=8, vectorization_mode="vector_entry_point")

Each world is a full single env (its own randomised model, noise, flight controller and task
state). A control step runs, for every world, the env's own ``begin_step`` and
``control_tick``, then steps all worlds' physics at once with ``mujoco.batch.Batch`` (C++ thread
pool, GIL released; bit-identical to ``mj_step`` on each world), copies each world's MjData
back, and runs the env's own ``end_step``. So the results equal N single envs stepped with the
same seeds and actions, bit for bit, by construction (``tests/test_vector.py`` checks it).

Autoreset follows Gymnasium's ``NEXT_STEP`` semantics by default: after a world's episode ends,
its next ``step`` resets it and returns the first observation with reward 0 and
``terminated = truncated = False``, ignoring that step's action. ``autoreset_mode=SAME_STEP``
resets within the ending step and puts ``final_obs`` / ``final_info`` in ``info`` (what
Stable-Baselines3 expects; see ``aecom_gym.sb3``).
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from mujoco.batch import Batch

# the mjSTATE_INTEGRATION fields an env writes on reset, copied into the batch's state rows
_STATE_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied",
                 "xfrc_applied", "eq_active")


class AecomVectorEnv(VectorEnv):
    """``num_envs`` worlds of one AeCoM env ID, physics stepped on ``nthread`` threads.

    Args:
        env_id: a registered AeCoM ID.
        num_envs: number of worlds.
        max_episode_steps: truncation length (from the registration by default).
        nthread: MuJoCo threads (default: min(num_envs, CPU count)).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``.
        **kwargs: the env's own arguments (``action_mode``, ``sensor_noise``, ...).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env_id: str, num_envs: int = 1, max_episode_steps: int | None = None,
                 nthread: int | None = None, autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError("autoreset_mode must be NEXT_STEP or SAME_STEP")
        spec = gym.spec(env_id)
        self.envs = [gym.make(env_id, **kwargs).unwrapped for _ in range(num_envs)]
        self.max_episode_steps = max_episode_steps or spec.max_episode_steps
        self.num_envs = num_envs
        self.metadata = {**self.envs[0].metadata, "autoreset_mode": mode}
        self.render_mode = self.envs[0].render_mode
        self.spec = spec
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

        threads = nthread or min(num_envs, os.cpu_count() or 1)
        self.batch = Batch(self.envs[0].model, nsim=num_envs, nthread=threads, persistent=True)
        self.batch.set_models([env.model for env in self.envs])
        self._rows = {name: self.batch.bind(name) for name in _STATE_FIELDS}
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    # ----------------------------------------------------------------------------- gym API
    def reset(self, *, seed=None, options=None):
        seeds = _seeds(seed, self.num_envs)
        obs, infos = [], {}
        for i, env in enumerate(self.envs):
            o, info = env.reset(seed=seeds[i], options=options)
            obs.append(o)
            infos = self._add_info(infos, info, i)
        self._load_all()
        self._steps[:] = 0
        self._needs_reset[:] = False
        return np.stack(obs), infos

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, "
                             f"got {actions.shape}")
        n = self.num_envs
        obs = np.empty(self.observation_space.shape, np.float32)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: dict = {}

        resetting = np.flatnonzero(self._needs_reset)
        for i in resetting:  # NEXT_STEP: this step only resets the world
            obs[i], info = self.envs[i].reset()
            infos = self._add_info(infos, info, i)
            self._steps[i] = 0
        if len(resetting):
            self._load(resetting)
        active = np.flatnonzero(~self._needs_reset)
        self._needs_reset[:] = False

        a = {i: self.envs[i].begin_step(actions[i]) for i in active}
        env0 = self.envs[0]
        for _ in range(env0.flight_ticks):
            for i in active:
                self.envs[i].control_tick(a[i])
                self._rows["ctrl"][i] = self.envs[i].data.ctrl
            self.batch.step(ids=active, nstep=env0.substeps)
            for i in active:
                self.batch.get_data(int(i), self.envs[i].data)
        for i in active:
            o, r, term, trunc, info = self.envs[i].end_step(a[i])
            self._steps[i] += 1
            trunc = trunc or self._steps[i] >= self.max_episode_steps
            obs[i], rewards[i], terminated[i], truncated[i] = o, r, term, trunc
            if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP and (term or trunc):
                info = {**info, "final_obs": o, "final_info": dict(info)}
                obs[i], reset_info = self.envs[i].reset()
                info.update({k: v for k, v in reset_info.items() if k not in info})
                self._steps[i] = 0
                self._load([i])
            infos = self._add_info(infos, info, i)
        if self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP:
            self._needs_reset = terminated | truncated
        return obs, rewards, terminated, truncated, infos

    def render(self):
        return self.envs[0].render() if self.render_mode == "rgb_array" else None

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()

    # ----------------------------------------------------------------------------- internals
    def _load(self, ids) -> None:
        """Copy the worlds' fresh MjData state (after an env reset) into the batch rows."""
        for i in ids:
            data = self.envs[i].data
            for name, row in self._rows.items():
                row[i] = getattr(data, name)
        # a reset re-randomises the world's model in place: let the batch read it again
        self.batch.set_models([env.model for env in self.envs])

    def _load_all(self) -> None:
        self._load(range(self.num_envs))


def _seeds(seed, n: int) -> list:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be an int or a list of {n} seeds, got {len(seeds)}")
    return seeds


def vector_entry_point(env_id: str):
    """The ``vector_entry_point`` registered for ``env_id`` (used by ``gym.make_vec``)."""

    def make(num_envs: int = 1, **kwargs) -> AecomVectorEnv:
        return AecomVectorEnv(env_id, num_envs=num_envs, **kwargs)

    return make


# One named entry point per ID, so the registration can refer to them by string.
hover_bend = vector_entry_point("AeCoM/hover-bend-v0")
circle_trace = vector_entry_point("AeCoM/circle-trace-v0")
aerial_grasp = vector_entry_point("AeCoM/aerial-grasp-v0")
varying_tip_load = vector_entry_point("AeCoM/varying-tip-load-v0")
