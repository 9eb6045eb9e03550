"""aecom_gym: Gymnasium environments for AeCoM, an aerial continuum manipulator.

``import aecom_gym`` registers the env IDs below; ``gym.make("aecom_gym:AeCoM/hover-bend-v0")``
works without the import.
"""

import os

import gymnasium as gym

# headless machines have no X display: MuJoCo's offscreen renderer then needs EGL (set before
# mujoco is imported anywhere; a user's own MUJOCO_GL wins)
if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

#: env ID -> (entry point, episode length in control steps at the default 50 Hz)
ENV_IDS = {
    "AeCoM/hover-bend-v0": ("aecom_gym.envs.hover_bend:HoverBendEnv", 500),
    "AeCoM/circle-trace-v0": ("aecom_gym.envs.circle_trace:CircleTraceEnv", 500),
    "AeCoM/aerial-grasp-v0": ("aecom_gym.envs.aerial_grasp:AerialGraspEnv", 750),
    "AeCoM/varying-tip-load-v0": ("aecom_gym.envs.varying_tip_load:VaryingTipLoadEnv", 500),
}

for _id, (_entry, _steps) in ENV_IDS.items():
    if _id not in gym.registry:
        _vector = "aecom_gym.vector:" + _id.split("/")[1].removesuffix("-v0").replace("-", "_")
        gym.register(id=_id, entry_point=_entry, vector_entry_point=_vector,
                     max_episode_steps=_steps)
