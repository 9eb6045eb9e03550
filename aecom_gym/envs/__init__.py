"""The AeCoM task envs. ``import aecom_gym`` registers their IDs with Gymnasium."""

from aecom_gym.envs.aerial_grasp import AerialGraspEnv
from aecom_gym.envs.base import AecomEnv
from aecom_gym.envs.circle_trace import CircleTraceEnv
from aecom_gym.envs.hover_bend import HoverBendEnv
from aecom_gym.envs.varying_tip_load import VaryingTipLoadEnv

__all__ = ["AecomEnv", "AerialGraspEnv", "CircleTraceEnv", "HoverBendEnv", "VaryingTipLoadEnv"]
