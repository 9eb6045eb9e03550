"""``env.step`` against the physics it runs, replayed alone: the speed benchmark's first table
(``aecom_gym.studies.speed``).

For each (env ID, action mode) row, a block runs ``env.step`` in flight, recording what each
step applied, then replays the block's physics step by step on two twin ``MjData`` from the
episode's start: the same model (the episode's drawn robot and the hole friction's bounds and
coefficients, as each step set them) and each step's controls, once by the env's own physics
step (with the floor gate's decision: "its physics") and once by a naive
``mj_step(nstep=substeps)`` ("naive physics", which computes the sensors in every substep,
always detects collisions and runs MuJoCo's profiling timers). Both twins end where the env
ended, bit for bit (``tests/test_speed.py``). The replays follow the block rather than each
step, because work between two timed steps evicts the env's caches and slows it (+10-18 %
measured); a block and its replays are a fraction of a second apart. The difference of the
times is what the env adds to its physics.
"""

from __future__ import annotations

import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np


def env_vs_physics(rows: list[tuple[str, str]], steps: int, repeats: int) -> list[dict]:
    """``env.step`` itself against the same physics replayed alone, for each (env ID, action
    mode) row. The rows' blocks run round-robin, ``repeats`` rounds, and each figure is the
    median over the rounds, so a slow spell of the machine spoils a round of every row rather
    than every round of one row."""
    blocks = [_replayed_block(env_id, mode, steps) for env_id, mode in rows]
    times = [([], [], []) for _ in rows]
    for _ in range(repeats):
        for (block, _), row_times in zip(blocks, times, strict=True):
            for t, seconds in zip(row_times, block(), strict=True):
                t.append(seconds / steps)
    out = []
    for (env_id, mode), (_, dt), row_times in zip(rows, blocks, times, strict=True):
        step_s, phys_s, naive_s = (statistics.median(t) for t in row_times)
        out.append({"env": env_id, "mode": mode, "step_us": 1e6 * step_s,
                    "physics_us": 1e6 * phys_s, "ratio": step_s / phys_s,
                    "overhead_us": 1e6 * (step_s - phys_s), "naive_us": 1e6 * naive_s,
                    "over_naive": step_s / naive_s, "rtf": dt / step_s})
    return out


def _replayed_block(env_id: str, mode: str, steps: int):
    """(block, control period): each call of ``block()`` starts a new episode and runs
    ``steps`` calls of ``env.step``, each followed by its replays on two twins that started
    from the episode's start state: each twin gets the controls the step applied (at the
    default rates one flight-controller tick per step, so ``data.ctrl`` after the step) and
    steps ``substeps`` on the env's model, which still holds that step's hole friction: one by
    the env's own physics step (``SingleWorld.step``: sensors in the last substep only,
    collision detection skipped where the env's floor gate skipped it), one by a plain
    ``mj_step``. It returns (seconds in ``env.step``, in the own-physics replays, in the naive
    ones); ``block.end`` holds the last call's end ``qpos`` (``"env"``, ``"replay"``,
    ``"naive"``)."""
    from aecom_gym.envs.physics import SingleWorld

    env = gym.make(env_id, action_mode=mode).unwrapped
    if env.flight_ticks != 1:
        raise ValueError("the replay assumes one flight-controller tick per control step")
    env.reset(seed=0)
    actions = _flying_actions(env, steps)
    pilot = _hover_pilot(env)
    model = env.model
    twin, naive = mujoco.MjData(model), mujoco.MjData(model)
    twin_physics = SingleWorld(model, twin)
    world_0, skip = np.zeros(1, int), np.zeros(1, dtype=bool)
    gate, height = env.plant.floor_gate, env.robot.ids.root_position.start + 2  # the UAV's z

    # what each step applied, for the replays after the block: its controls, the hole
    # friction's bounds and coefficients it wrote into the model, the gate's decision
    ctrls = np.empty((len(actions), model.nu))
    bounds = np.empty((len(actions), model.ntendon))
    wraps = np.empty((len(actions), model.nwrap))
    skips = np.zeros(len(actions), dtype=bool)

    def block():
        env.reset()  # the episode's robot is drawn into the model, which the twin shares
        mujoco.mj_copyData(twin, model, env.data)
        mujoco.mj_copyData(naive, model, env.data)
        env_s = physics_s = naive_s = 0.0
        for k, action in enumerate(actions):
            if pilot is not None:  # outside the timed call
                action[:4] = pilot(env.data)
            if gate is not None:
                skips[k] = gate.clear(env.data.qpos[height:height + 1],
                                      env.data.qvel[height:height + 1])[0]
            t = time.perf_counter()
            terminated = env.step(action)[2]
            env_s += time.perf_counter() - t
            if terminated:  # a crashed robot's physics (floor contacts) is not flight
                raise RuntimeError(f"{env_id} ({mode}): the episode ended at step {k} of the "
                                   "benchmark; it would not time flight")
            ctrls[k] = env.data.ctrl
            bounds[k] = model.tendon_frictionloss
            wraps[k] = model.wrap_prm
        # the replays after the block, not between its steps: work between two timed steps
        # evicts the env's caches and slows it (+10-18 % measured)
        kept = model.tendon_frictionloss.copy(), model.wrap_prm.copy()
        for k in range(len(actions)):
            model.tendon_frictionloss[:], model.wrap_prm[:] = bounds[k], wraps[k]
            twin.ctrl[:] = naive.ctrl[:] = ctrls[k]
            skip[0] = skips[k]
            t = time.perf_counter()
            twin_physics.step(world_0, env.substeps, skip)
            physics_s += time.perf_counter() - t
            t = time.perf_counter()
            mujoco.mj_step(model, naive, nstep=env.substeps)
            naive_s += time.perf_counter() - t
        model.tendon_frictionloss[:], model.wrap_prm[:] = kept
        block.end = {"env": env.data.qpos.copy(), "replay": twin.qpos.copy(),
                     "naive": naive.qpos.copy()}
        return env_s, physics_s, naive_s

    return block, env.dt


def _flying_actions(env, steps: int) -> np.ndarray:
    """Random tendon (and set-point offset) commands; the UAV channels of the modes that fly
    the UAV from the action are overwritten by ``_hover_pilot`` step by step."""
    rng = np.random.default_rng(0)
    return rng.uniform(-0.3, 0.3, (steps, env.action_space.shape[0])).astype(np.float32)


def _hover_pilot(env):
    """For ``rotors`` and ``ctbr`` modes, a function of the true state (``MjData``) -> the
    action's 4 UAV channels that hold the hover, so that the benchmark times flight, not a
    robot lying on the floor; None in the modes whose built-in flight controller holds it.

    rotors: a second instance of the env's sliding-mode flight controller. ctbr: a PD position
    loop through small tilt angles and a proportional attitude loop to body rates.
    """
    from aecom_gym.control.flight import FlightParams, SlidingModeFlightController

    mode, acts, ids = env.actions.mode, env.actions, env.robot.ids
    params = FlightParams.from_model(env.model)
    pos, vel, att, rates = ids.root_position, ids.root_velocity, ids.root_quat, ids.root_rates
    setpoint, g = env.data.qpos[pos].copy(), -env.model.opt.gravity[2]
    if mode == "rotors":
        flight = SlidingModeFlightController(params)

        def rotors(d):
            thrusts = flight(d.qpos[pos], d.qvel[vel], d.qpos[att], d.qvel[rates], setpoint,
                             dt=env.dt)
            return 2.0 * thrusts / acts.max_thrust - 1.0

        return rotors
    if mode != "ctbr":
        return None

    def ctbr(d):
        w, x, y, z = d.qpos[att]
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        acc = 2.0 * (setpoint - d.qpos[pos]) - 1.5 * d.qvel[vel]  # m/s^2, world
        collective = params.mass * (g + acc[2]) / (np.cos(roll) * np.cos(pitch))
        # small angles, heading ~0: a_x ~ g pitch, a_y ~ -g roll
        att_error = np.array([-acc[1] / g - roll, acc[0] / g - pitch, -yaw])
        rates = 6.0 * att_error / np.asarray(acts.rate_limit)
        return np.concatenate([[collective / (2.0 * acts.max_thrust) - 1.0], rates])

    return ctbr
