"""Baxter's collision geometry for Pinocchio/coal (the MJCF's geoms) and its self-collision pairs.

The geometry is Pinocchio's reading of the MJCF's primitive geoms (boxes, cylinders, a sphere), attached to
the bodies' frames: the same shapes MuJoCo collides in simulation. Pairs are named by body (link) name.
"""

from __future__ import annotations

from itertools import product

import pinocchio as pin

from robots.baxter.limits import ARM_JOINTS

BODY: tuple[str, ...] = ("torso", "head", "screen", "pedestal")
"""The bodies fixed to the base that carry geometry."""

_LINKS = (
    "upper_shoulder",
    "lower_shoulder",
    "upper_elbow",
    "lower_elbow",
    "upper_forearm",
    "lower_forearm",
    "wrist",
    "hand_link",
    "gripper_base_link",
)
_FINGERS = ("l_finger", "r_finger", "l_finger_tip", "r_finger_tip")
_UPPER_ARM = ("upper_shoulder", "lower_shoulder", "upper_elbow")
_HAND_FROM = 6  # the links from the wrist on are the hand
_ADJACENT = {("upper_shoulder", "torso")}
"""Pairs of an arm link and a base body that touch by construction (the shoulder stands on the torso)."""


def arm_links(side: str) -> tuple[str, ...]:
    """The bodies of one arm that carry geometry, from the shoulder to the finger tips."""
    fingers = tuple(f"{side[0]}_gripper_{finger}" for finger in _FINGERS)
    return tuple(f"{side}_{link}" for link in _LINKS) + fingers


def self_collision_pairs(sides: tuple[str, ...] = ("left", "right")) -> tuple[tuple[str, str], ...]:
    """Body pairs to keep apart when the arms in ``sides`` move: each of their links against the base bodies
    (not the shoulder against the torso it stands on) and against the other arm's links, and each hand
    (wrist to finger tips) against its own upper arm (shoulder and upper elbow). Arm-arm pairs appear once."""
    pairs: list[tuple[str, str]] = []
    for side in sides:
        links = arm_links(side)
        pairs += [(a, b) for a, b in product(links, BODY) if (a.removeprefix(f"{side}_"), b) not in _ADJACENT]
        hand, upper = links[_HAND_FROM:], [f"{side}_{link}" for link in _UPPER_ARM]
        pairs += list(product(hand, upper))
    if "left" in sides:
        pairs += list(product(arm_links("left"), arm_links("right")))
    elif "right" in sides:
        pairs += list(product(arm_links("right"), arm_links("left")))
    return tuple(pairs)


def geometry_model(model: pin.Model, mjcf: str, pairs: tuple[tuple[str, str], ...]) -> pin.GeometryModel:
    """The collision geometry of the MJCF file ``mjcf`` for ``model`` (built from that file, possibly reduced
    afterwards: geometry follows its body frames), with a collision pair per pair of geoms of each body pair
    in ``pairs`` that can move relative to each other in ``model`` (the floor is left out).

    Raises:
        KeyError: when a body of ``pairs`` has no geometry.
    """
    full = pin.buildGeomFromMJCF(model, mjcf, pin.GeometryType.COLLISION)
    geometry = pin.GeometryModel()
    for obj in full.geometryObjects:
        if obj.name != "floor":
            geometry.addGeometryObject(obj)
    by_body: dict[str, list[int]] = {}
    for index, obj in enumerate(geometry.geometryObjects):
        by_body.setdefault(model.frames[obj.parentFrame].name, []).append(index)
    for body_a, body_b in pairs:
        for body in (body_a, body_b):
            if body not in by_body:
                raise KeyError(
                    f"body {body!r} has no collision geometry; bodies with some: {sorted(by_body)}"
                )
        for a, b in product(by_body[body_a], by_body[body_b]):
            if geometry.geometryObjects[a].parentJoint != geometry.geometryObjects[b].parentJoint:
                geometry.addCollisionPair(pin.CollisionPair(a, b))
    return geometry


__all__ = ["ARM_JOINTS", "BODY", "arm_links", "geometry_model", "self_collision_pairs"]
