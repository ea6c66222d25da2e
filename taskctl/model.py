"""Kinematic robot model: a thin, cached wrapper over a Pinocchio model.

Frames and conventions:
- Poses are ``pinocchio.SE3`` of a frame in the model's base (world) frame.
- Jacobians are 6×n, rows ``[linear; angular]``, ``LOCAL_WORLD_ALIGNED`` (expressed in the base frame, at the
  frame's origin), columns in ``joint_names`` order.
- Joint positions in rad, velocities in rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from taskctl.loaders import LimitOverride, LoadedArm, load_mjcf, load_urdf

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_FLOAT = np.dtype(float)


class RobotModel:
    """Forward kinematics and Jacobians of a fixed-base arm of 1-dof joints, cached per configuration.

    Build one from a file with :meth:`from_urdf` or :meth:`from_mjcf`.

    Args:
        model: Pinocchio model whose configuration vector is exactly ``joint_names`` (nq == nv == n).
        q_min: lower joint position limits [rad], in joint order (kept as a read-only copy).
        q_max: upper joint position limits [rad], likewise.
        v_max: joint speed limits [rad/s] (positive), in joint order (a read-only copy).
        end_effectors: names of the end-effector frames of this model.
        name: a label for reports.
        collision_model: the robot's collision geometry (a ``pinocchio.GeometryModel`` built for ``model``,
            its ``collisionPairs`` the pairs worth checking), or None; read by collision-avoidance tasks.
    """

    def __init__(
        self,
        model: pin.Model,
        q_min: Sequence[float],
        q_max: Sequence[float],
        v_max: Sequence[float],
        end_effectors: Sequence[str],
        name: str = "robot",
        collision_model: pin.GeometryModel | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise ValueError(f"only revolute/prismatic joints are supported (nq={model.nq}, nv={model.nv})")
        self.model = model
        self.data = model.createData()
        self.name = name
        self.nq: int = model.nq
        """Number of joints (configuration and velocity dimension)."""
        self.joint_names: tuple[str, ...] = tuple(
            model.names[j] for j in range(1, model.njoints) if model.joints[j].nq > 0
        )
        n = model.nq
        self.q_min = _vector(q_min, n, "q_min")
        self.q_max = _vector(q_max, n, "q_max")
        self.v_max = _vector(v_max, n, "v_max")
        if np.any(self.q_min >= self.q_max):
            raise ValueError("q_min must be below q_max for every joint")
        if np.any(self.v_max <= 0):
            raise ValueError("v_max must be positive for every joint")
        self._frame_ids: dict[str, int] = {}
        self.end_effectors: tuple[str, ...] = tuple(end_effectors)
        self.collision_model = collision_model
        if collision_model is not None:
            _check_geometry(model, collision_model)
        for frame in self.end_effectors:
            self.frame_id(frame)
        self._shape = (n,)
        self._q_bytes: bytes | None = None  # the bytes of the last validated q (the update cache's key)
        self._columns: dict[str, np.ndarray] = {}
        self._views_on_data()
        self._data_dot = model.createData()
        self._data_com = model.createData()
        self._com_q_bytes: bytes | None = None

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        joints: Sequence[str] | None = None,
        end_effectors: Sequence[str] = (),
        *,
        locked: Mapping[str, float] | None = None,
        q_min: LimitOverride = None,
        q_max: LimitOverride = None,
        v_max: LimitOverride = None,
        name: str | None = None,
    ) -> RobotModel:
        """A fixed-base arm from a URDF file (its meshes are never read).

        Args:
            path: the URDF file.
            joints: the controlled joints, in kinematic-tree order (default: every revolute, prismatic and
                continuous joint); a continuous joint needs ``q_min``/``q_max`` from the user.
            end_effectors: frame (link) names checked to exist, e.g. ``("panda_hand_tcp",)``.
            locked: values [rad or m] at which other joints are locked (default 0 clipped into their limits).
            q_min: lower position limits overriding the file's, by joint name or one per joint [rad].
            q_max: upper position limits, likewise [rad].
            v_max: speed limits, likewise [rad/s].
            name: a label (default: the robot name in the file).

        Raises:
            ValueError: a joint left without a position or velocity limit (by the file and the user).
            KeyError: a joint name that is not a 1-dof joint of the file, or an unknown end-effector frame.
        """
        loaded = load_urdf(path, joints, locked, q_min, q_max, v_max)
        return cls._from_loaded(loaded, end_effectors, name)

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        joints: Sequence[str] | None = None,
        end_effectors: Sequence[str] = (),
        *,
        locked: Mapping[str, float] | None = None,
        q_min: LimitOverride = None,
        q_max: LimitOverride = None,
        v_max: LimitOverride = None,
        name: str | None = None,
    ) -> RobotModel:
        """A fixed-base arm from an MJCF file (compiled by MuJoCo, its tree rebuilt in Pinocchio).

        Bodies and sites are frames of the same name. Position limits are the joints' ``range``; MJCF has no
        velocity limits, so ``v_max`` is required. Other joints are held at ``locked[name]`` (default: their
        reference position); a free joint stays at its reference pose. Arguments as in :meth:`from_urdf`.
        """
        loaded = load_mjcf(path, joints, locked, q_min, q_max, v_max)
        return cls._from_loaded(loaded, end_effectors, name)

    @classmethod
    def _from_loaded(cls, loaded: LoadedArm, end_effectors: Sequence[str], name: str | None) -> RobotModel:
        label = name or loaded.model.name or "robot"
        return cls(loaded.model, loaded.q_min, loaded.q_max, loaded.v_max, end_effectors, name=label)

    @property
    def q(self) -> np.ndarray:
        """The configuration of the last ``update`` (a copy; NaN before the first) [rad]."""
        return np.full(self.nq, np.nan) if self._q_bytes is None else np.frombuffer(self._q_bytes).copy()

    def neutral(self) -> np.ndarray:
        """The zero configuration clipped into the limits [rad]."""
        return np.clip(np.zeros(self.nq), self.q_min, self.q_max)

    def frame_id(self, name: str) -> int:
        """Pinocchio id of a frame; ``KeyError`` naming the known frames if absent."""
        fid = self._frame_ids.get(name)
        if fid is None:
            if not self.model.existFrame(name):
                known = ", ".join(f.name for f in self.model.frames)
                raise KeyError(f"unknown frame {name!r}; frames of {self.name}: {known}")
            fid = self._frame_ids[name] = self.model.getFrameId(name)
        return fid

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """Validate a configuration: shape (n,), finite. Returns it as a float array."""
        return self._checked(np.asarray(q, dtype=float))

    def _checked(self, q: np.ndarray) -> np.ndarray:
        """``q`` (a float array) when it has shape (n,) and is finite, else ``ValueError``."""
        if q.shape != self._shape:
            raise ValueError(f"q must have shape ({self.nq},) for joints {self.joint_names}, got {q.shape}")
        if not math.isfinite(sum(q.tolist())) and not np.isfinite(q).all():  # (the sum first: it is faster)
            raise ValueError(f"q must be finite, got {q}")
        return q

    def update(self, q: np.ndarray) -> np.ndarray:
        """Compute forward kinematics and joint Jacobians at ``q`` [rad]; a no-op when q is unchanged.

        Returns:
            q as a validated float array (see :meth:`check_q`).
        """
        if type(q) is not np.ndarray or q.dtype is not _FLOAT:
            q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key == self._q_bytes and q.shape == self._shape:  # (equal bytes: equal values)
            return q
        pin.computeJointJacobians(self.model, self.data, self._checked(q))
        pin.updateFramePlacements(self.model, self.data)
        self._q_bytes = key
        return q

    def frame_pose(self, name: str) -> pin.SE3:
        """Pose of frame ``name`` in the base frame at the last ``update`` (a copy)."""
        return pin.SE3(self.data.oMf[self.frame_id(name)])

    def _views_on_data(self) -> None:
        """The views on ``data`` (they hold no reference to it: made again for a copy's own data)."""
        self._placements: dict[str, tuple[pin.SE3, np.ndarray, np.ndarray]] = {}
        self.joint_jacobians: np.ndarray = self.data.J.reshape(6, self.nq)
        """The joints' Jacobians (6×n) at the last update, WORLD frame (Pinocchio's ``data.J``, see
        :mod:`taskctl.geometry`): a read-only view that follows every update."""
        self.joint_jacobians.flags.writeable = False

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_placements"], state["joint_jacobians"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._views_on_data()

    def frame_placement(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3×3) and translation (3,) [m] of frame ``name`` in the base frame at the last ``update``:
        read-only views on the model's data (they follow every update; copy them to keep a pose)."""
        placement = self._placements.get(name)
        if placement is None:  # (the views hold no reference: the SE3 kept beside them keeps their memory)
            pose = self.data.oMf[self.frame_id(name)]
            placement = self._placements[name] = (pose, pose.rotation, pose.translation)
            for view in placement[1:]:
                view.flags.writeable = False
        return placement[1], placement[2]

    def frame_columns(self, name: str) -> np.ndarray:
        """The joints that move frame ``name``: n booleans (read-only), True in the Jacobian columns that may
        be nonzero."""
        columns = self._columns.get(name)
        if columns is None:
            columns = support_columns(self.model, self.model.frames[self.frame_id(name)].parentJoint)
            columns.flags.writeable = False
            self._columns[name] = columns
        return columns

    def frame_jacobian(self, name: str) -> np.ndarray:
        """6×n Jacobian of frame ``name``, ``[linear; angular]``, LOCAL_WORLD_ALIGNED, at the last update."""
        return pin.getFrameJacobian(self.model, self.data, self.frame_id(name), _LWA)

    def center_of_mass(self) -> np.ndarray:
        """Centre of mass of the moving links (those of locked joints included; the links fixed to the base
        excluded, as in Pinocchio) in the base frame at the last update (a copy) [m]."""
        self._update_com()
        return self._data_com.com[0].copy()

    def center_of_mass_jacobian(self) -> np.ndarray:
        """3×n Jacobian of the centre of mass (base frame) at the last update [m/rad]."""
        self._update_com()
        return self._data_com.Jcom

    def _update_com(self) -> None:
        if self._q_bytes is None:
            raise RuntimeError("call update(q) before asking for the centre of mass")
        if self._com_q_bytes != self._q_bytes:
            pin.jacobianCenterOfMass(self.model, self._data_com, np.frombuffer(self._q_bytes), False)
            self._com_q_bytes = self._q_bytes

    def frame_jacobian_dot_qdot(self, name: str, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``J̇(q, q̇)·q̇`` of frame ``name`` (6, ``[linear; angular]``, base frame) [m/s², rad/s²].

        This is the classical (spatial-to-Cartesian) bias acceleration of the frame origin at zero joint
        acceleration, as used by second-order closed-loop inverse kinematics.
        """
        q = self.check_q(q)
        qdot = np.asarray(qdot, dtype=float)
        if qdot.shape != (self.nq,) or not np.all(np.isfinite(qdot)):
            raise ValueError(f"qdot must be a finite ({self.nq},) vector")
        data = self._data_dot
        pin.forwardKinematics(self.model, data, q, qdot, np.zeros(self.nq))
        pin.updateFramePlacements(self.model, data)
        acc = pin.getFrameClassicalAcceleration(self.model, data, self.frame_id(name), _LWA)
        return np.concatenate([acc.linear, acc.angular])

    def __repr__(self) -> str:
        joints, frames = list(self.joint_names), list(self.end_effectors)
        return f"RobotModel({self.name!r}, joints={joints}, end_effectors={frames})"


def support_columns(model: pin.Model, joint: int) -> np.ndarray:
    """The velocity columns of the joints that move Pinocchio joint ``joint`` (its support): nv booleans."""
    columns = np.zeros(model.nv, dtype=np.bool_)
    for j in model.supports[joint].tolist()[1:]:
        start = model.joints[j].idx_v
        columns[start : start + model.joints[j].nv] = True
    return columns


def _vector(values: Sequence[float], n: int, label: str) -> np.ndarray:
    """A read-only float copy of ``values``; ``ValueError`` unless it is a finite vector of length n."""
    arr = np.array(values, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{label} must be a finite vector of length {n}, got {arr!r}")
    arr.flags.writeable = False
    return arr


def _check_geometry(model: pin.Model, geometry: pin.GeometryModel) -> None:
    """``ValueError`` unless every geometry object hangs on a joint and frame of ``model``."""
    for obj in geometry.geometryObjects:
        if obj.parentJoint >= model.njoints or obj.parentFrame >= model.nframes:
            raise ValueError(
                f"collision geometry {obj.name!r} is not attached to a joint and frame of the model"
            )
        if model.frames[obj.parentFrame].parentJoint != obj.parentJoint:
            raise ValueError(f"collision geometry {obj.name!r}: its frame does not move with its joint")
