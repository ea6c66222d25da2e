"""Williams' modified-DH kinematics of Baxter's left arm, as used by the 2020 SofAr system.

Frames: the DH base frame sits at the ``left_s0`` joint frame at q = 0 (z along the s0 axis), and is related
to the MJCF/URDF base (world) frame by :data:`DH_BASE_IN_WORLD`. The DH end effector lies on the w2 axis,
0.018925 m short of ``left_gripper`` along the gripper z axis (:data:`DH_EE_IN_GRIPPER`). Jacobians are
geometric, 6×7, rows ``[linear; angular]``, expressed in the DH base frame at the end-effector origin.
:func:`fk` and :func:`jacobian` evaluate a Pinocchio chain built from the DH table (:func:`build_model`); they
share one cached model, so they are not thread-safe; use :func:`robot_model` for an own instance.

The DH model is not exactly the URDF: Williams' upper-arm length L2 = 0.36435 m while the URDF's s1→e1
distance along the e0 axis is 0.102 + 0.26242 = 0.36442 m, so the DH end effector is off by a constant
7·10⁻⁵ m vector along the e0 axis at every configuration; orientations agree exactly.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robots.baxter.limits import ARM_JOINTS, limit_vectors
from taskctl.model import RobotModel

LINK_LENGTHS: tuple[float, ...] = (0.27035, 0.069, 0.36435, 0.069, 0.37429, 0.010, 0.3683)
"""L0…L6 [m]."""

_L0, _L1, _L2, _L3, _L4, _L5, _L6 = LINK_LENGTHS
_HALF_PI = 0.5 * np.pi

DH_TABLE = np.array(
    [
        # alpha_{i-1} [rad], a_{i-1} [m], d_i [m], theta offset [rad]
        [0.0, 0.0, _L0, 0.0],
        [-_HALF_PI, _L1, 0.0, _HALF_PI],
        [_HALF_PI, 0.0, _L2, 0.0],
        [-_HALF_PI, _L3, 0.0, 0.0],
        [_HALF_PI, 0.0, _L4, 0.0],
        [-_HALF_PI, _L5, 0.0, 0.0],
        [_HALF_PI, 0.0, 0.0, 0.0],
    ]
)
DH_TABLE.setflags(write=False)
"""Modified (Craig) DH rows of joints 1…7; joint angle q_i is added to the theta offset."""

TOOL = pin.SE3(np.eye(3), np.array([0.0, 0.0, _L6]))
"""Constant transform from DH frame 7 to the end effector."""

EE_FRAME = "dh_ee"
"""Name of the end-effector frame of :func:`build_model`."""

_WRIST_TO_GRIPPER = 0.115975 + 0.11355 + 0.025 + 0.1327
"""URDF distance from the w1/w2 axes' crossing to ``left_gripper`` along the w2 axis [m]."""

DH_BASE_IN_WORLD = pin.SE3(
    pin.rpy.rpyToMatrix(0.0, 0.0, 0.7854), np.array([0.024645, 0.219645, 0.118588])
) * pin.SE3(np.eye(3), np.array([0.055695, 0.0, 0.011038]))
"""Pose of the DH base in the world (MJCF base) frame: ``left_torso_arm_mount``, then the s0 origin."""

DH_EE_IN_GRIPPER = pin.SE3(np.eye(3), np.array([0.0, 0.0, _L6 - _WRIST_TO_GRIPPER]))
"""Pose of the DH end effector in the ``left_gripper`` frame: same axes, 0.018925 m back along z."""


def build_model(table: np.ndarray = DH_TABLE) -> pin.Model:
    """A Pinocchio chain of the DH rows ``table`` (7×4) with joints ``left_s0 … left_w2`` and frame ``dh_ee``.

    Row i gives the constant placement ``Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ offset) Tz(d_i)`` of joint i, which then
    turns about its z axis (Rz(q) commutes with Tz(d)).
    """
    model = pin.Model()
    model.name = "baxter_left_dh"
    joint = 0
    for joint_name, (alpha, a, d, offset) in zip(ARM_JOINTS, np.asarray(table, dtype=float), strict=True):
        placement = pin.SE3(pin.rpy.rpyToMatrix(alpha, 0.0, 0.0), np.array([a, 0.0, 0.0])) * pin.SE3(
            pin.rpy.rpyToMatrix(0.0, 0.0, offset), np.array([0.0, 0.0, d])
        )
        joint = model.addJoint(joint, pin.JointModelRZ(), placement, f"left_{joint_name}")
    model.addFrame(pin.Frame(EE_FRAME, joint, TOOL, pin.FrameType.OP_FRAME))
    return model


def robot_model(limits: str = "sofar", table: np.ndarray = DH_TABLE) -> RobotModel:
    """The DH left arm as a :class:`RobotModel` (base = DH base frame, end effector ``dh_ee``).

    ``limits`` names a set of ``robots.baxter.limits.LIMIT_SETS``; the default is the 2020 system's.
    """
    model = build_model(table)
    q_min, q_max, v_max = limit_vectors(limits, [f"left_{joint}" for joint in ARM_JOINTS])
    return RobotModel(model, q_min, q_max, v_max, end_effectors=(EE_FRAME,), name=f"baxter_left_dh_{limits}")


_ROBOT = robot_model()


def fk(q: np.ndarray) -> pin.SE3:
    """End-effector pose in the DH base frame at joint angles ``q`` (7,) [rad]."""
    _ROBOT.update(q)
    return _ROBOT.frame_pose(EE_FRAME)


def jacobian(q: np.ndarray) -> np.ndarray:
    """Geometric Jacobian (6, 7), ``[linear; angular]``, DH base frame, at the end-effector origin."""
    _ROBOT.update(q)
    return _ROBOT.frame_jacobian(EE_FRAME).copy()


def to_world(pose_dh: pin.SE3) -> pin.SE3:
    """A pose in the DH base frame, expressed in the world (MJCF base) frame."""
    return DH_BASE_IN_WORLD * pose_dh


def from_world(pose_world: pin.SE3) -> pin.SE3:
    """A pose in the world (MJCF base) frame, expressed in the DH base frame."""
    return DH_BASE_IN_WORLD.actInv(pose_world)


def jacobian_to_world(jacobian_dh: np.ndarray) -> np.ndarray:
    """A 6×n ``[linear; angular]`` Jacobian in the DH base frame, rotated into the world frame."""
    rotation = DH_BASE_IN_WORLD.rotation
    return np.vstack([rotation @ jacobian_dh[:3], rotation @ jacobian_dh[3:]])
