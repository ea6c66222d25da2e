"""Task objects: safety, tracking and optimization tasks for taskctl stacks."""

from tasks.bimanual import bimanual_stack
from tasks.collision import SelfCollisionAvoidance
from tasks.optimization import MinJointVelocity, Posture
from tasks.safety import JointLimitTask, JointPositionLimits, JointVelocityLimits, approach_bounds
from tasks.standard import standard_stack
from tasks.tracking import FramePose, FramePoseSecondOrder, FrameTarget

__all__ = [
    "FramePose",
    "FramePoseSecondOrder",
    "FrameTarget",
    "JointLimitTask",
    "JointPositionLimits",
    "JointVelocityLimits",
    "MinJointVelocity",
    "Posture",
    "SelfCollisionAvoidance",
    "approach_bounds",
    "bimanual_stack",
    "standard_stack",
]
