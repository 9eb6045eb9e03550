"""The physics of N worlds behind one interface: (N, ...) arrays over MjData fields, and a step.

An env holds its per-step state with a leading world axis and reads the simulator through one
of these, so the same env code runs one world (the gym env, on its ``MjData`` and
``mj_step``) or many (the native vector env, on ``mujoco.batch``'s C++ threads).

=================  ======================================================================
array              meaning
=================  ======================================================================
``qpos, qvel``     (N, nq), (N, nv) state, writable
``ctrl``           (N, nu) controls for the next step, writable
``sensordata``     (N, nsensordata), derived
``xpos, xmat``     (N, nbody, 3), (N, nbody, 9), derived
``site_xpos``      (N, nsite, 3), derived
``site_xmat``      (N, nsite, 9), derived
``ten_length``     (N, ntendon), derived
``warnings``       (N, nwarning) int, MuJoCo's warning counters of each world, live
=================  ======================================================================

Derived fields are those of the last physics step, one substep behind the state, as after
``mj_step``. Both backends compute bit-identical results for the same models and states
(``mujoco.batch`` is bit-identical to ``mj_step`` at any thread count).

A step of ``nstep`` substeps computes the sensors in its last substep only: the env reads them
once per control step, and nothing in the dynamics reads them, so the state, the derived fields
and ``sensordata`` are bit-identical to ``nstep`` plain ``mj_step`` calls, for ~7 % less physics
(the accelerometers' ``mj_rnePostConstraint`` is most of the sensor cost). Worlds the env's
``contact_gate`` finds out of the floor's reach also skip collision detection, bit-identically.
A scene of one kinematic tree (``model.ntree == 1``: every ID but aerial-grasp, whose cube is a
second tree) steps without MuJoCo's island discovery: islands group the trees that constraints
couple, so one tree is one island at most, and finding it is work without effect (1-2 % of a
step), bit-identically. Every step runs with MuJoCo's profiling timers paused (``timers``):
3-5 % of a plain ``mj_step`` and more of the env's cheaper one, bit-identically.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from aecom_gym.envs.timers import PAUSE

FIELDS = ("qpos", "qvel", "ctrl", "sensordata", "xpos", "xmat", "site_xpos", "site_xmat",
          "ten_length")

_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
_ISLAND_OFF = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)


def step_sensing_last(opts: Sequence, step: Callable[[int], None], nstep: int,
                      skip_contacts: np.ndarray | None = None,
                      one_tree: bool = False) -> None:
    """Run ``step(n)`` (n substeps of every world) as ``nstep - 1`` substeps with the sensors
    disabled in the worlds' options ``opts`` (their models' ``opt``), then one with them as
    they were; where the bool array ``skip_contacts[i]`` is set, collision detection is off in
    world i for all ``nstep`` (see ``contact_gate``); ``one_tree`` (the scene is one kinematic
    tree) turns island discovery off."""
    flags = [o.disableflags for o in opts]
    skips = [False] * len(flags) if skip_contacts is None else skip_contacts.tolist()
    last = [substep_flags(f, one_tree, skip) for f, skip in zip(flags, skips, strict=True)]
    try:
        with PAUSE:
            if nstep > 1:
                for o, f in zip(opts, last, strict=True):
                    o.disableflags = f | _SENSOR_OFF
                step(nstep - 1)
            for o, f in zip(opts, last, strict=True):
                o.disableflags = f
            step(1)
    finally:
        for o, f in zip(opts, flags, strict=True):
            o.disableflags = f


def substep_flags(flags: int, one_tree: bool, skip_contacts: bool) -> int:
    """A world's disable flags for a step's substeps (the last one's: the sensors are off in
    the others) from its own ``flags``: island discovery off in a scene of one tree, collision
    detection off where the contact gate skips it."""
    if one_tree:
        flags |= _ISLAND_OFF
    return flags | _CONTACT_OFF if skip_contacts else flags


class SingleWorld:
    """One world on its own ``MjData``: the arrays are (1, ...) views of ``data``'s fields."""

    num_worlds = 1
    fields = FIELDS

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        self._opt = model.opt  # fetched once: each access builds a new wrapper
        self._one_tree = model.ntree == 1
        for name in FIELDS:
            setattr(self, name, getattr(data, name)[None])
        self.warnings = data.warning.number[None]  # a live view, read once

    def step(self, worlds: np.ndarray, nstep: int,
             skip_contacts: np.ndarray | None = None) -> None:
        """``nstep`` physics steps of the listed worlds (here: world 0 or none); worlds where
        the (N,) mask ``skip_contacts`` is set step without collision detection."""
        if not len(worlds):
            return
        # step_sensing_last's sequence, without its per-world lists (~2 us of a step)
        opt = self._opt
        flags = opt.disableflags
        last = substep_flags(flags, self._one_tree,
                             skip_contacts is not None and skip_contacts[0])
        try:
            with PAUSE:
                if nstep > 1:
                    opt.disableflags = last | _SENSOR_OFF
                    self._mj_step(nstep - 1)
                opt.disableflags = last
                self._mj_step(1)
        finally:
            opt.disableflags = flags

    def _mj_step(self, nstep: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=nstep)

    def __getstate__(self):
        return {"model": self.model, "data": self.data}  # the views and the options are rebuilt

    def __setstate__(self, state):
        self.__init__(state["model"], state["data"])

    def field(self, name: str) -> np.ndarray:
        """(N, ...) array over another MjData field (``xfrc_applied`` writable)."""
        return getattr(self.data, name)[None]

    def warning_counts(self) -> np.ndarray:
        """(N,) total MuJoCo warnings raised so far in each world."""
        return self.warnings.sum(axis=1)

    def load(self, world: int, data: mujoco.MjData) -> None:
        """Make ``data`` (after a reset and ``mj_forward``) world ``world``'s state."""
        if data is not self.data:
            raise ValueError("a single world resets in place, on its own MjData")

    def set_models(self, models: list[mujoco.MjModel]) -> None:
        """Call after editing a world's model (a single world reads its model directly)."""

    def sync(self, world: int, data: mujoco.MjData) -> mujoco.MjData:
        """``data`` holding world ``world``'s current MjData (to render or inspect it)."""
        return self.data


class BatchedWorlds:
    """N worlds stepped together on ``mujoco.batch``'s thread pool (GIL released).

    The batch is not persistent: each thread steps its worlds on one ``MjData``, loading and
    saving each world's integration state, rather than keeping an ``MjData`` per world. The
    bound arrays are each world's own either way, and the results are bit-identical; the
    working set is one ``MjData`` a thread instead of N, so the MuJoCo stepping and the numpy
    after it run in warmer caches (the 8-world vector env's step costs a few percent less than
    with an ``MjData`` per world: ``docs/performance.md``). The batch's ``MjData`` holds some
    world's unbound derived fields, so ``sync`` recomputes them.

    Args:
        models: one model per world (each world's randomised copy), all of one layout.
        nthread: threads (default: min(N, CPU count)).
    """

    fields = FIELDS

    def __init__(self, models: list[mujoco.MjModel], nthread: int | None = None):
        from mujoco.batch import Batch

        self.num_worlds = n = len(models)
        threads = nthread or min(n, os.cpu_count() or 1)
        self.batch = Batch(models[0], nsim=n, nthread=threads, persistent=False)
        self.batch.set_models(models)
        for name in FIELDS:
            setattr(self, name, self.batch.bind(name))
        self._state_size = mujoco.mj_stateSize(models[0], mujoco.mjtState.mjSTATE_INTEGRATION)
        self._models = models
        self._opts = [m.opt for m in models]
        self._one_tree = models[0].ntree == 1  # one layout: every world's the same
        self.warnings = self.batch.warning[:, :, 1]  # live: (nsim, nwarning, (lastinfo, number))

    def step(self, worlds: np.ndarray, nstep: int,
             skip_contacts: np.ndarray | None = None) -> None:
        if len(worlds) == self.num_worlds:  # all: the batch's own path, ~60 us faster than ids
            step_sensing_last(self._opts, lambda n: self.batch.step(nstep=n), nstep,
                              skip_contacts, self._one_tree)
        elif len(worlds):
            step_sensing_last([self._opts[w] for w in worlds],
                              lambda n: self.batch.step(ids=worlds, nstep=n), nstep,
                              None if skip_contacts is None else skip_contacts[worlds],
                              self._one_tree)

    def field(self, name: str) -> np.ndarray:
        # bind before the first reset: a derived field is filled from the batch's next call
        return self.batch.bind(name)

    def warning_counts(self) -> np.ndarray:
        return self.warnings.sum(axis=1)

    def load(self, world: int, data: mujoco.MjData) -> None:
        # the world's integration state becomes data's; its derived fields are recomputed by the
        # same mj_forward the data has just run
        row = np.empty(self._state_size)
        mujoco.mj_getState(self._models[world], data, row, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.batch.state[world] = row
        self.batch.forward(ids=[world])

    def set_models(self, models: list[mujoco.MjModel]) -> None:
        self.batch.set_models(models)
        self._models = models
        self._opts = [m.opt for m in models]

    def sync(self, world: int, data: mujoco.MjData) -> mujoco.MjData:
        """``data`` holding world ``world``'s state, its derived fields computed there by
        ``mj_forward`` (the bound arrays' are the last substep's, one behind the state)."""
        self.batch.get_data(world, data)  # the state: the batch's MjData is some world's
        mujoco.mj_forward(self._models[world], data)
        return data
