"""Frame tasks beyond a frame's own pose: a frame relative to another, an axis pointing along a direction or
at a point, and the centre of mass. All first-order CLIK: rows ``A·qdot = v_ref + K·e`` with the error ``e``
of the task's own rows and a gain ``K`` [1/s].

Frames: vectors in the base (world) frame unless said otherwise; twists ``[linear; angular]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from taskctl.geometry import pose_error
from taskctl.model import RobotModel
from taskctl.task import Rows, State, Task
from tasks.tracking import _checked_pose, _gain_vector, _six_vector


def _skew(v: np.ndarray) -> np.ndarray:
    """``[v]×`` (3×3): ``[v]× w = v × w``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _unit(v: Sequence[float], label: str) -> np.ndarray:
    v = np.array(v, dtype=float)
    norm = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if not (np.isfinite(norm) and norm > 1e-9):
        raise ValueError(f"{label} must be a finite non-zero 3-vector, got {v!r}")
    return v / norm


def _check_frames(task: Task, model: RobotModel, *frames: str) -> None:
    """``ValueError`` naming ``task`` when a frame is not a frame of ``model``."""
    for frame in frames:
        try:
            model.frame_id(frame)
        except KeyError as exc:
            raise ValueError(f"{task.name}: {exc.args[0]}") from None


def _positive_gain(gain: float) -> float:
    if not (np.isfinite(gain) and gain >= 0):
        raise ValueError(f"gain must be finite and non-negative, got {gain!r}")
    return float(gain)


@dataclass(eq=False)
class RelativeFramePose(Task):
    """The pose of ``frame`` in the frame of ``root`` (e.g. one gripper with respect to the other, or a tool
    with respect to a camera on the robot): ``J_rel·qdot = v_ref + K·e``.

    The error is ``e = [p_ref − p; log(R_ref·Rᵀ)]`` of the relative pose ``T = T_rootᵀ·T_frame``, in root
    coordinates [m; rad]; the relative twist (``frame``'s motion seen from ``root``, at ``frame``'s origin, in
    root coordinates) is ``J_rel·qdot`` with
    ``J_rel = diag(R_rootᵀ, R_rootᵀ)·[J_f,lin − J_r,lin + [p_f − p_r]×·J_r,ang; J_f,ang − J_r,ang]``.

    Attributes:
        frame, root: frame names of the robot model.
        gain: feedback gain K [1/s], a scalar or six values.
    """

    frame: str
    root: str
    gain: float | Sequence[float] = 10.0
    target: pin.SE3 | None = field(default=None, init=False, repr=False)
    twist: np.ndarray = field(default_factory=lambda: np.zeros(6), init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.name:
            self.name = f"{type(self).__name__}[{self.frame}|{self.root}]"
        self._gain = _gain_vector(self.gain, "gain")

    def check(self, model: RobotModel) -> None:
        """``ValueError`` naming the task when ``frame`` or ``root`` is not a frame of ``model``."""
        _check_frames(self, model, self.frame, self.root)

    def set_target(self, pose: pin.SE3, twist: np.ndarray | None = None) -> None:
        """Target pose of ``frame`` in ``root``'s frame and, optionally, its relative twist (root axes)."""
        self.target = _checked_pose(pose)
        self.twist = _six_vector(twist, "twist")

    def set_target_from_model(self, model: RobotModel) -> None:
        """Hold the current relative pose (at the model's last update)."""
        self.set_target(self.relative_pose(model))

    def relative_pose(self, model: RobotModel) -> pin.SE3:
        """``T_rootᵀ·T_frame`` at the model's last update."""
        return model.frame_pose(self.root).actInv(model.frame_pose(self.frame))

    def jacobian(self, model: RobotModel) -> np.ndarray:
        """``J_rel`` (6×n): the relative twist in root coordinates [m/s; rad/s per rad/s]."""
        root, frame = model.frame_pose(self.root), model.frame_pose(self.frame)
        J_r, J_f = model.frame_jacobian(self.root), model.frame_jacobian(self.frame)
        J = J_f - J_r
        J[:3] += _skew(frame.translation - root.translation) @ J_r[3:]
        Rt = root.rotation.T
        J[:3], J[3:] = Rt @ J[:3], Rt @ J[3:]
        return J

    def error(self, model: RobotModel) -> np.ndarray:
        """``[p_ref − p; log(R_ref·Rᵀ)]`` of the relative pose, root coordinates [m; rad]."""
        if self.target is None:
            raise RuntimeError(f"{self.name}: no target set (call set_target or set_target_from_model)")
        return pose_error(self.target, self.relative_pose(model))

    def rows(self, state: State) -> Rows:
        """Equality rows: the desired relative twist [m/s; rad/s] (root coordinates)."""
        error = self.error(state.model)
        J = self.jacobian(state.model)
        return Rows.equality(J, self.twist + self._gain * error, error=error, jacobian=J)


def _tangent_basis(a: np.ndarray) -> np.ndarray:
    """2×3: two orthonormal rows perpendicular to the unit vector ``a``."""
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(a, u)])


@dataclass(eq=False)
class AxisAlignment(Task):
    """Point a frame's ``axis`` (unit, frame coordinates) along a target direction ``d`` (unit, base frame),
    leaving the roll about the axis free: 2 rows.

    With ``a = R·axis`` and ``B`` two unit vectors perpendicular to ``a``, the error is ``e = B·(d − a)`` [-]
    (the misalignment's components across the axis; 0 when aligned; it converges from any angle below π)
    and the rows ask ``B·(ȧ − ḋ) = K·e``, with ``ȧ = −[a]×·J_ang·qdot`` (a fixed direction: ``ḋ = 0``).

    Attributes:
        frame: frame name of the robot model.
        axis: the frame's axis to align, in its own coordinates (normalised).
        gain: K [1/s].
    """

    frame: str
    axis: Sequence[float] = (0.0, 0.0, 1.0)
    gain: float = 10.0
    direction: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.name:
            self.name = f"{type(self).__name__}[{self.frame}]"
        self._axis = _unit(self.axis, "axis")
        self._gain = _positive_gain(self.gain)

    def check(self, model: RobotModel) -> None:
        """``ValueError`` naming the task when its frame is not a frame of ``model``."""
        _check_frames(self, model, self.frame)

    def set_target(self, direction: Sequence[float]) -> None:
        """The direction [-] (base frame, normalised) the axis should point along."""
        self.direction = _unit(direction, "direction")

    def world_axis(self, model: RobotModel) -> np.ndarray:
        """``a = R·axis`` at the model's last update (base frame)."""
        return model.frame_pose(self.frame).rotation @ self._axis

    def error(self, model: RobotModel) -> np.ndarray:
        """``B·(d − a)`` (2,) at the model's last update."""
        a = self.world_axis(model)
        return _tangent_basis(a) @ (self._target(model) - a)

    def rows(self, state: State) -> Rows:
        """Equality rows (2): the rate of ``a`` across itself, relative to the target's."""
        model = state.model
        a = self.world_axis(model)
        B = _tangent_basis(a)
        A = B @ (self._axis_rate(model, a) - self._target_rate(model))
        error = B @ (self._target(model) - a)
        return Rows.equality(A, self._gain * error, error=error, jacobian=A)

    def _axis_rate(self, model: RobotModel, a: np.ndarray) -> np.ndarray:
        """``∂a/∂q``·qdot as a 3×n matrix: ``−[a]×·J_ang``."""
        return -_skew(a) @ model.frame_jacobian(self.frame)[3:]

    def _target(self, model: RobotModel) -> np.ndarray:
        if self.direction is None:
            raise RuntimeError(f"{self.name}: no target set (call set_target)")
        return self.direction

    def _target_rate(self, model: RobotModel) -> np.ndarray | float:
        """``∂d/∂q`` (3×n); a fixed direction does not move."""
        return 0.0


@dataclass(eq=False)
class LookAt(AxisAlignment):
    """Point a frame's ``axis`` at a point of the base frame (a camera's optical axis at an object, a tool
    at a spot): :class:`AxisAlignment` toward ``d = (p_target − p)/‖p_target − p‖``, whose motion as the
    frame translates, ``ḋ = −(I − d·dᵀ)·J_lin·qdot / ‖p_target − p‖``, is part of the rows.

    Set the point with :meth:`set_target` [m]; the frame must stay away from it (``ValueError`` within
    1 mm).
    """

    point: np.ndarray | None = field(default=None, init=False, repr=False)

    def set_target(self, point: Sequence[float]) -> None:
        """The point [m] (base frame) the axis should point at."""
        point = np.array(point, dtype=float)
        if point.shape != (3,) or not np.isfinite(point).all():
            raise ValueError(f"point must be a finite 3-vector [m], got {point!r}")
        self.point = point

    def _offset(self, model: RobotModel) -> tuple[np.ndarray, float]:
        if self.point is None:
            raise RuntimeError(f"{self.name}: no target set (call set_target)")
        offset = self.point - model.frame_pose(self.frame).translation
        distance = float(np.linalg.norm(offset))
        if distance < 1e-3:
            raise ValueError(f"{self.name}: the frame is at the target point: no direction to look along")
        return offset, distance

    def _target(self, model: RobotModel) -> np.ndarray:
        offset, distance = self._offset(model)
        return offset / distance

    def _target_rate(self, model: RobotModel) -> np.ndarray:
        offset, distance = self._offset(model)
        d = offset / distance
        return -(np.eye(3) - np.outer(d, d)) @ model.frame_jacobian(self.frame)[:3] / distance


@dataclass(eq=False)
class CenterOfMass(Task):
    """Move the whole robot's centre of mass: ``J_com·qdot = v_ref + K·(c_ref − c)`` [m/s] (base frame).

    ``c`` is the centre of mass of the moving links, those of locked joints included (see
    :meth:`taskctl.RobotModel.center_of_mass`). Set the target
    with :meth:`set_target` [m] or :meth:`set_target_from_model`.

    Attributes:
        gain: K [1/s], a scalar or three values ``[x y z]``.
    """

    gain: float | Sequence[float] = 10.0
    target: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._gain = _gain_vector(self.gain, "gain", 3)
        self._velocity = np.zeros(3)

    def set_target(self, position: Sequence[float], velocity: Sequence[float] | None = None) -> None:
        """Target centre of mass [m] and, optionally, its velocity [m/s] (base frame)."""
        values = [np.array(v if v is not None else np.zeros(3), dtype=float) for v in (position, velocity)]
        for label, value in zip(("position", "velocity"), values, strict=True):
            if value.shape != (3,) or not np.isfinite(value).all():
                raise ValueError(f"{label} must be a finite 3-vector, got {value!r}")
        self.target, self._velocity = values

    def set_target_from_model(self, model: RobotModel) -> None:
        """Hold the centre of mass where it is (at the model's last update)."""
        self.set_target(model.center_of_mass())

    def error(self, model: RobotModel) -> np.ndarray:
        """``c_ref − c`` (3,) [m]."""
        if self.target is None:
            raise RuntimeError(f"{self.name}: no target set (call set_target or set_target_from_model)")
        return self.target - model.center_of_mass()

    def rows(self, state: State) -> Rows:
        """Equality rows (3): the desired centre-of-mass velocity [m/s]."""
        error = self.error(state.model)
        J = state.model.center_of_mass_jacobian().copy()
        return Rows.equality(J, self._velocity + self._gain * error, error=error, jacobian=J)
