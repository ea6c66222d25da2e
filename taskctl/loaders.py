"""Robot description files to Pinocchio models with joint limits: URDF and MJCF, fixed-base arms.

Used by :meth:`taskctl.model.RobotModel.from_urdf` and :meth:`~taskctl.model.RobotModel.from_mjcf`. The
controlled joints must be 1-dof (revolute, prismatic, or a continuous URDF joint given position limits);
every other joint is locked at a fixed value. Limits are in rad and rad/s (m and m/s for prismatic joints).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

LimitOverride = Mapping[str, float] | Sequence[float] | None
"""User limits: by joint name (any subset), or one value per controlled joint in model order."""


@dataclass(frozen=True)
class LoadedArm:
    """A reduced Pinocchio model of the controlled joints and their limits (model joint order)."""

    model: pin.Model
    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray


def load_urdf(
    path: str | Path,
    joints: Sequence[str] | None,
    locked: Mapping[str, float] | None,
    q_min: LimitOverride,
    q_max: LimitOverride,
    v_max: LimitOverride,
) -> LoadedArm:
    """Parse a URDF (meshes are never read) into the reduced model of ``joints`` and their limits.

    Continuous joints among ``joints`` become revolute joints with the user's position limits (a URDF
    gives them none). Limits come from each joint's ``<limit lower upper velocity>``; a zero velocity or a
    ``lower == upper`` range counts as absent.
    """
    tree = ET.parse(path)
    movable = {
        j.get("name"): j
        for j in tree.getroot().iter("joint")
        if j.get("type") in ("revolute", "prismatic", "continuous")
    }
    chosen = _chosen(list(movable), joints, "URDF")
    file_limits = {name: _urdf_limits(movable[name]) for name in chosen}
    for name in chosen:
        joint = movable[name]
        if joint.get("type") == "continuous":  # a revolute joint whose position limits come from the user
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", str(-math.pi))  # (placeholders for the parser: the limits used are the user's)
            limit.set("upper", str(math.pi))
    full = pin.buildModelFromXML(ET.tostring(tree.getroot(), encoding="unicode"))
    model = _reduce(full, chosen, locked or {})
    names = tuple(model.names[1:])
    return _with_limits(model, names, file_limits, q_min, q_max, v_max)


def _urdf_limits(joint: ET.Element) -> tuple[float, float, float]:
    """``(lower, upper, velocity)`` of a URDF joint, NaN where the file gives none."""
    limit = joint.find("limit")
    lower = upper = velocity = math.nan
    if limit is not None:
        lower, upper = float(limit.get("lower", "nan")), float(limit.get("upper", "nan"))
        velocity = float(limit.get("velocity", "nan"))
    if joint.get("type") == "continuous" or not lower < upper:
        lower = upper = math.nan
    if not velocity > 0:
        velocity = math.nan
    return lower, upper, velocity


def _reduce(full: pin.Model, chosen: Sequence[str], locked: Mapping[str, float]) -> pin.Model:
    """``full`` with every joint but ``chosen`` locked (at ``locked[name]``, else 0 clipped into its
    limits); a joint of more than one degree of freedom can only be locked at its neutral value."""
    _check_locked(locked, full.names[1:], chosen)
    reference = pin.neutral(full)
    lock_ids = []
    for jid in range(1, full.njoints):
        name = full.names[jid]
        if name in chosen:
            continue
        lock_ids.append(jid)
        joint, idx = full.joints[jid], full.joints[jid].idx_q
        if joint.nq == 1:
            low, high = full.lowerPositionLimit[idx], full.upperPositionLimit[idx]
            value = float(locked.get(name, min(max(0.0, low), high)))
            reference[idx] = value
        elif joint.nq == 2 and joint.nv == 1:  # continuous: (cos θ, sin θ)
            angle = float(locked.get(name, 0.0))
            reference[idx : idx + 2] = math.cos(angle), math.sin(angle)
        elif name in locked:
            raise ValueError(f"joint {name!r} has {joint.nq} coordinates: it can only be locked at neutral")
    model = pin.buildReducedModel(full, lock_ids, reference) if lock_ids else pin.Model(full)
    if model.nq != model.nv:
        raise ValueError(f"controlled joints must be 1-dof (nq={model.nq}, nv={model.nv})")
    return model


def load_mjcf(
    path: str | Path,
    joints: Sequence[str] | None,
    locked: Mapping[str, float] | None,
    q_min: LimitOverride,
    q_max: LimitOverride,
    v_max: LimitOverride,
) -> LoadedArm:
    """Compile an MJCF with MuJoCo and rebuild its kinematic tree of ``joints`` in Pinocchio.

    Bodies become ``BODY`` frames and sites ``OP_FRAME`` frames of the same name; every other joint is held
    at ``locked[name]`` (else its reference ``qpos0``). Position limits come from each joint's ``range``
    where it is limited; MJCF has no velocity limits, so ``v_max`` must be given.
    """
    import mujoco

    mj = mujoco.MjModel.from_xml_path(str(path))
    names = [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in range(mj.njnt)]
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    movable = [n for j, n in enumerate(names) if mj.jnt_type[j] in one_dof]
    chosen = _chosen(movable, joints, "MJCF")
    _check_locked(locked or {}, names, chosen)
    model = _pinocchio_tree(mj, names, chosen, locked or {})
    model.name = Path(path).stem
    order = tuple(model.names[1:])
    file_limits = {}
    for j, name in enumerate(names):
        if name in chosen:
            low, high = mj.jnt_range[j] if mj.jnt_limited[j] else (math.nan, math.nan)
            file_limits[name] = (float(low), float(high), math.nan)
    return _with_limits(model, order, file_limits, q_min, q_max, v_max)


def _pinocchio_tree(
    mj, names: Sequence[str], chosen: Sequence[str], locked: Mapping[str, float]
) -> pin.Model:  # noqa: ANN001 - mujoco.MjModel
    """Pinocchio model of a compiled MuJoCo model: one joint per chosen hinge/slide, others held fixed."""
    import mujoco

    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
    model = pin.Model()
    joint_of = [0] * mj.nbody  # the Pinocchio joint each body moves with
    in_joint = [pin.SE3.Identity()] * mj.nbody  # the body frame in that joint's frame
    frame_of = [0] * mj.nbody
    for b in range(1, mj.nbody):
        parent = mj.body_parentid[b]
        jid, M = joint_of[parent], in_joint[parent] * _se3(mj.body_quat[b], mj.body_pos[b])
        for j in range(mj.body_jntadr[b], mj.body_jntadr[b] + mj.body_jntnum[b]):
            name, kind = names[j], mj.jnt_type[j]
            if kind not in (hinge, slide):
                if name in chosen or mj.jnt_type[j] != int(mujoco.mjtJoint.mjJNT_FREE) or name in locked:
                    raise ValueError(
                        f"joint {name!r}: only hinge and slide joints can be controlled or locked"
                    )
                continue  # a free joint held at its reference pose: the body's own placement
            if mj.qpos0[mj.jnt_qposadr[j]] != 0.0:
                raise ValueError(f"joint {name!r}: a nonzero reference position (ref) is not supported")
            anchor, axis = pin.SE3(np.eye(3), mj.jnt_pos[j].copy()), mj.jnt_axis[j].copy()
            if name in chosen:
                joint = (
                    pin.JointModelRevoluteUnaligned(axis)
                    if kind == hinge
                    else pin.JointModelPrismaticUnaligned(axis)
                )
                jid = model.addJoint(jid, joint, M * anchor, name)
                M = anchor.inverse()
            else:
                value = float(locked.get(name, 0.0))
                motion = pin.exp6(
                    pin.Motion(
                        np.r_[np.zeros(3), axis * value]
                        if kind == hinge
                        else np.r_[axis * value, np.zeros(3)]
                    )
                )
                M = M * anchor * motion * anchor.inverse()
        inertia = pin.Inertia(
            float(mj.body_mass[b]),
            mj.body_ipos[b].copy(),
            _rotation(mj.body_iquat[b]) @ np.diag(mj.body_inertia[b]) @ _rotation(mj.body_iquat[b]).T,
        )
        model.appendBodyToJoint(jid, inertia, M)
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
        frame_of[b] = model.addFrame(pin.Frame(name, jid, frame_of[parent], M, pin.FrameType.BODY))
        joint_of[b], in_joint[b] = jid, M
    for s in range(mj.nsite):
        b = mj.site_bodyid[s]
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s) or f"site{s}"
        placement = in_joint[b] * _se3(mj.site_quat[s], mj.site_pos[s])
        model.addFrame(pin.Frame(name, joint_of[b], frame_of[b], placement, pin.FrameType.OP_FRAME))
    return model


def _rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a MuJoCo quaternion (w, x, y, z)."""
    w, x, y, z = quat
    return pin.Quaternion(float(w), float(x), float(y), float(z)).normalized().toRotationMatrix()


def _se3(quat: np.ndarray, pos: np.ndarray) -> pin.SE3:
    return pin.SE3(_rotation(quat), np.array(pos, dtype=float))


def _chosen(movable: Sequence[str], joints: Sequence[str] | None, kind: str) -> tuple[str, ...]:
    """The controlled joints (default: every movable joint), checked to be movable joints of the file."""
    if joints is None:
        return tuple(movable)
    joints = tuple(joints)
    missing = [name for name in joints if name not in movable]
    if missing:
        raise KeyError(
            f"joints {missing} are not 1-dof joints of the {kind} file; its joints: {list(movable)}"
        )
    if len(set(joints)) != len(joints) or not joints:
        raise ValueError(f"joints must be distinct and at least one, got {list(joints)}")
    return joints


def _check_locked(locked: Mapping[str, float], known: Sequence[str], chosen: Sequence[str]) -> None:
    unknown = set(locked) - set(known)
    if unknown:
        raise KeyError(f"locked joints not in the model: {sorted(unknown)}")
    both = set(locked) & set(chosen)
    if both:
        raise ValueError(f"joints {sorted(both)} are both controlled and locked")
    if not all(math.isfinite(float(value)) for value in locked.values()):
        raise ValueError(f"locked values must be finite, got {dict(locked)}")


def _with_limits(
    model: pin.Model,
    order: Sequence[str],
    file_limits: Mapping[str, tuple[float, float, float]],
    q_min: LimitOverride,
    q_max: LimitOverride,
    v_max: LimitOverride,
) -> LoadedArm:
    """The file's limits overridden by the user's; ``ValueError`` naming every joint left without one."""
    values = {}
    for index, (label, user) in enumerate((("q_min", q_min), ("q_max", q_max), ("v_max", v_max))):
        column = np.array([file_limits[name][index] for name in order])
        if isinstance(user, Mapping):
            unknown = set(user) - set(order)
            if unknown:
                raise KeyError(f"{label}: joints {sorted(unknown)} are not controlled joints {list(order)}")
            for name, value in user.items():
                column[order.index(name)] = float(value)
        elif user is not None:
            given = np.asarray(user, dtype=float)
            if given.shape != column.shape:
                raise ValueError(f"{label} must have one value per joint {list(order)}, got {given.shape}")
            column = given.copy()
        missing = [name for name, value in zip(order, column, strict=True) if not np.isfinite(value)]
        if missing:
            raise ValueError(
                f"the file gives no {label} for joints {missing}: pass {label}={{name: value}} for them"
            )
        values[label] = column
    return LoadedArm(model, values["q_min"], values["q_max"], values["v_max"])
