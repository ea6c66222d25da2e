"""Both arms: one reference source per gripper played together, and the mirrored half-circle."""

from __future__ import annotations

import numpy as np

from taskctl.model import RobotModel
from taskctl.reference import Reference, ReferenceSource
from taskctl.teleop.sources import HalfCircle


class PairSource:
    """Two sources played on one clock: ``at(t)`` is ``(left, right)``, or None while either has nothing.
    ``duration`` is the longer one's (a finite source that ended holds its last pose, as every source
    does). Engage/release commands reach the members that have them (``clutch``, ``calibrate``)."""

    def __init__(self, left: ReferenceSource, right: ReferenceSource) -> None:
        self.members = (left, right)
        self.duration = max(left.duration, right.duration)

    def at(self, t: float) -> tuple[Reference, Reference] | None:
        left, right = (member.at(t) for member in self.members)
        return None if left is None or right is None else (left, right)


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
