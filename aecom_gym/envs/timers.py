"""MuJoCo's profiling timers, paused while an env steps its physics.

MuJoCo times the stages of every ``mj_step`` into ``data.timer`` through one process-wide
callback, ``mjcb_time``, and its Python bindings install a clock there: 38 clock reads per
``mj_step``, 3-5 % of a plain ``mj_step`` of the flying robot (``python -m
aecom_gym.studies.speed_split ID --timers``) and more of the env's cheaper one. Nothing in the
dynamics reads a timer, so the env's physics steps with the callback unset, bit-identically, and
puts back what was there when it returns: other MuJoCo code in the process keeps its timers.
Within the env's steps ``data.timer`` counts the stages (``number``) and adds no time
(``duration``).

Pauses that overlap (two envs stepping in two Python threads, whose ``mj_step`` releases the
GIL) share one count: the callback is unset at the first and put back when the last ends. The
callback is the library's one global, so MuJoCo code in another thread that steps while an env
steps runs untimed too.

Where the MuJoCo library does not export the callback (a build other than the wheel's), the
timers stay on and the physics is the same: ``PAUSE.active`` says which.
"""

from __future__ import annotations

import ctypes
import glob
import os
import threading

import mujoco

_LIBRARIES = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")  # Linux, macOS, Windows wheels


def _callback_slot() -> ctypes.c_void_p | None:
    """The library's ``mjcb_time`` pointer, read and written in place (None: not found)."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in _LIBRARIES:
        for path in sorted(glob.glob(os.path.join(folder, pattern))):
            try:  # the bindings loaded this file already, so this is their copy of the global
                return ctypes.c_void_p.in_dll(ctypes.CDLL(path), "mjcb_time")
            except (OSError, ValueError):
                continue
    return None


class TimerPause:
    """A context manager: MuJoCo's ``mjcb_time`` is unset inside it (see the module)."""

    def __init__(self, slot: ctypes.c_void_p | None):
        self._slot = slot
        self._lock = threading.Lock()
        self._depth = 0
        self._saved = None

    @property
    def active(self) -> bool:
        """Whether a pause unsets the callback (False: the library's symbol was not found)."""
        return self._slot is not None

    def __enter__(self) -> TimerPause:
        if self._slot is not None:
            with self._lock:
                if self._depth == 0:
                    self._saved = self._slot.value
                    self._slot.value = None
                self._depth += 1
        return self

    def __exit__(self, *exc) -> None:
        if self._slot is not None:
            with self._lock:
                self._depth -= 1
                if self._depth == 0:
                    self._slot.value = self._saved


PAUSE = TimerPause(_callback_slot())
