"""Task objects: safety, tracking and optimization tasks for taskctl stacks."""

from tasks.bimanual import bimanual_stack
from tasks.collision import SelfCollisionAvoidance
from tasks.constraints import JointFreeze, LinearEquality
from tasks.frames import AxisAlignment, CenterOfMass, LookAt, RelativeFramePose
from tasks.optimization import MinJointVelocity, Posture
from tasks.safety import JointLimitTask, JointPositionLimits, JointVelocityLimits, approach_bounds
from tasks.standard import standard_stack
from tasks.tracking import FrameOrientation, FramePose, FramePoseSecondOrder, FramePosition, FrameTarget
from tasks.variants import icat_variant

__all__ = [
    "AxisAlignment",
    "CenterOfMass",
    "FrameOrientation",
    "FramePose",
    "FramePoseSecondOrder",
    "FramePosition",
    "FrameTarget",
    "JointFreeze",
    "JointLimitTask",
    "JointPositionLimits",
    "JointVelocityLimits",
    "LinearEquality",
    "LookAt",
    "MinJointVelocity",
    "Posture",
    "RelativeFramePose",
    "SelfCollisionAvoidance",
    "approach_bounds",
    "bimanual_stack",
    "icat_variant",
    "standard_stack",
]
