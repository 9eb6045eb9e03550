"""Compiled per-step kernels: numba's ``njit`` with the project's settings, in one code path.

Every per-step computation of the simulator (sensors and filters, the flight controller, the
capstan friction bounds, the rope tensions, the estimators, observations and rewards) is a
kernel: a plain Python function over (N, ...) arrays with a loop over the N worlds, compiled
by numba on first use and cached on disk (``cache=True``, next to the module, under
``__pycache__``). Each world's row runs the same scalar code whatever N is, so the vector env
equals N single envs bit for bit.

``NUMBA_DISABLE_JIT=1`` (set before ``import aecom_gym``) runs the very same functions as
Python: slowly, but steppable in a debugger, and how ``tests/test_kernels.py`` checks that
the compiled code computes what its source says. There is no separate numpy path.

Settings, and why:

- ``cache=True``: a new process loads the compiled code instead of compiling it again
  (``python -m aecom_gym.bench --against REV`` reports both first-use costs). The cache lives
  in ``~/.cache/aecom_gym/numba/<digest>`` (``$XDG_CACHE_HOME`` if set; under
  ``$NUMBA_CACHE_DIR`` if that is set), where the digest covers the source of every module a
  kernel can reach: numba checks only the file of the function it caches, so a kernel would
  otherwise keep running stale code after an edit to a helper or a constant in another file.
  The parts above the envs (``ABOVE_KERNELS``: baselines, deployment, hardware, studies, the
  adapters and the CLI aliases) are left out, as no kernel module may import them
  (``tests/test_layers.py``), so editing a study does not recompile the simulator.
- ``error_model="numpy"``: a division by zero gives inf or NaN as numpy does, rather than
  raising inside the step; the env's checks then see the non-finite value.
- no ``fastmath``: IEEE semantics, so results stay within rounding of the numpy they replaced.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import numba
from numba.core import config

__all__ = ["ABOVE_KERNELS", "cache_dir", "digested_sources", "kernel"]

_PACKAGE = Path(__file__).resolve().parents[1]
#: the package's files and folders that no kernel can import (they sit in layers above the
#: envs); what is not named here is in the digest, so a new module is covered by default
ABOVE_KERNELS = ("baselines", "deployment", "hardware", "studies", "vector.py", "sb3.py",
                 "bench.py", "hysteresis.py", "reversing.py", "validation.py", "pictures.py",
                 "play.py", "stability.py", "export.py")


def digested_sources() -> list[Path]:
    """The source files the cache's digest covers: the package less ``ABOVE_KERNELS``."""
    return [path for path in sorted(_PACKAGE.rglob("*.py"))
            if path.relative_to(_PACKAGE).parts[0] not in ABOVE_KERNELS]


@functools.cache
def cache_dir() -> str:
    """Where the kernels' compiled code is cached: a folder per version of the source the
    kernels can reach (the module docstring says why)."""
    digest = hashlib.sha256()
    for path in digested_sources():
        digest.update(str(path.relative_to(_PACKAGE)).encode())
        digest.update(path.read_bytes())
    root = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "aecom_gym", "numba")
    return os.path.join(root, digest.hexdigest()[:16])


def kernel(fn):
    """``fn`` compiled with the project's settings (the module docstring's)."""
    # numba picks a function's cache folder when caching is enabled, at decoration: point it at
    # ours for this function only, and leave numba's global setting as the process had it
    previous = config.CACHE_DIR
    config.CACHE_DIR = cache_dir()
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
    finally:
        config.CACHE_DIR = previous
