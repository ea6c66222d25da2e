"""WebXR viewer poses → end-effector references, with pose-jump protection.

WebXR's reference spaces are right-handed with y up and −z forward (the way the phone faced when the session
started). The robot base frame has x forward, y left, z up, so a WebXR vector ``v`` is ``XR_TO_BASE · v`` in
the base frame, and a WebXR rotation ``R`` is ``XR_TO_BASE · R · XR_TO_BASEᵀ``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from estimators.rotations import quat_to_matrix
from taskctl.reference import Reference
from taskctl.teleop.phone.protocol import PoseSample

XR_TO_BASE = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


class XrMapping:
    """Hold-to-move on WebXR poses: while held, the reference moves by the phone's displacement and rotation
    since the press (in the base frame, displacement times ``scale``); released, it holds.

    A jump between consecutive poses of more than ``max_jump`` [m] or ``max_turn`` [rad] (tracking lost and
    re-localised) re-anchors at the new pose instead of moving; ``jumps`` counts them.
    """

    def __init__(
        self, start: pin.SE3, scale: float = 1.0, max_jump: float = 0.05, max_turn: float = math.radians(30)
    ) -> None:
        if not (scale > 0 and max_jump > 0 and max_turn > 0):
            raise ValueError("scale, max_jump and max_turn must be positive")
        self.held_pose = pin.SE3(start)
        self.scale, self.max_jump, self.max_turn = scale, max_jump, max_turn
        self.holding = False
        self.jumps = 0
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._anchor: tuple[np.ndarray, np.ndarray, pin.SE3] | None = None
        self._t0: float | None = None

    def release(self) -> None:
        """Disengage now: the reference holds where it is."""
        self.holding = False
        self._anchor = None

    def anchor(self, pose: pin.SE3) -> None:
        """Hold the reference at ``pose`` (base frame); the next press moves from it."""
        self.release()
        self.held_pose = pin.SE3(pose)

    def update(self, sample: PoseSample, hold: bool) -> Reference:
        """The reference for one viewer pose with the hold state at its time."""
        position = XR_TO_BASE @ sample.position
        rotation = XR_TO_BASE @ quat_to_matrix(sample.quat / np.linalg.norm(sample.quat)) @ XR_TO_BASE.T
        self._t0 = sample.t if self._t0 is None else self._t0
        if self._previous is not None and self._anchor is not None:
            moved = float(np.linalg.norm(position - self._previous[0]))
            turned = float(np.linalg.norm(pin.log3(rotation @ self._previous[1].T)))
            if moved > self.max_jump or turned > self.max_turn:
                self.jumps += 1
                self._anchor = (position, rotation, pin.SE3(self.held_pose))
        self._previous = (position, rotation)
        if not hold:
            self.release()
        elif self._anchor is None:
            self.holding = True
            self._anchor = (position, rotation, pin.SE3(self.held_pose))
        if self._anchor is not None:
            p0, r0, pose0 = self._anchor
            self.held_pose = pin.SE3(
                rotation @ r0.T @ pose0.rotation, pose0.translation + self.scale * (position - p0)
            )
        return Reference(sample.t - self._t0, pin.SE3(self.held_pose))
