"""Rethink Robotics Baxter: the MJCF model, its Pinocchio twin as a :class:`taskctl.RobotModel`, joint limits.

Frames: the base (world) frame is the URDF ``base``/``torso`` frame; the floor is 0.93 m below it. The end
effectors are the URDF ``left_gripper`` / ``right_gripper`` frames (a body and a site of that name in MuJoCo).
"""

from __future__ import annotations

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless machine: offscreen EGL, read when mujoco is imported

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots.baxter import collision, dh
from robots.baxter.limits import ARM_JOINTS, LIMIT_SETS, JointLimit, limit_set, limit_vectors
from robots.baxter.mujoco_map import JointMap
from taskctl.model import RobotModel

MJCF_PATH = Path(__file__).with_name("baxter.xml")
"""The Baxter MJCF (robot, actuators, floor, lights, camera): the source of truth of the model."""

ARMS: tuple[str, ...] = ("left", "right", "both")

NEUTRAL: dict[str, float] = {
    f"{side}_{joint}": value
    for side in ("left", "right")
    for joint, value in zip(ARM_JOINTS, (0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0), strict=True)
}
"""Baxter's untucked "neutral" pose by joint name [rad], both arms (mirror-symmetric: s0, e0, w0, w2 = 0)."""


def arm_sides(arm: str) -> tuple[str, ...]:
    """``("left",)``, ``("right",)`` or ``("left", "right")``; ``ValueError`` naming the choices otherwise."""
    if arm not in ARMS:
        raise ValueError(f"unknown arm {arm!r}; choose one of {list(ARMS)}")
    return ("left", "right") if arm == "both" else (arm,)


def joint_names(arm: str = "left") -> tuple[str, ...]:
    """Names of the actuated joints of ``arm``, left arm s0…w2 first."""
    return tuple(f"{side}_{joint}" for side in arm_sides(arm) for joint in ARM_JOINTS)


def neutral(arm: str = "left") -> np.ndarray:
    """The :data:`NEUTRAL` pose of ``arm`` in :func:`load` joint order [rad]."""
    return np.array([NEUTRAL[name] for name in joint_names(arm)])


@lru_cache(maxsize=1)
def _full_model() -> pin.Model:
    """Pinocchio model of both arms (14 joints) parsed from :data:`MJCF_PATH`.

    Sites are stripped before parsing: Pinocchio 4.1 misplaces sites of jointless bodies (fixed upstream in
    stack-of-tasks/pinocchio#2934), and each gripper site sits at the origin of the body of the same name,
    whose BODY frame Pinocchio places correctly. The root body (torso) sits at the world origin, so 4.1's
    neglect of a jointless root body's placement (stack-of-tasks/pinocchio#2782) does not matter here.
    """
    with _without_sites() as path:
        return pin.buildModelFromMJCF(path)


@contextmanager
def _without_sites() -> Iterator[str]:
    """The path of a temporary copy of :data:`MJCF_PATH` without its sites (see :func:`_full_model`)."""
    tree = ET.parse(MJCF_PATH)
    for parent in tree.iter():
        for site in parent.findall("site"):
            parent.remove(site)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / MJCF_PATH.name
        tree.write(path)
        yield str(path)


@lru_cache(maxsize=len(ARMS))
def _collision_model(arm: str) -> pin.GeometryModel:
    """The MJCF's collision geometry on :func:`_arm_model`, with the pairs of :func:`self_collision_pairs`
    of the moving arms (shared: callers copy it)."""
    with _without_sites() as path:
        return collision.geometry_model(_arm_model(arm), path, collision.self_collision_pairs(arm_sides(arm)))


@lru_cache(maxsize=len(ARMS))
def _arm_model(arm: str) -> pin.Model:
    """The joints of ``arm`` only; the others are locked at 0 (shared: callers copy it)."""
    full = _full_model()
    keep = set(joint_names(arm))
    locked = [full.getJointId(name) for name in full.names[1:] if name not in keep]
    return pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full


def load(arm: str = "left", limits: str = "urdf") -> RobotModel:
    """A fresh :class:`RobotModel` of Baxter's ``arm`` ("left", "right" or "both").

    The other joints are locked at 0. Joint order: left s0…w2, then right s0…w2. End effectors
    ``left_gripper`` and/or ``right_gripper``. ``limits`` names a set of :data:`LIMIT_SETS`
    ("urdf" or "sofar"). Its ``collision_model`` is the MJCF's geometry with the self-collision pairs of the
    moving arms (:func:`robots.baxter.collision.self_collision_pairs`).
    """
    sides = arm_sides(arm)
    model = pin.Model(_arm_model(arm))
    robot_joints = tuple(model.names[1:])
    if robot_joints != joint_names(arm):
        raise RuntimeError(f"{MJCF_PATH.name} joint order {robot_joints} is not {joint_names(arm)}")
    q_min, q_max, v_max = limit_vectors(limits, robot_joints)
    return RobotModel(
        model,
        q_min,
        q_max,
        v_max,
        end_effectors=tuple(f"{side}_gripper" for side in sides),
        name=f"baxter_{arm}_{limits}",
        collision_model=pin.GeometryModel(_collision_model(arm)),
    )


def mujoco_model(scene: bool = True) -> mujoco.MjModel:
    """A fresh MuJoCo model of the whole robot; ``scene=False`` leaves out the floor, lights and camera."""
    if scene:
        return mujoco.MjModel.from_xml_path(str(MJCF_PATH))
    spec = mujoco.MjSpec.from_file(str(MJCF_PATH))
    world = spec.worldbody
    for element in [*world.geoms, *world.lights, *world.cameras]:
        spec.delete(element)
    return spec.compile()


__all__ = [
    "ARMS",
    "ARM_JOINTS",
    "LIMIT_SETS",
    "MJCF_PATH",
    "NEUTRAL",
    "JointLimit",
    "JointMap",
    "arm_sides",
    "collision",
    "dh",
    "joint_names",
    "limit_set",
    "limit_vectors",
    "load",
    "mujoco_model",
    "neutral",
]
