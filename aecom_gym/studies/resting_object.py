"""What aerial-grasp's resting cube costs its physics, and why no step can skip it bit for bit.

Hover-bend's env skips collision detection while the robot is out of the floor's reach
(``aecom_gym.envs.contact_gate``), with the same result bit for bit. Aerial-grasp's cube rests
on its table for most of an episode, and its contact with the table (a box on a box, four
contact points, their constraint rows in an island of their own) is computed every substep.
This study measures the two facts that decide whether the env could skip that work too:

- **contact cost**: ``mj_step(nstep=20)`` from the states an episode under random actions
  visits, with the friction bounds the env set, once as the model is and once with collision
  detection off (``mjDSBL_CONTACT``, which drops the contact rows too); CPU time, interleaved
  blocks, medians. The difference is the most any skip of the cube's contact could save;
  without contacts the cube falls, so the second variant is a price, not a physics.
- **the cube at rest**: over an episode under random actions (the robot rarely touches the
  cube), the cube's speed after each control step and the steps after which its pose had not
  changed bit for bit. A step can be skipped without changing the physics only from a fixed
  point of the dynamics, a state that the next substep returns unchanged; a cube that still
  creeps by ~1e-14 m a step never is one. MuJoCo's sleeping (``mjENBL_SLEEP``) stops such a
  cube and zeroes its speed, which changes the physics: it is not on in the model.

    python -m aecom_gym.studies.resting_object            # both tables (about 20 s)
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

import aecom_gym  # noqa: F401  (registers the IDs)

ENV_ID = "AeCoM/aerial-grasp-v0"
_CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
SHARE = "the contacts' share"  # contact_cost's key for the share of the step


def contact_cost(steps: int = 60, blocks: int = 7, seed: int = 0) -> dict[str, float]:
    """us per ``mj_step`` with the cube's contacts and with collision detection off, on the
    states of ``steps`` random-action control steps of aerial-grasp (the module docstring), and
    the contacts' share of the step."""
    from aecom_gym.studies.speed_split import random_states, replayed

    # the env's own model: the variants below edit its options
    model, substeps, states = random_states(ENV_ID, steps, seed)
    flags = model.opt.disableflags
    variants = {"with contacts": flags, "collision detection off": flags | _CONTACT_OFF}
    data = mujoco.MjData(model)
    times: dict[str, list[float]] = {k: [] for k in variants}
    try:
        for _ in range(blocks):
            for name, variant in variants.items():
                model.opt.disableflags = variant
                elapsed = 0.0
                for state, bounds in states:
                    elapsed += replayed(model, data, state, bounds, substeps, time.process_time)
                times[name].append(elapsed / (substeps * len(states)))
    finally:
        model.opt.disableflags = flags
    us = {k: 1e6 * float(np.median(v)) for k, v in times.items()}
    with_contacts, without = us["with contacts"], us["collision detection off"]
    return {**us, SHARE: (with_contacts - without) / with_contacts}


@dataclass(frozen=True)
class Rest:
    """The cube over an episode: its largest speed component after each control step (m/s or
    rad/s, (steps,)) and the steps after which its pose was bit for bit the one before."""

    speed: np.ndarray
    unchanged: int
    height: float  # m, the cube's centre above the table's top at the end

    def summary(self, settle: int) -> dict[str, float]:
        """The figures of the table, from step ``settle`` on (the cube settles onto the table
        in the first steps after a reset)."""
        s = self.speed[settle:]
        return {"steps": float(len(s)), "largest speed": float(s.max()),
                "smallest speed": float(s.min()), "unchanged steps": float(self.unchanged),
                "height over the table (m)": self.height}


def rest(steps: int = 300, seed: int = 0, settle: int = 20) -> Rest:
    """Run aerial-grasp ``steps`` control steps under random actions from ``seed`` and record
    the cube's motion from step ``settle`` on (the module docstring).

    Raises:
        RuntimeError: the episode ended (the robot crashed) before ``steps``.
    """
    from aecom_gym.tasks.aerial_grasp import OBJECT_HALF, TABLE_HEIGHT

    env = gym.make(ENV_ID)
    u = env.unwrapped
    joint = u.model.joint("object")
    qpos = slice(int(joint.qposadr[0]), int(joint.qposadr[0]) + 7)
    qvel = slice(int(joint.dofadr[0]), int(joint.dofadr[0]) + 6)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    speed, unchanged, before = [], 0, u.data.qpos[qpos].copy()
    for k in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            raise RuntimeError(f"the episode ended after {k + 1} of {steps} steps")
        pose = u.data.qpos[qpos].copy()
        speed.append(float(np.abs(u.data.qvel[qvel]).max()))
        if k >= settle and np.array_equal(pose, before):
            unchanged += 1
        before = pose
    height = float(u.data.qpos[qpos][2] - TABLE_HEIGHT - OBJECT_HALF)
    env.close()
    return Rest(np.array(speed), unchanged, height)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300, help="control steps of the rest rollout")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.steps <= 20:
        p.error("--steps must be more than the 20 settling steps")
    print("| aerial-grasp, random actions | us per mj_step |")
    print("|---|---|")
    cost = contact_cost(seed=args.seed)
    for name in ("with contacts", "collision detection off"):
        print(f"| {name} | {cost[name]:.1f} |")
    print(f"| {SHARE} | {100 * cost[SHARE]:.0f} % |")
    print()
    summary = rest(args.steps, args.seed).summary(settle=20)
    print("| the cube, after each control step from step 20 | value |")
    print("|---|---|")
    for name, value in summary.items():
        print(f"| {name} | {value:.3g} |")


if __name__ == "__main__":
    main()
