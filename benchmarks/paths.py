"""Deterministic end-effector reference generators for the benchmark scenarios.

Every generator implements ``taskctl.reference.ReferenceSource``: ``at(t)`` gives the pose of the tracked
frame in the robot base frame, its twist ``[v; ω]`` [m/s, rad/s] and acceleration ``[a; α]`` [m/s², rad/s²],
both in the base frame at the frame origin (pinocchio ``LOCAL_WORLD_ALIGNED``), all computed analytically (no
finite differences). Each path rests for ``lead`` seconds, moves, then rests for ``tail`` seconds;
``at(t)`` clamps ``t`` into ``[0, duration]`` so the reference holds its end points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from taskctl.geometry import matrix_to_quat
from taskctl.model import RobotModel
from taskctl.reference import Reference, ReferenceSource

Z_AXIS = np.array([0.0, 0.0, 1.0])
Z_AXIS.setflags(write=False)


@dataclass(frozen=True)
class Timing:
    """A rest-to-rest quintic time law ``s(t)`` from 0 to 1 over ``duration`` seconds, after ``lead`` seconds.

    Zero velocity and acceleration at both ends, so the reference starts and stops without a velocity step.
    """

    duration: float
    lead: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be positive and finite, got {self.duration}")
        if not (np.isfinite(self.lead) and self.lead >= 0):
            raise ValueError(f"lead must be non-negative and finite, got {self.lead}")

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(s, ṡ, s̈)`` at time ``t`` [s] (``s`` dimensionless, ``ṡ`` [1/s], ``s̈`` [1/s²])."""
        tau = min(max((t - self.lead) / self.duration, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / self.duration
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / self.duration**2
        return s, ds, dds


def _check_time(t: float) -> float:
    t = float(t)
    if not np.isfinite(t):
        raise ValueError(f"reference time must be finite, got {t}")
    return t


class JointPathReference:
    """The pose of ``frame`` along a joint-space path through ``waypoints`` (forward kinematics).

    Each segment between consecutive waypoints follows a quintic rest-to-rest law over ``segment_duration``.
    The waypoints need not be within the joint limits: this is how a scenario asks for a pose that would need
    a joint beyond its limit. Twist ``J(q)·q̇`` and acceleration ``J(q)·q̈ + J̇(q, q̇)·q̇`` are exact.

    Args:
        model: robot model (only its kinematics are used; this source keeps its own cache).
        frame: tracked frame name.
        waypoints: at least two joint configurations [rad], in ``model.joint_names`` order.
        segment_duration: time per segment [s].
        lead, tail: rest before and after the motion [s].
    """

    def __init__(
        self,
        model: RobotModel,
        frame: str,
        waypoints: Sequence[np.ndarray],
        segment_duration: float,
        lead: float = 0.5,
        tail: float = 1.0,
    ) -> None:
        self._waypoints = [model.check_q(q) for q in waypoints]
        if len(self._waypoints) < 2:
            raise ValueError("a joint path needs at least two waypoints")
        self._kinematics = RobotModel(model.model, model.q_min, model.q_max, model.v_max, [frame], model.name)
        self.frame = frame
        self._timing = Timing(segment_duration)
        self._lead = float(lead)
        self.duration = self._lead + segment_duration * (len(self._waypoints) - 1) + float(tail)

    def joint_state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, q̇, q̈)`` of the path at time ``t`` [s] (rad, rad/s, rad/s²)."""
        t = min(max(_check_time(t) - self._lead, 0.0), self.duration - self._lead)
        segments = len(self._waypoints) - 1
        index = min(int(t // self._timing.duration), segments - 1)
        s, ds, dds = self._timing(t - index * self._timing.duration)
        start, delta = self._waypoints[index], self._waypoints[index + 1] - self._waypoints[index]
        return start + s * delta, ds * delta, dds * delta

    def at(self, t: float) -> Reference:
        """The reference at time ``t`` [s]."""
        q, qd, qdd = self.joint_state(t)
        kin = self._kinematics
        kin.update(q)
        J = kin.frame_jacobian(self.frame)
        accel = J @ qdd + kin.frame_jacobian_dot_qdot(self.frame, q, qd)
        return Reference(float(t), kin.frame_pose(self.frame), J @ qd, accel)


@dataclass(frozen=True)
class CurvePoint:
    """A point of a Cartesian curve and its derivatives with respect to the path parameter ``u``.

    Attributes:
        position, d_position, dd_position: ``p(u)``, ``p'(u)``, ``p''(u)`` (3,) [m], base frame.
        angle, d_angle, dd_angle: rotation ``θ(u)`` about the curve's fixed body axis, and its derivatives
            [rad].
    """

    position: np.ndarray
    d_position: np.ndarray
    dd_position: np.ndarray
    angle: float = 0.0
    d_angle: float = 0.0
    dd_angle: float = 0.0


@dataclass(frozen=True)
class Line:
    """A straight line from ``start`` by ``displacement`` (3,) [m], base frame, at fixed orientation."""

    start: np.ndarray
    displacement: np.ndarray

    def point(self, u: float) -> CurvePoint:
        """The point at ``u`` in [0, 1]."""
        zero = np.zeros(3)
        return CurvePoint(self.start + u * self.displacement, self.displacement, zero)


@dataclass(frozen=True)
class FigureEight:
    """A lemniscate of Gerono ``c + a·sin φ·e₁ + (b/2)·sin 2φ·e₂``, ``φ = 2π·loops·u``, with an orientation
    swing ``θ = tilt·sin φ`` [rad] about the curve's body axis.

    Attributes:
        center: centre and start point (3,) [m], base frame.
        e1, e2: orthonormal in-plane directions (3,), base frame.
        half_width: ``a`` [m]; height: ``b`` [m] (the figure spans ±b/2 along e₂).
        loops: number of figure-eights.
        tilt: amplitude of the orientation swing [rad].
    """

    center: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    half_width: float
    height: float
    loops: int = 2
    tilt: float = 0.0

    def point(self, u: float) -> CurvePoint:
        """The point at ``u`` in [0, 1]."""
        k = 2.0 * np.pi * self.loops
        phi = k * u
        a, b = self.half_width, 0.5 * self.height
        sin1, cos1, sin2, cos2 = np.sin(phi), np.cos(phi), np.sin(2 * phi), np.cos(2 * phi)
        p = self.center + a * sin1 * self.e1 + b * sin2 * self.e2
        dp = k * (a * cos1 * self.e1 + 2.0 * b * cos2 * self.e2)
        ddp = -(k**2) * (a * sin1 * self.e1 + 4.0 * b * sin2 * self.e2)
        return CurvePoint(p, dp, ddp, self.tilt * sin1, self.tilt * k * cos1, -self.tilt * k**2 * sin1)


class CurveReference:
    """A Cartesian curve followed with a quintic rest-to-rest law, orientation ``R(u) = R₀·exp(θ(u)·axis)``.

    Args:
        curve: a ``Line`` or ``FigureEight`` (anything with ``point(u) -> CurvePoint``).
        rotation: ``R₀``, the orientation at ``θ = 0`` (3×3), base frame.
        axis: unit rotation axis of the swing, in the frame's own (body) coordinates.
        move_duration: time to traverse the curve [s].
        lead, tail: rest before and after the motion [s].
    """

    def __init__(
        self,
        curve: Line | FigureEight,
        rotation: np.ndarray,
        move_duration: float,
        axis: np.ndarray = Z_AXIS,
        lead: float = 0.5,
        tail: float = 1.0,
    ) -> None:
        axis = np.asarray(axis, dtype=float)
        if axis.shape != (3,) or not np.isclose(np.linalg.norm(axis), 1.0):
            raise ValueError(f"axis must be a unit 3-vector, got {axis}")
        self.curve = curve
        self._rotation = np.asarray(rotation, dtype=float)
        self._axis = axis
        self._world_axis = self._rotation @ axis
        self._timing = Timing(move_duration, float(lead))
        self.duration = float(lead) + move_duration + float(tail)

    def at(self, t: float) -> Reference:
        """The reference at time ``t`` [s]."""
        s, ds, dds = self._timing(min(max(_check_time(t), 0.0), self.duration))
        pt = self.curve.point(s)
        v = pt.d_position * ds
        a = pt.dd_position * ds**2 + pt.d_position * dds
        omega = self._world_axis * (pt.d_angle * ds)
        alpha = self._world_axis * (pt.dd_angle * ds**2 + pt.d_angle * dds)
        pose = pin.SE3(self._rotation @ pin.exp3(self._axis * pt.angle), pt.position)
        return Reference(float(t), pose, np.concatenate([v, omega]), np.concatenate([a, alpha]))


class SampledReference:
    """References recorded on a fixed time grid and replayed with a zero-order hold, as a stream arriving
    at the control rate would be: ``at(t)`` is the last sample at or before ``t`` [s].

    Args:
        references: the samples, at ``t = k·period`` (their own ``t`` fields are ignored).
        period: the grid step [s].
    """

    def __init__(self, references: Sequence[Reference], period: float) -> None:
        if not references:
            raise ValueError("a sampled reference needs at least one sample")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, got {period}")
        self._references = list(references)
        self.period = float(period)
        self.duration = self.period * (len(self._references) - 1)

    @classmethod
    def record(
        cls, source: ReferenceSource, start: float, duration: float, period: float
    ) -> SampledReference:
        """Sample ``source`` at ``start + j·period`` for ``duration`` seconds [s]; a gap (None) holds the
        previous sample, a gap at the start shortens the recording; ``ValueError`` when the source has
        nothing at all in the window."""
        samples: list[Reference] = []
        last: Reference | None = None
        for j in range(int(round(duration / period)) + 1):
            last = source.at(start + j * period) or last
            if last is not None:
                samples.append(last)
        if not samples:
            raise ValueError(f"the source has no reference between {start} s and {start + duration} s")
        return cls(samples, period)

    def at(self, t: float) -> Reference:
        """The sample held at time ``t`` [s] (clamped into ``[0, duration]``)."""
        k = min(max(int(np.floor(_check_time(t) / self.period + 1e-9)), 0), len(self._references) - 1)
        r = self._references[k]
        return Reference(float(t), r.pose, r.twist, r.accel)


def write_trajectory_csv(
    path: Path, model: RobotModel, frame: str, times: np.ndarray, configurations: np.ndarray
) -> Path:
    """Write the poses of ``frame`` at ``configurations`` (N, nq) [rad] (forward kinematics, base frame) at
    ``times`` (N,) [s] as a trajectory CSV ``t,x,y,z,qw,qx,qy,qz`` (``taskctl.teleop.sources.Trajectory``);
    returns ``path``."""
    kinematics = RobotModel(model.model, model.q_min, model.q_max, model.v_max, [frame], model.name)
    rows = []
    for t, q in zip(times, configurations, strict=True):
        kinematics.update(q)
        pose = kinematics.frame_pose(frame)
        rows.append([t, *pose.translation, *matrix_to_quat(pose.rotation)])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, rows, delimiter=",", header="t,x,y,z,qw,qx,qy,qz", comments="", fmt="%.17g")
    return path
