"""The episode core: the per-step logic every plant runs, once.

``EpisodeCore`` owns what an episode is, apart from the robot it runs on: the time in the
episode, the previous action and the action change, the slack counters, the UAV set point and
the policy's shaped offset, the calls into the task, the shared reward terms, the gripper map
and the info keys common to every task. A plant (the sim env, N worlds; the hardware env, one)
supplies readings and takes commands, nothing more:

=================================  ========================================================
plant                              core
=================================  ========================================================
reset world w: start set point     ``start(w, setpoint, rng)``, then ``update_task(only=w)``
the commanded take-up at reset     ``start_action(w, take_up, gripper_opening)``
each step, before the commands     ``begin_step(a)`` (targets, set-point offset)
the commands                       ``spool_goals(a)``, ``gripper_opening(a)``, ``setpoint``
after the physics / the tick       ``end_step(a, tension)`` (time, action change, slack)
observation, reward, info          ``observation(readings, view)``, ``reward_terms(view, p)``,
                                   ``info(view, terms, uav_position)``
=================================  ========================================================

Every array has a leading axis of N worlds and every operation is numpy across worlds, so a
world's numbers do not depend on how many are computed with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aecom_gym.kernels import kernel
from aecom_gym.tasks.base import Task
from aecom_gym.tasks.interface import TaskInterface
from aecom_gym.tasks.rewards import SharedTerms
from aecom_gym.tasks.setpoint import shape_offset
from aecom_gym.tasks.state import WorldBatch, per_world
from aecom_gym.tendons import count_slack


@dataclass
class EpisodeState(WorldBatch):
    """An episode's per-world state, the same on both plants.

    Units: m, m/s, s, N; actions in [-1, 1].
    """

    setpoint: np.ndarray = per_world(3)  # the task's UAV set point (world)
    setpoint_velocity: np.ndarray = per_world(3)  # its velocity, fed forward
    setpoint_offset: np.ndarray = per_world(3)  # arm+setpoint: the shaped policy offset
    offset_rate: np.ndarray = per_world(3)  # the offset's velocity
    reference_velocity: np.ndarray = per_world(3)  # velocity fed to the flight controller
    time_in_episode: np.ndarray = per_world()
    previous_action: np.ndarray = per_world("action_dim")
    action_change: np.ndarray = per_world("action_dim")
    slack_time: np.ndarray = per_world(4)  # s each tendon spent slack
    slack_events: np.ndarray = per_world(4, dtype=np.int64)  # taut-to-slack transitions
    tension: np.ndarray = per_world(4)  # N, the last measured tensions
    was_slack: np.ndarray = per_world(4, dtype=bool)
    last_obs: np.ndarray = per_world("obs_dim", dtype=np.float32)  # the last good observation


class EpisodeCore:
    """A task's episodes on N worlds of a plant.

    Args:
        task: the task, bound to the plant (``Task.bind``).
        interface: the task's action map and observation builder on this robot.
        shared_terms: the shared reward terms and their weights.
        slack_threshold: N, a tendon below this tension is slack.
        dt: s, the control period.
        num_worlds: N.
        truth: whether the plant has ground truth (the sim): the task's own reward terms are
            computed from it; without (the robot) they are reported as 0.
    """

    def __init__(self, task: Task, interface: TaskInterface, shared_terms: SharedTerms,
                 slack_threshold: float, dt: float, num_worlds: int, truth: bool):
        self.task, self.shared_terms, self.truth = task, shared_terms, truth
        self.actions, self.observer = interface.actions, interface.observer
        self.slack_threshold, self.dt = slack_threshold, dt
        self.state = EpisodeState.zeros(num_worlds, action_dim=self.actions.dim,
                                        obs_dim=self.observer.size)

    # ----------------------------------------------------------------- reset
    def start(self, w: int, setpoint: np.ndarray, rng: np.random.Generator) -> None:
        """Start world ``w``'s episode at the UAV set point ``setpoint`` (3,) m; the task
        draws its targets from ``rng``, its own generator."""
        st = self.state
        st.setpoint[w] = setpoint
        for name in ("setpoint_velocity", "setpoint_offset", "offset_rate", "reference_velocity",
                     "time_in_episode", "slack_time", "slack_events"):
            getattr(st, name)[w] = 0
        self.task.reset(w, st.setpoint[w].copy(), rng)

    def start_action(self, w: int, take_up: np.ndarray, gripper_opening: float | None) -> None:
        """World ``w``'s previous action at reset: what the plant holds, the spools' take-up
        (4,) m and the fingers' opening (m), as an action; no action change yet."""
        st = self.state
        st.previous_action[w] = 0.0
        st.previous_action[w, self.actions.tendon_slice] = self.actions.tendon_action(take_up)
        if self.task.has_gripper:
            st.previous_action[w, -1] = self.actions.gripper_channel(gripper_opening)
        st.action_change[w] = 0.0

    def start_tension(self, worlds: np.ndarray, tension: np.ndarray) -> None:
        """The listed worlds' tensions (N, 4) at reset, and which tendons start slack."""
        st = self.state
        st.tension[worlds] = tension[worlds]
        st.was_slack[worlds] = st.tension[worlds] < self.slack_threshold

    def update_task(self, rngs: list, only: int | None = None) -> None:
        """Advance the task's targets to each world's time (after a reset, ``only`` that
        world's); the task may move the set points."""
        st = self.state
        moved = self.task.update(st.time_in_episode, rngs, only)
        if moved is not None:
            st.setpoint, st.setpoint_velocity = moved

    # ----------------------------------------------------------------- step
    def begin_step(self, a: np.ndarray, rngs: list) -> None:
        """Before the commands of action ``a`` (N, dim), validated: the task's targets, the
        policy's set-point offset (``arm+setpoint``), the reference velocity."""
        st = self.state
        self.update_task(rngs)
        if self.actions.mode == "arm+setpoint":
            shape_offset(a, float(self.actions.setpoint_range), st.setpoint_offset,
                         st.offset_rate, self.dt)
        np.add(st.setpoint_velocity, st.offset_rate, out=st.reference_velocity)

    def spool_goals(self, a: np.ndarray) -> np.ndarray:
        """(N, 4) m, the spools' take-up the action asks for."""
        return self.actions.spool_goals(a)

    def gripper_opening(self, a: np.ndarray) -> np.ndarray:
        """(N,) m, the finger opening the action's gripper channel asks for (-1 closed, +1
        open); the one gripper map, which both plants command."""
        return self.actions.gripper_opening(a)

    @property
    def setpoint(self) -> np.ndarray:
        """(N, 3) m, the commanded UAV set point: the task's plus the policy's offset."""
        return self.state.setpoint + self.state.setpoint_offset

    def end_step(self, a: np.ndarray, tension: np.ndarray) -> None:
        """After the plant carried out action ``a``: the clock, the action change and the
        slack counters on the measured tensions (N, 4) N."""
        st = self.state
        change, slack = np.empty(a.shape), np.empty(tension.shape, dtype=bool)
        _end_step(st.time_in_episode, self.dt, a, st.previous_action, change, tension,
                  st.was_slack, st.slack_time, st.slack_events, self.slack_threshold, slack)
        st.action_change, st.previous_action = change, a
        st.tension, st.was_slack = tension, slack

    def observation(self, readings, view) -> np.ndarray:
        """(N, obs_dim) float32: the common layout from the plant's ``readings``, the task's
        fields from its ``view``, then the previous action."""
        return self.observer.build(readings, view.estimate, view.setpoint,
                                   self.task.observation(view), self.state.previous_action)

    def reward_terms(self, view, uav_position: np.ndarray | None) -> dict[str, np.ndarray]:
        """Each reward term (N,): the task's (from ground truth, 0 without), then the shared
        ones (``uav_position`` (N, 3) m for the hover term; None on a bench mount)."""
        st = self.state
        n = len(st.time_in_episode)
        task_terms = (self.task.reward(view) if self.truth
                      else {k: np.zeros(n) for k in self.task.terms})
        # p - s - o, not p - (s + o): the same rounding on both plants, and as recorded
        error = None if uav_position is None else uav_position - st.setpoint - st.setpoint_offset
        return {**task_terms, **self.shared_terms(st.was_slack, st.action_change, error)}

    def zero_terms(self) -> dict[str, np.ndarray]:
        """Every reward term at 0 (the info of a reset, before any step)."""
        n = len(self.state.time_in_episode)
        shared = self.shared_terms(self.state.was_slack, self.state.action_change, None)
        return {k: np.zeros(n) for k in (*self.task.terms, *shared)}

    def info(self, view, terms: dict[str, np.ndarray],
             uav_position: np.ndarray) -> dict[str, np.ndarray]:
        """The info keys common to every task and plant, each (N, ...): ``reward_<term>``,
        ``tension``, ``slack``, ``slack_time``, ``slack_events``, ``tip_pos_imu_pcc``,
        ``tip_pos_tendon_pcc``, ``uav_position`` and ``setpoint`` (m, world). Every entry is
        a fresh array."""
        st, est = self.state, view.estimate
        info: dict[str, np.ndarray] = {f"reward_{k}": v for k, v in terms.items()}
        info["tension"] = st.tension.copy()
        info["slack"] = st.was_slack.copy()
        info["slack_time"] = st.slack_time.copy()
        info["slack_events"] = st.slack_events.copy()
        info["tip_pos_imu_pcc"] = est.tip_world_imu_pcc
        info["tip_pos_tendon_pcc"] = est.tip_world_tendon_pcc
        info["uav_position"] = np.array(uav_position, dtype=float)
        info["setpoint"] = view.setpoint
        return info


@kernel
def _end_step(time, dt, a, previous, change, tension, was_slack, slack_time, slack_events,
              threshold, slack):
    """``EpisodeCore.end_step`` of N worlds: ``time`` (N,) s on by ``dt``, ``change`` (N, dim)
    = ``a - previous``, the slack counters (``tendons.count_slack``) on ``tension`` into
    ``slack``."""
    for n in range(time.shape[0]):
        time[n] += dt
        for i in range(a.shape[1]):
            change[n, i] = a[n, i] - previous[n, i]
    count_slack(tension, was_slack, slack_time, slack_events, threshold, dt, slack)


def world_row(info: dict[str, np.ndarray], w: int) -> dict:
    """World ``w``'s entries of a batched info dict: Python scalars and rows (the one-world
    API's info on either plant). ``EpisodeCore.info`` and the plants build every entry as a
    fresh array, so a row aliases no env state and needs no second copy."""
    return {k: (v.item(w) if v.ndim == 1 else v[w]) for k, v in info.items()}
