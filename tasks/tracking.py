"""Tracking: closed-loop inverse kinematics of a frame's pose (first and second order).

Frames: the target pose is the frame's pose in the robot base frame; twists and accelerations are
``[linear; angular]`` in the base frame at the frame's origin (pinocchio ``LOCAL_WORLD_ALIGNED``), in m/s,
rad/s, m/s², rad/s². The pose error is ``e = [p_ref − p; log(R_ref·Rᵀ)]`` (see :mod:`taskctl.geometry`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numba import njit

from taskctl.geometry import point_jacobian_into, pose_error_into
from taskctl.model import RobotModel
from taskctl.reference import Reference
from taskctl.task import PoseTask, Rows, State
from tasks._arrays import ones

Mask = str | Sequence[bool] | None
_MASKS = {"position": (True,) * 3 + (False,) * 3, "orientation": (False,) * 3 + (True,) * 3}


def _mask_indices(mask: Mask) -> np.ndarray | None:
    """Row indices selected by a mask: "position", "orientation" or six booleans; None for all six rows."""
    if mask is None:
        return None
    if isinstance(mask, str):
        if mask not in _MASKS:
            raise ValueError(f"unknown mask {mask!r}; use 'position', 'orientation' or six booleans")
        mask = _MASKS[mask]
    flags = np.asarray(mask)
    if flags.shape != (6,) or flags.dtype != bool or not flags.any():
        raise ValueError(f"a mask must be six booleans with at least one True, got {mask!r}")
    return np.flatnonzero(flags)


def _gain_vector(gain: float | Sequence[float], label: str, n: int = 6) -> np.ndarray:
    """A gain given as a scalar or per coordinate, as a (n,) non-negative finite vector [1/s or 1/s²]."""
    values = np.broadcast_to(np.asarray(gain, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError(f"{label} must be finite and non-negative, got {gain!r}")
    return values


def _six_vector(value: np.ndarray | None, label: str) -> np.ndarray:
    if value is None:
        return np.zeros(6)
    arr = np.array(value, dtype=float)
    if arr.shape != (6,) or not np.isfinite(arr).all():
        raise ValueError(f"{label} must be a finite 6-vector [linear; angular], got {value!r}")
    return arr


#: How far ``R·Rᵀ`` of a target rotation may be from I (``numpy.allclose`` with atol 1e-6, rtol 1e-5).
_ORTHONORMAL_TOLERANCE = 1e-6 + 1e-5 * np.eye(3)


def _checked_pose(pose: pin.SE3) -> pin.SE3:
    if not isinstance(pose, pin.SE3):
        raise TypeError(f"a target pose must be a pinocchio.SE3, got {type(pose).__name__}")
    R, p = pose.rotation, pose.translation
    if not (np.isfinite(p).all() and np.isfinite(R).all()):
        raise ValueError("target pose must be finite")
    if not (np.abs(R.dot(R.T) - np.eye(3)) <= _ORTHONORMAL_TOLERANCE).all() or _determinant(R) <= 0:
        raise ValueError("target rotation is not a proper rotation matrix")
    return pin.SE3(pose)


def _determinant(R: np.ndarray) -> float:
    """Determinant of a 3×3 matrix (the triple product of its rows)."""
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


@dataclass(eq=False)
class FrameTarget(PoseTask):
    """Common part of frame-pose tracking tasks: the frame, the row mask and the target.

    Attributes:
        frame: name of the tracked frame in the robot model.
        mask: rows to track: None (6-D pose), "position", "orientation", or six booleans ``[x y z rx ry rz]``.
    """

    frame: str
    mask: Mask = None
    target: pin.SE3 | None = field(default=None, init=False, repr=False)
    twist: np.ndarray = field(default_factory=lambda: np.zeros(6), init=False, repr=False)
    accel: np.ndarray = field(default_factory=lambda: np.zeros(6), init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.name:
            self.name = f"{type(self).__name__}[{self.frame}]"
        self._rows = _mask_indices(self.mask)
        self._target_views: tuple[pin.SE3 | None, ...] = (None,)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_target_views"] = (None,)  # (views on the target: made again for a copy's own target)
        return state

    @property
    def full_pose(self) -> bool:
        """True without a mask (all six rows)."""
        return self._rows is None

    def check(self, model: RobotModel) -> None:
        """``ValueError`` naming the task when its frame is not a frame of ``model``."""
        try:
            model.frame_id(self.frame)
        except KeyError as exc:
            raise ValueError(f"{self.name}: {exc.args[0]}") from None

    def set_target(
        self, pose: pin.SE3 | Reference, twist: np.ndarray | None = None, accel: np.ndarray | None = None
    ) -> None:
        """Set the target pose (base frame) and, optionally, its twist and acceleration (zero if omitted).

        A :class:`~taskctl.reference.Reference` may be given instead; its twist and accel are used.

        Raises:
            TypeError, ValueError: for a pose that is not a finite rotation + translation, or twist/accel that
                are not finite 6-vectors.
        """
        if isinstance(pose, Reference):
            pose, twist, accel = pose.pose, pose.twist, pose.accel
        self.target = _checked_pose(pose)
        self._view_target()
        self.twist = _six_vector(twist, "twist")
        self.accel = _six_vector(accel, "accel")

    def set_target_from_model(self, model: RobotModel) -> None:
        """Hold the frame where it is: target = its current pose (at the model's last update), at rest."""
        self.set_target(model.frame_pose(self.frame))

    def mean_twist(self, dt: float) -> np.ndarray:
        """The target twist averaged over the coming period ``dt`` [s], ``v_ref + a_ref·dt/2`` (6,) [m/s;
        rad/s]: the twist which, held over the period (the controller's ``euler`` rule), moves the frame as
        the reference moves, to second order in ``dt``."""
        return self.twist + (0.5 * dt) * self.accel

    def pose_error(self, model: RobotModel) -> np.ndarray:
        """Full (6,) pose error ``[p_ref − p; ρ]`` of the frame at the model's last update [m; rad]."""
        error = np.empty(6)
        self._error_into(model, error)
        return error

    def error(self, model: RobotModel) -> np.ndarray:
        """The pose error of the task's own rows (the mask's; all six without one) [m; rad]."""
        error = self.pose_error(model)
        return error if self._rows is None else error[self._rows]

    def _error_into(self, model: RobotModel, out: np.ndarray) -> None:
        """:meth:`error` into ``out`` (6,)."""
        pose_error_into(*self._poses(model), out)

    def _poses(self, model: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(R_ref, p_ref, R, p)``: the target's and the frame's rotation (3×3) and translation (3,) [m]."""
        return *self._target_placement(), *model.frame_placement(self.frame)

    def _target_placement(self) -> tuple[np.ndarray, np.ndarray]:
        """The target's rotation (3×3) and translation (3,) [m] (views); ``RuntimeError`` without a target."""
        target = self.target
        if target is None:
            raise RuntimeError(f"{self.name}: no target set (call set_target or set_target_from_model)")
        if self._target_views[0] is not target:  # (a target assigned, not set: see set_target)
            self._view_target()
        return self._target_views[1], self._target_views[2]

    def _view_target(self) -> None:
        """Views on the target's rotation and translation, kept beside it (made when a target is set, so
        that a solve reads them without conversion; see ``RobotModel.frame_placement``)."""
        target = self.target
        self._target_views = (target, target.rotation, target.translation)

    def _masked_rows(self, J: np.ndarray, desired: np.ndarray, error: np.ndarray) -> Rows:
        """Equality rows ``J·qdot = desired`` restricted to the mask, with error and feed-forward metadata."""
        rows, twist = self._rows, self.twist
        if rows is not None:
            J, desired, error, twist = J[rows], desired[rows], error[rows], twist[rows]
        return Rows(J, desired, desired, ones(desired.shape[0]), desired, error, J, twist)


@dataclass(eq=False)
class FramePose(FrameTarget):
    """First-order CLIK: ``J·qdot = v̄_ref + K·e`` (base-frame twist of the frame), with ``v̄_ref = v_ref +
    a_ref·dt/2`` the target twist averaged over the period the command is held (:meth:`mean_twist`; without
    the half-period term a reference accelerating at a lags by ``a·dt/(2K)``).

    Attributes:
        gain: feedback gain K [1/s], a scalar or six values ``[x y z rx ry rz]``.
    """

    gain: float | Sequence[float] = 10.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._gain = _gain_vector(self.gain, "gain")
        self._fast: tuple = (None,)
        """``(out, model, J, columns, R, p)`` of the last full-pose fast path: its rows, the model and the
        model's views it reads (the support columns copied: a compiled call types a read-only array the slow
        way)."""

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state["_fast"] = (None,)  # (views on the model's data: made again for a copy's own model)
        return state

    def rows(self, state: State) -> Rows:
        """Equality rows: desired frame twist [m/s; rad/s]."""
        error = self.pose_error(state.model)
        J = state.model.frame_jacobian(self.frame)
        return self._masked_rows(J, self._desired(error, state.dt), error)

    def write_rows(self, state: State, out: Rows) -> bool:
        """Fast path (see :meth:`Task.write_rows`): the masked Jacobian and desired twist into ``out``."""
        model = state.model
        if self._rows is not None:
            if not _fits(out, model):
                return False
            np.take(model.frame_jacobian(self.frame), self._rows, axis=0, out=out.A)
            np.take(self._desired(self.pose_error(model), state.dt), self._rows, out=out.lower)
            return True
        fast = self._fast
        if fast[0] is not out or fast[1] is not model:  # (checked once per rows and model)
            if not _fits(out, model):
                return False
            J, columns = model.joint_jacobians, model.frame_columns(self.frame).copy()
            fast = self._fast = (out, model, J, columns, *model.frame_placement(self.frame))
        _, _, J, columns, R, p = fast
        _clik_rows(
            J, columns, *self._target_placement(), R, p, self.twist, self.accel, 0.5 * state.dt, self._gain,
            out.A, out.lower,
        )  # fmt: skip
        return True

    def _desired(self, error: np.ndarray, dt: float) -> np.ndarray:
        """``v_ref + a_ref·dt/2 + K·e`` (6,) [m/s; rad/s]."""
        desired = np.empty(6)
        _clik(self.twist, self.accel, 0.5 * dt, self._gain, error, desired)
        return desired


@dataclass(eq=False)
class FramePosition(FramePose):
    """Position-only CLIK of a frame: ``J_lin·qdot = v_ref + K·(p_ref − p)`` (3 rows, base frame) [m/s].

    The target is still set as a pose (its rotation is ignored); :meth:`error` is ``p_ref − p`` (3,) [m].
    """

    mask: Mask = field(default="position", init=False)


@dataclass(eq=False)
class FrameOrientation(FramePose):
    """Orientation-only CLIK of a frame: ``J_ang·qdot = ω_ref + K·log(R_ref·Rᵀ)`` (3 rows, base frame)
    [rad/s]. The target is set as a pose (its translation is ignored); :meth:`error` is the rotation vector
    (3,) [rad]."""

    mask: Mask = field(default="orientation", init=False)


@njit(cache=True)
def _clik_rows(
    J_world: np.ndarray,
    columns: np.ndarray,
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R_cur: np.ndarray,
    p_cur: np.ndarray,
    twist: np.ndarray,
    accel: np.ndarray,
    half_dt: float,
    gain: np.ndarray,
    A: np.ndarray,
    desired: np.ndarray,
) -> None:
    """:class:`FramePose`'s full rows in one pass: ``A`` = the frame's Jacobian (from the joints' ``J_world``
    and its ``columns``, see :func:`~taskctl.geometry.point_jacobian_into`) and ``desired`` = the CLIK rate
    of the pose error between ``(R_ref, p_ref)`` and ``(R_cur, p_cur)`` (see :func:`_clik`)."""
    point_jacobian_into(J_world, columns, p_cur, A)
    pose_error_into(R_ref, p_ref, R_cur, p_cur, desired)
    _clik(twist, accel, half_dt, gain, desired, desired)


def _fits(out: Rows, model: RobotModel) -> bool:
    """True when ``out``'s Jacobian block takes the model's joints and is writable (not the identity a
    6-joint Jacobian may have been laid out as)."""
    return out.A.shape[1] == model.nq and out.A.flags.writeable


@njit(cache=True)
def _clik(
    twist: np.ndarray, accel: np.ndarray, half_dt: float, gain: np.ndarray, error: np.ndarray, out: np.ndarray
) -> None:
    """The first-order CLIK rate ``out = v_ref + a_ref·dt/2 + K·e`` (6,) [m/s; rad/s] (``out`` may be
    ``error``)."""
    for i in range(6):
        out[i] = twist[i] + half_dt * accel[i] + gain[i] * error[i]


@dataclass(eq=False)
class FramePoseSecondOrder(FrameTarget):
    """Second-order CLIK (the 2020 "IK2" law), discretised on the velocity level.

    The law ``J·q̈ = a_ref − J̇q̇ + Kv·(v_ref − J·q̇) + Kp·e`` is integrated over one period from the previous
    command ``q̇_prev``: the rows ask for
    ``J·qdot = J·q̇_prev + dt·(a_ref − J̇q̇_prev + Kv·(v_ref − a_ref·dt/2 − J·q̇_prev) + Kp·e)``,
    with ``J̇q̇_prev`` the frame's bias acceleration at ``(q, q̇_prev)`` (base frame). Commands are held over
    their period (the controller's ``euler`` rule), so ``J·q̇_prev`` is the frame's mean twist over the last
    period, the twist of its middle: the velocity error compares it with the reference's twist there,
    ``v_ref − a_ref·dt/2`` (comparing with ``v_ref`` instead lags a reference accelerating at a by
    ``Kv·a·dt/(2·Kp)``).

    Attributes:
        kp: position-error gain Kp [1/s²], a scalar or six values.
        kv: velocity-error gain Kv [1/s], a scalar or six values.
    """

    kp: float | Sequence[float] = 100.0
    kv: float | Sequence[float] = 20.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._kp = _gain_vector(self.kp, "kp")
        self._kv = _gain_vector(self.kv, "kv")

    def rows(self, state: State) -> Rows:
        """Equality rows: desired frame twist at the end of this period [m/s; rad/s]."""
        model = state.model
        error = self.pose_error(model)
        J = model.frame_jacobian(self.frame)
        twist_prev = J @ state.qdot_prev
        bias = model.frame_jacobian_dot_qdot(self.frame, state.q, state.qdot_prev)
        lagged = self.twist - (0.5 * state.dt) * self.accel  # the reference's twist half a period ago
        accel = self.accel - bias + self._kv * (lagged - twist_prev) + self._kp * error
        return self._masked_rows(J, twist_prev + state.dt * accel, error)
