"""Test session setup."""

import os

# Headless offscreen rendering: MuJoCo picks its GL backend when it is first imported, which can
# happen in any test module, so set it before collection.
os.environ.setdefault("MUJOCO_GL", "egl")
