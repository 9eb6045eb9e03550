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
=================  ======================================================================

Derived fields are those of the last physics step, one substep behind the state, as after
``mj_step``. Both backends compute bit-identical results for the same models and states
(``mujoco.batch`` is bit-identical to ``mj_step`` at any thread count).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

FIELDS = ("qpos", "qvel", "ctrl", "sensordata", "xpos", "xmat", "site_xpos", "site_xmat",
          "ten_length")


class SingleWorld:
    """One world on its own ``MjData``: the arrays are (1, ...) views of ``data``'s fields."""

    num_worlds = 1

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        for name in FIELDS:
            setattr(self, name, getattr(data, name)[None])
        self._warnings = data.warning.number  # a live view, read once

    def step(self, worlds: np.ndarray, nstep: int) -> None:
        """``nstep`` physics steps of the listed worlds (here: world 0 or none)."""
        if len(worlds):
            mujoco.mj_step(self.model, self.data, nstep=nstep)

    def warning_counts(self) -> np.ndarray:
        """(N,) total MuJoCo warnings raised so far in each world."""
        return np.add.reduce(self._warnings, keepdims=True)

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

    Args:
        models: one model per world (each world's randomised copy), all of one layout.
        nthread: threads (default: min(N, CPU count)).
    """

    def __init__(self, models: list[mujoco.MjModel], nthread: int | None = None):
        from mujoco.batch import Batch

        self.num_worlds = n = len(models)
        threads = nthread or min(n, os.cpu_count() or 1)
        self.batch = Batch(models[0], nsim=n, nthread=threads, persistent=True)
        self.batch.set_models(models)
        for name in FIELDS:
            setattr(self, name, self.batch.bind(name))
        self._state_size = mujoco.mj_stateSize(models[0], mujoco.mjtState.mjSTATE_INTEGRATION)
        self._models = models

    def step(self, worlds: np.ndarray, nstep: int) -> None:
        if len(worlds) == self.num_worlds:  # all: the batch's own path, ~60 us faster than ids
            self.batch.step(nstep=nstep)
        elif len(worlds):
            self.batch.step(ids=worlds, nstep=nstep)

    def warning_counts(self) -> np.ndarray:
        return self.batch.warning[:, :, 1].sum(axis=1)  # (nsim, nwarning, (lastinfo, number))

    def load(self, world: int, data: mujoco.MjData) -> None:
        # the world's integration state becomes data's; its derived fields are recomputed by the
        # same mj_forward the data has just run
        row = np.empty(self._state_size)
        mujoco.mj_getState(self._models[world], data, row, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.batch.state[world] = row
        self.batch.forward(ids=[world])

    def set_models(self, models: list[mujoco.MjModel]) -> None:
        self.batch.set_models(models)

    def sync(self, world: int, data: mujoco.MjData) -> mujoco.MjData:
        return self.batch.get_data(world, data)
