"""End-effector references: what a reference source hands the tracking task at each tick.

Frames: poses of the tracked frame in the robot base frame; twists and accelerations ``[linear; angular]`` in
the base frame at the frame's origin (m/s, rad/s; m/s², rad/s²).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class Reference:
    """One end-effector reference sample.

    Attributes:
        t: time [s] on the source's clock (0 at the source's start).
        pose: target pose of the frame in the base frame.
        twist: target twist (6,) ``[v; ω]`` [m/s, rad/s], base frame.
        accel: target acceleration (6,) ``[a; α]`` [m/s², rad/s²], base frame.
    """

    t: float
    pose: pin.SE3
    twist: np.ndarray = field(default_factory=lambda: np.zeros(6))
    accel: np.ndarray = field(default_factory=lambda: np.zeros(6))


class ReferenceSource(Protocol):
    """A source of references. ``at(t)`` returns the reference for time ``t`` [s] since the source started, or
    None when the source has nothing (yet) for that time (a stalled stream: the session holds position).
    ``duration`` is the length of a finite source [s] (``inf`` for a live stream)."""

    duration: float

    def at(self, t: float) -> Reference | None: ...
