"""The bimanual stack: both grippers of a two-arm model tracked together, with both arms' limits."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from taskctl.model import RobotModel
from taskctl.stack import Stack
from tasks.standard import standard_stack

GRIPPERS = ("left_gripper", "right_gripper")


def bimanual_stack(
    model: RobotModel,
    q_posture: Sequence[float] | None = None,
    *,
    order: Sequence[str] | None = None,
    frames: Sequence[str] = GRIPPERS,
    **options: Any,
) -> Stack:
    """:func:`tasks.standard_stack` of both grippers: hard limits and the joint-limit band of every joint,
    ``FramePose[left_gripper]`` and ``FramePose[right_gripper]`` at one level (default; a shared weighted
    least squares), or one level each with ``order`` (e.g. ``("right_gripper", "left_gripper")``: the right
    one is tracked first, the left one in what freedom remains), then the posture level.

    Args:
        model: a model with both frames (``robots.baxter.load("both")``, 14 joints).
        q_posture: preferred configuration [rad] (default ``model.neutral()``).
        order: the frames in priority order (a permutation of ``frames``), or None for one shared level.
        frames: the two end effectors.
        options: the other options of :func:`tasks.standard_stack` (gains, damping, margins).

    Raises:
        KeyError: a frame is not in the model; ValueError: ``order`` is not a permutation of ``frames``, or
            no joint of the model moves a frame (a one-arm model).
    """
    if order is not None and sorted(order) != sorted(frames):
        raise ValueError(f"order must list the frames {tuple(frames)} once each, got {tuple(order)}")
    model.update(model.neutral())
    for frame in frames:
        if not np.any(model.frame_jacobian(frame)):
            raise ValueError(f"no joint of {model.name} moves {frame}: a bimanual stack needs both arms")
    tracked = tuple(frames) if order is None else tuple(order)
    return standard_stack(model, tracked, q_posture, ordered=order is not None, **options)
