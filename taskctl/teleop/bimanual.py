"""Both arms: one reference source per gripper played together, mirrored or re-anchored sources, the mirrored
half-circle.

Mirror: the reflection ``M = diag(1, −1, 1)`` across the base frame's xz plane (Baxter's plane of symmetry)
maps a pose ``(R, p)`` to ``(M·R·M, M·p)`` (a proper rotation), a twist ``[v; ω]`` to ``[M·v; −M·ω]`` (an
angular velocity is a pseudo-vector).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from taskctl.model import RobotModel
from taskctl.reference import Reference, ReferenceSource
from taskctl.teleop.session import SIDES
from taskctl.teleop.sources import EE_FRAME, HalfCircle, make_source

_M = np.diag([1.0, -1.0, 1.0])


class Mirrored:
    """A source's references reflected across the base xz plane (the left arm's motion for the right arm)."""

    def __init__(self, source: ReferenceSource) -> None:
        self.source = source
        self.duration = source.duration

    def at(self, t: float) -> Reference | None:
        ref = self.source.at(t)
        if ref is None:
            return None
        pose = pin.SE3(_M @ ref.pose.rotation @ _M, _M @ ref.pose.translation)
        return Reference(ref.t, pose, _reflect(ref.twist), _reflect(ref.accel))


class Reanchored:
    """A source's references moved rigidly by ``T`` (base frame): pose ``T·X``, twist and acceleration
    rotated by ``T``'s rotation (e.g. a source anchored at the left gripper's start, moved to the right's)."""

    def __init__(self, source: ReferenceSource, T: pin.SE3) -> None:
        self.source, self.T = source, pin.SE3(T)
        self.duration = source.duration

    def at(self, t: float) -> Reference | None:
        ref = self.source.at(t)
        if ref is None:
            return None
        R = self.T.rotation
        twist = np.concatenate([R @ ref.twist[:3], R @ ref.twist[3:]])
        accel = np.concatenate([R @ ref.accel[:3], R @ ref.accel[3:]])
        return Reference(ref.t, self.T * ref.pose, twist, accel)


def right_arm_source(spec: str, model: RobotModel, q0: np.ndarray) -> ReferenceSource:
    """The source ``spec`` for the right gripper: built as for the left one (``make_source``), then moved
    from the left gripper's start pose to the right one's (:class:`Reanchored`), except a ``trajectory``
    (its poses are absolute: given for the right gripper)."""
    source = make_source(spec, model, q0)
    if spec.startswith("trajectory:"):
        return source
    model.update(model.check_q(q0))
    return Reanchored(source, model.frame_pose("right_gripper") * model.frame_pose(EE_FRAME).inverse())


def _reflect(twist: np.ndarray) -> np.ndarray:
    return np.concatenate([_M @ twist[:3], -(_M @ twist[3:])])


class PairSource:
    """Two sources played on one clock: ``at(t)`` is ``(left, right)``, or None while either has nothing.
    ``duration`` is the longer one's (a finite source that ended holds its last pose, as every source
    does).

    With ``independent`` (live sources: a phone per arm) an arm whose source has nothing is None in the pair
    and only that arm is held (see ``Session``); None only while both have nothing.
    """

    def __init__(self, left: ReferenceSource, right: ReferenceSource, independent: bool = False) -> None:
        self.members = (left, right)
        self.duration = max(left.duration, right.duration)
        self.independent = independent

    def at(self, t: float) -> tuple[Reference | None, Reference | None] | None:
        left, right = (member.at(t) for member in self.members)
        if left is None and right is None:
            return None
        if not self.independent and (left is None or right is None):
            return None
        return left, right

    def calibrate(self, ee_poses: tuple[pin.SE3, pin.SE3], sides: tuple[str, ...] = SIDES) -> str:
        """Calibrate each member of ``sides`` that can be against its gripper's pose (``Session``'s
        ``calibration [left|right]``)."""
        done = [
            f"{side}: {member.calibrate(pose)}"
            for side, member, pose in zip(SIDES, self.members, ee_poses, strict=True)
            if side in sides and callable(getattr(member, "calibrate", None))
        ]
        return "; ".join(done) or "this source needs no calibration"


def mirrored_halfcircles(model: RobotModel, q0: np.ndarray, **kwargs: float) -> PairSource:
    """The half-circle of :class:`~taskctl.teleop.sources.HalfCircle` on the left gripper (about
    ``left_s0``'s axis) and its mirror image on the right one (about ``right_s0``'s axis, the other way), from
    ``q0`` (a configuration of a model with both arms) [rad]."""
    left = HalfCircle.from_model(model, q0, "left_gripper", "left_s0", **kwargs)
    right = HalfCircle.from_model(model, q0, "right_gripper", "right_s0", **kwargs)
    mirror = HalfCircle(
        right.start,
        right.center,
        -right.axis,
        right.angle,
        right.rate,
        left.rest_before,
        left.duration - left.rest_before - left.sweep_time,
    )
    return PairSource(left, mirror)
