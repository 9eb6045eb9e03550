"""The world-batched step of the sim env: N worlds reset, stepped, sensed and rewarded at once.

``AecomEnv`` (``base.py``) composes the plant (``SimPlant``: physics, cadence, sensors,
flight controller) with the task's episode (``EpisodeCore``) and offers the one-world
Gymnasium API; the native vector env drives these methods directly. Every operation is numpy
across worlds, elementwise or a reduction within a world's row, so each world equals a single
env bit for bit.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from aecom_gym.envs.view import SimView
from aecom_gym.tasks.base import Task


class WorldSteps:
    """The batched reset and step of ``AecomEnv`` (a mixin: the attributes it uses are
    built by ``AecomEnv.__init__``)."""

    def seed_worlds(self, seeds: list) -> None:
        """Seed world i's generators with ``seeds[i]`` as ``gym.Env.reset(seed=...)`` does (a
        None seed keeps a world's generators, or makes them if it has none yet)."""
        for i, s in enumerate(seeds):
            if s is not None or self.plant.generators(i)[0] is None:
                self._use_generator(i, gym.utils.seeding.np_random(s)[0])

    def _use_generator(self, w: int, rng: np.random.Generator) -> None:
        """Make ``rng`` world ``w``'s plant generator (randomisation, start state, sensor
        noise) and spawn the task's and the wind's generators from it (``SeedSequence.spawn``;
        the task's is the first child, as with one spawned): their draws then depend on the
        seed only, not on how many draws the plant made, and wind changes no other stream."""
        if self.plant.generators(w)[0] is not rng:
            self._task_rngs[w], wind = rng.spawn(2)
            self.plant.use_generators(w, rng, wind)

    def reset_worlds(self, worlds: np.ndarray):
        """Reset the listed worlds (each with its own generator); the others keep their state.

        Returns:
            (obs (len(worlds), obs_dim), info dict of (len(worlds), ...) arrays).
        """
        others = np.setdiff1d(np.arange(self.num_worlds), worlds)
        saved = self.save_worlds(others) if len(others) else None
        plant, episode = self.plant, self.episode
        for w in worlds:
            self._reset_world(int(w), plant.generators(w)[0], self._task_rngs[w])
        plant.load_worlds(worlds)
        episode.start_tension(worlds, plant.tensions())
        plant.sensors.start(worlds, self._true_signals())
        readings = self._read_sensors()
        est = self.observer.estimate(readings)
        view = self._view(est)
        obs = episode.observation(readings, view)
        episode.state.last_obs[worlds] = obs[worlds]
        # every step-info key, the reward terms 0 (no step yet): loggers such as Minari's need
        # the same keys at reset as at a step
        info = self._info(view, episode.zero_terms(), np.zeros(self.num_worlds, dtype=bool))
        if saved is not None:  # the observation drew noise and moved filters of every world
            self.restore_worlds(others, saved)
        return obs[worlds], {k: v[worlds] for k, v in info.items()}

    def begin_step(self, a: np.ndarray) -> np.ndarray:
        """Apply what is set once per control step: ``a`` is (N, dim), validated."""
        plant, episode = self.plant, self.episode
        episode.begin_step(a, self._task_rngs)
        plant.queue_servo_goals(episode.spool_goals(a))
        if self.has_gripper:
            plant.set_gripper(episode.gripper_opening(a))
        return a

    def control_tick(self, a: np.ndarray) -> None:
        """One flight-controller tick of the plant under action ``a`` (N, dim): the servos
        slew toward their delayed goals; the rotors get the action's thrusts (``rotors``), the
        rate loop's (``ctbr``) or the flight controller's, which holds the episode's set
        point."""
        mode, episode = self.actions.mode, self.episode
        thrusts = self.actions.rotor_thrusts(a) if mode == "rotors" else None
        body_rates = self.actions.ctbr(a) if mode == "ctbr" else None
        self.plant.control_tick(episode.setpoint, episode.state.reference_velocity,
                                thrusts=thrusts, body_rates=body_rates)

    def step_physics(self, worlds: np.ndarray | None = None) -> None:
        """``substeps`` physics steps of the listed worlds (default: all)."""
        self.plant.step_physics(self.episode.state.time_in_episode, worlds)

    def end_step(self, a: np.ndarray):
        """After the physics: sensors, observation, reward, episode end and info of every world.

        Returns:
            (obs (N, obs_dim), reward (N,), terminated (N,), info dict of (N, ...) arrays).
            A world whose physics diverged gets its last good observation, reward 0 and
            ``terminated``; its other info entries are then meaningless.
        """
        diverged, any_diverged = self.plant.diverged()
        if any_diverged:
            with np.errstate(all="ignore"):  # a diverged world's numbers may overflow
                obs, reward, terminated, info, terms = self._outcome(a, diverged, True)
            # the last good observation, reward 0, no tension or slack reported
            obs[diverged] = self.episode.state.last_obs[diverged]
            reward = np.where(diverged, 0.0, reward)
            for k in terms:
                info[f"reward_{k}"] = np.where(diverged, 0.0, info[f"reward_{k}"])
            info["tension"][diverged] = 0.0
            info["slack"][diverged] = False
        else:  # no context manager: the common case's numpy errors are the default's
            obs, reward, terminated, info, terms = self._outcome(a, diverged, False)
        self.episode.state.last_obs = obs
        return obs.copy(), reward, terminated, info

    def _outcome(self, a: np.ndarray, diverged: np.ndarray, sanitize: bool):
        """``end_step``'s (obs, reward, terminated, info) and the reward terms, as if no world
        diverged (``sanitize``: some did, so their readings are kept finite)."""
        plant, episode = self.plant, self.episode
        episode.end_step(a, plant.tensions())
        readings = self._read_sensors(sanitize)
        view = self._view(self.observer.estimate(readings))
        obs = episode.observation(readings, view)
        terms = episode.reward_terms(view, plant.uav_position())
        reward = sum(terms.values())
        # not in place: numpy's overlap check makes |= on tiny arrays dearer than a new one
        terminated = plant.crashed(episode.state.tension, episode.state.setpoint) | diverged
        if type(self.task).terminated is not Task.terminated:  # the base task never ends one
            terminated = terminated | self.task.terminated(view)
        return obs, reward, terminated, self._info(view, terms, diverged), terms

    # ----------------------------------------------------------------- per-world state
    def states(self) -> dict:
        """Every per-world state dataclass of the env, by owner: the plant's and its
        sensors', the episode's and the task's. ``save_worlds`` and ``restore_worlds`` loop
        over it."""
        return {**self.plant.plant_states(), "episode": self.episode.state,
                "task": self.task.state}

    def save_worlds(self, worlds: np.ndarray) -> dict:
        """A copy of the listed worlds' Python-side state (``states()``, the plant's other
        state, the random generators), for ``restore_worlds``."""
        plant = self.plant
        return {
            "states": {k: s.save(worlds) for k, s in self.states().items()},
            "plant": plant.save_plant(worlds),
            "rng": [tuple(r.bit_generator.state
                          for r in (*plant.generators(w), self._task_rngs[w]))
                    for w in worlds],
        }

    def restore_worlds(self, worlds: np.ndarray, saved: dict) -> None:
        """Put back what ``save_worlds`` copied (the vector env's worlds that skip a step)."""
        plant = self.plant
        for k, s in self.states().items():
            s.restore(worlds, saved["states"][k])
        plant.restore_plant(worlds, saved["plant"])
        for w, (plant_rng, wind, task) in zip(worlds, saved["rng"], strict=True):
            rng, wind_rng = plant.generators(w)
            rng.bit_generator.state, wind_rng.bit_generator.state = plant_rng, wind
            self._task_rngs[w].bit_generator.state = task

    # ----------------------------------------------------------------- internals
    def _one_world(self) -> None:
        if self.plant.num_worlds != 1:  # the plant's own: the env's property costs a call
            raise RuntimeError(f"reset()/step() drive one world; this env has {self.num_worlds} "
                               "(use aecom_gym.vector.AecomVectorEnv)")

    def _reset_world(self, w: int, rng: np.random.Generator,
                     task_rng: np.random.Generator) -> None:
        plant, episode = self.plant, self.episode
        start = plant.draw_world(w, rng)
        episode.start(w, start if start is not None else 0.0, task_rng)
        plant.place_world(w, episode.state.time_in_episode)
        episode.update_task(self._task_rngs, only=w)
        plant.start_world(w, rng)
        d, ids = plant.datas[w], plant.robot.ids
        episode.start_action(w, plant.state.servo_goal[w],
                             d.ctrl[ids.gripper_actuator] if self.has_gripper else None)

    def _read_sensors(self, sanitize: bool = False):
        return self.plant.sensors.read(self._true_signals(sanitize))

    def _true_signals(self, sanitize: bool = False):
        return self.plant.true_signals(self.episode.state.tension, sanitize)

    def _view(self, estimate) -> SimView:
        plant = self.plant
        return SimView(plant.physics, plant.scene, self.episode.state.time_in_episode,
                       self.episode.setpoint, estimate)

    def _info(self, view: SimView, terms: dict[str, np.ndarray],
              diverged: np.ndarray) -> dict[str, np.ndarray]:
        plant = self.plant
        st = plant.state
        info = self.episode.info(view, terms,
                                 plant.physics.qpos[:, plant.robot.ids.root_position])
        info["diverged"] = diverged
        info["tip_mass"] = st.tip_mass.copy()
        info["tip_pos_true"] = view.tip_position.copy()
        if plant.wind is not None:
            info["wind_velocity"] = st.wind_velocity.copy()
        info.update(self.task.info(view))
        return info

