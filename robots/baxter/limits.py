"""Named joint-limit sets of the Baxter arms, by joint name.

- ``urdf``: the official Rethink Robotics URDF (baxter_description, BSD); the right arm has the same numbers.
- ``sofar``: the 2020 SofAr system (QMIN/QMAX from its CoppeliaSim model, 1 rad/s for every joint); its
  left-arm numbers are used for the right arm too. Efforts are the hardware's (URDF) in both sets.

Positions in rad, velocities in rad/s, efforts in N·m.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

ARM_JOINTS: tuple[str, ...] = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
"""Joint suffixes of one arm, shoulder to wrist; the joint names are ``left_s0`` … ``right_w2``."""


class JointLimit(NamedTuple):
    """Limits of one joint: position [rad], speed [rad/s] and effort [N·m]."""

    lower: float
    upper: float
    velocity: float
    effort: float


def _both_arms(per_joint: Mapping[str, JointLimit]) -> dict[str, JointLimit]:
    return {f"{side}_{joint}": per_joint[joint] for side in ("left", "right") for joint in ARM_JOINTS}


LIMIT_SETS: dict[str, dict[str, JointLimit]] = {
    "urdf": _both_arms(
        {
            "s0": JointLimit(-1.70167993878, 1.70167993878, 1.5, 50.0),
            "s1": JointLimit(-2.147, 1.047, 1.5, 50.0),
            "e0": JointLimit(-3.05417993878, 3.05417993878, 1.5, 50.0),
            "e1": JointLimit(-0.05, 2.618, 1.5, 50.0),
            "w0": JointLimit(-3.059, 3.059, 4.0, 15.0),
            "w1": JointLimit(-1.57079632679, 2.094, 4.0, 15.0),
            "w2": JointLimit(-3.059, 3.059, 4.0, 15.0),
        }
    ),
    "sofar": _both_arms(
        {
            "s0": JointLimit(-1.6817, 1.6817, 1.0, 50.0),
            "s1": JointLimit(-2.1268, 1.0272, 1.0, 50.0),
            "e0": JointLimit(-3.0343, 3.0343, 1.0, 50.0),
            "e1": JointLimit(-0.3, 2.5829, 1.0, 50.0),
            "w0": JointLimit(-3.0396, 3.0378, 1.0, 15.0),
            "w1": JointLimit(-1.5508, 2.0744, 1.0, 15.0),
            "w2": JointLimit(-3.0396, 3.0378, 1.0, 15.0),
        }
    ),
}


def limit_set(name: str) -> dict[str, JointLimit]:
    """The limit set ``name`` by joint name; ``ValueError`` naming the valid sets otherwise."""
    try:
        return LIMIT_SETS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown limit set {name!r}; choose one of {sorted(LIMIT_SETS)}") from None


def limit_vectors(name: str, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q_min, q_max, v_max)`` of set ``name`` in ``joint_names`` order [rad, rad, rad/s]."""
    table = limit_set(name)
    missing = [joint for joint in joint_names if joint not in table]
    if missing:
        raise KeyError(f"limit set {name!r} has no joints {missing}")
    rows = np.array([table[joint][:3] for joint in joint_names], dtype=float).reshape(-1, 3)
    return rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()
