"""MuJoCo models of any fixed-base arm for :class:`taskctl.teleop.sinks.MujocoSim`: from its MJCF or its URDF
(as ``mujoco.MjSpec``: ``.compile()`` gives the model).

MuJoCo's URDF import reads neither ``package://`` paths nor COLLADA meshes, so :func:`urdf_spec`
drops every mesh geometry (visual and collision) and keeps the URDF's links, joints and inertias: the
kinematics and the rigid-body dynamics are the file's, the robot has no collision geometry (it is drawn
with capsules between joint origins when rendered). Both builders then

- add a position servo (``kp``, critical damping; :data:`ARMATURE` where the joint has none) to each
  hinge/slide joint that no actuator drives (the controlled joints and the locked ones, which it holds),
- compensate gravity on every body (``gravcomp``), as a torque-controlled arm's controller does,
- add a site at each named end-effector body that is not already a site (``MujocoSim`` reads sites).

Joint and body names are the file's (URDF links are bodies of the same name).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

SERVO_KP = 4500.0
"""Stiffness of the added position servos [N·m/rad or N/m] (the Menagerie Panda's shoulder servos')."""

ARMATURE = 0.1
"""Rotor inertia given to a servoed joint that has none [kg·m²] (as the Menagerie arms have): it keeps the
stiff servo stable at MuJoCo's 2 ms step on light wrist links."""


def mjcf_spec(path: str | Path, end_effectors: Sequence[str] = (), kp: float = SERVO_KP) -> mujoco.MjSpec:
    """The MJCF's robot, with servos, gravity compensation and end-effector sites added where missing."""
    spec = mujoco.MjSpec.from_file(str(path))
    return _prepared(spec, end_effectors, kp)


def urdf_spec(path: str | Path, end_effectors: Sequence[str] = (), kp: float = SERVO_KP) -> mujoco.MjSpec:
    """The URDF's links, joints and inertias without meshes (see the module), as a MuJoCo model spec."""
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for kind in ("visual", "collision"):
            for element in link.findall(kind):
                geometry = element.find("geometry")
                if geometry is None or geometry.find("mesh") is not None:
                    link.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="false", balanceinertia="true")
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    _add_link_capsules(spec)
    return _prepared(spec, end_effectors, kp)


def _add_link_capsules(spec: mujoco.MjSpec) -> None:
    """A thin visual capsule from each body's origin to each child's (no contacts, no mass)."""
    for body in spec.bodies[1:]:
        for child in body.bodies:
            offset = np.asarray(child.pos, dtype=float)
            if np.linalg.norm(offset) > 1e-3:
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    fromto=np.r_[np.zeros(3), offset],
                    size=[0.03, 0, 0],
                    contype=0,
                    conaffinity=0,
                    density=0.0,
                    rgba=[0.7, 0.7, 0.75, 1.0],
                )


def _prepared(spec: mujoco.MjSpec, end_effectors: Sequence[str], kp: float) -> mujoco.MjSpec:
    driven = {actuator.target for actuator in spec.actuators}
    for joint in spec.joints:
        if (
            joint.type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
            and joint.name not in driven
        ):
            actuator = spec.add_actuator(name=f"{joint.name}_servo", target=joint.name)
            actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
            actuator.set_to_position(kp=kp, dampratio=1.0)
            if joint.armature == 0.0:
                joint.armature = ARMATURE
    for body in spec.bodies[1:]:
        body.gravcomp = 1.0
    sites = {site.name for site in spec.sites}
    for name in end_effectors:
        if name in sites:
            continue
        body = spec.body(name)
        if body is None:
            raise KeyError(f"no body or site named {name!r} in the MuJoCo model")
        body.add_site(name=name)
    return spec
