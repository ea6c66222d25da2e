"""Name-based access to a MuJoCo model's joints: read and write qpos/qvel/ctrl for a RobotModel's joints."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np


class JointMap:
    """Indices of named hinge/slide joints in a MuJoCo model and of the position actuators driving them.

    Args:
        mj_model: the MuJoCo model.
        joint_names: joints in the caller's order (e.g. ``RobotModel.joint_names``); each must be a 1-dof
            joint driven by exactly one actuator.

    Attributes:
        qpos_indices, dof_indices, actuator_indices: integer arrays in ``joint_names`` order.
        ctrl_lead: per joint, ``(kv + joint damping) / kp`` [s] of its position actuator: with
            ``ctrl = q + ctrl_lead·q̇`` the servo follows a steady ramp ``q(t)`` without velocity lag.
    """

    def __init__(self, mj_model: mujoco.MjModel, joint_names: Sequence[str]) -> None:
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        joint_ids = np.array([_joint_id(mj_model, name) for name in self.joint_names], dtype=int)
        one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        if not np.all(np.isin(mj_model.jnt_type[joint_ids], one_dof)):
            raise ValueError("JointMap supports hinge and slide joints only")
        self.qpos_indices = mj_model.jnt_qposadr[joint_ids].copy()
        self.dof_indices = mj_model.jnt_dofadr[joint_ids].copy()
        self.actuator_indices = np.array([_actuator_of(mj_model, j) for j in joint_ids], dtype=int)
        kp = mj_model.actuator_gainprm[self.actuator_indices, 0]
        kv = -mj_model.actuator_biasprm[self.actuator_indices, 2]
        self.ctrl_lead = (kv + mj_model.dof_damping[self.dof_indices]) / kp

    @property
    def n(self) -> int:
        """Number of mapped joints."""
        return len(self.joint_names)

    def qpos(self, data: mujoco.MjData) -> np.ndarray:
        """Joint positions [rad] in ``joint_names`` order (a copy)."""
        return data.qpos[self.qpos_indices].copy()

    def qvel(self, data: mujoco.MjData) -> np.ndarray:
        """Joint velocities [rad/s] in ``joint_names`` order (a copy)."""
        return data.qvel[self.dof_indices].copy()

    def set_qpos(self, data: mujoco.MjData, q: np.ndarray) -> None:
        """Write joint positions [rad] (e.g. to reset a simulation; call ``mj_forward`` afterwards)."""
        data.qpos[self.qpos_indices] = self._checked(q, "q")

    def set_ctrl(
        self, data: mujoco.MjData, q: np.ndarray, qdot: np.ndarray | None = None, hold: float = 0.0
    ) -> None:
        """Command the position actuators to ``q`` [rad]; given ``qdot`` [rad/s], lead it to cancel servo lag.

        ``ctrl = q + (ctrl_lead − hold/2)·qdot``: a command for the end of a control period of ``hold``
        seconds, held over that period (zero-order hold), is on average ``hold/2`` early, so the lead shrinks
        by that much. MuJoCo clamps ``ctrl`` to each actuator's ``ctrlrange`` (the joint range).
        """
        target = self._checked(q, "q")
        if qdot is not None:
            if not (np.isfinite(hold) and hold >= 0.0):
                raise ValueError(f"hold must be a finite period >= 0 s, got {hold}")
            target = target + (self.ctrl_lead - 0.5 * hold) * self._checked(qdot, "qdot")
        data.ctrl[self.actuator_indices] = target

    def _checked(self, values: np.ndarray, label: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float)
        if arr.shape != (self.n,) or not math.isfinite(arr.sum()):  # (a NaN or ±inf entry: not)
            raise ValueError(f"{label} must be a finite ({self.n},) vector for joints {self.joint_names}")
        return arr

    def __repr__(self) -> str:
        return f"JointMap({list(self.joint_names)})"


def _joint_id(mj_model: mujoco.MjModel, name: str) -> int:
    joint_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if joint_id < 0:
        known = [mj_model.joint(j).name for j in range(mj_model.njnt)]
        raise KeyError(f"no joint {name!r} in the MuJoCo model; joints: {known}")
    return joint_id


def _actuator_of(mj_model: mujoco.MjModel, joint_id: int) -> int:
    """The one position servo (``kp·(ctrl − q) − kv·q̇``) driving ``joint_id``; ``ValueError`` otherwise."""
    name = mj_model.joint(joint_id).name
    on_joint = mj_model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT
    found = np.flatnonzero(on_joint & (mj_model.actuator_trnid[:, 0] == joint_id))
    if found.size != 1:
        raise ValueError(f"joint {name!r} has {found.size} actuators, expected 1")
    actuator = int(found[0])
    kp = mj_model.actuator_gainprm[actuator, 0]
    servo = (
        mj_model.actuator_gaintype[actuator] == mujoco.mjtGain.mjGAIN_FIXED
        and mj_model.actuator_biastype[actuator] == mujoco.mjtBias.mjBIAS_AFFINE
        and kp > 0
        and mj_model.actuator_biasprm[actuator, 1] == -kp
    )
    if not servo:
        raise ValueError(f"the actuator of joint {name!r} is not a position servo")
    return actuator
