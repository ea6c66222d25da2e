"""The standard stack used by the demo, the benchmarks and the solver comparisons."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from taskctl.model import RobotModel
from taskctl.stack import Stack
from taskctl.task import Task
from tasks.collision import SelfCollisionAvoidance
from tasks.optimization import MinJointVelocity, Posture
from tasks.safety import JointLimitTask, JointPositionLimits, JointVelocityLimits
from tasks.tracking import FramePose


def standard_stack(
    model: RobotModel,
    frame: str | Sequence[str] = "left_gripper",
    q_posture: Sequence[float] | None = None,
    *,
    tracking_gain: float = 10.0,
    posture_gain: float = 1.0,
    min_velocity_weight: float = 1e-2,
    margin: float = 0.1,
    limit_fraction: float = 0.5,
    damping: float | Sequence[float] = 2e-5,
    singular_damping: float | Sequence[float] = 1e-2,
    singular_threshold: float = 0.02,
    ordered: bool = False,
    collision: bool | None = None,
) -> Stack:
    """Hard position and velocity limits; level 0 ``JointLimitTask`` (and ``SelfCollisionAvoidance``, see
    ``collision``); level 1 ``FramePose`` of each frame;
    level 2 ``Posture`` (toward ``q_posture``, default ``model.neutral()``) + ``MinJointVelocity``.

    The tracking tasks are named ``FramePose[<frame>]`` and have no target yet: set one with
    ``stack.task("FramePose[left_gripper]").set_target(pose)`` (or ``set_target_from_model``).

    Args:
        model: the robot; frames must exist in it.
        frame: the tracked frame, or several (e.g. both grippers) tracked at the same level (or, with
            ``ordered``, one level each, the first frame's highest).
        q_posture: preferred configuration [rad].
        tracking_gain: CLIK gain [1/s]; posture_gain: posture rate [1/s].
        min_velocity_weight: weight of ``MinJointVelocity`` relative to ``Posture`` (weight 1).
        margin: joint-limit band [rad]; limit_fraction: fraction of a limit distance closed per period.
        damping: per-level damping (three values) or one for all levels [(rad/s)⁻²].
        singular_damping, singular_threshold: extra damping along the directions whose singular value is
            below the threshold (see :class:`taskctl.stack.Level`) [(rad/s)⁻²], [m/rad]. The defaults keep
            the HQP robust through the stretched-elbow singularity (with a uniform 1e-6 the ``singularity``
            benchmark ended 84 mm off; with these, 3.2 mm) without biasing the tracking where the arm is
            far from it (a uniform 2e-4, as robust, gave 0.39 mm RMS on ``retract``; these 0.29 mm). Below
            1e-2 the arm chattered at its velocity limits (±1.5 rad/s, tick by tick) when a target ran
            out of reach across a singularity: 7 of 12 gentle sweeps from the neutral pose at 2e-4, and the
            ``phone`` scenario's jerk RMS was 12 times this default's, for the same tracking error.
            With ``ordered`` frames, the tracking level's values apply to each tracking level.
        ordered: one tracking level per frame, in the order given, instead of one shared level.
        collision: add :class:`~tasks.SelfCollisionAvoidance` (default distances, the model's collision
            pairs) to level 0, so that tracking gives way before the robot hits itself. None (default): when
            the model has a ``collision_model``.
    """
    frames = (frame,) if isinstance(frame, str) else tuple(frame)
    q_pref = model.neutral() if q_posture is None else np.asarray(q_posture, dtype=float)
    tracking = [FramePose(name, gain=tracking_gain) for name in frames]
    tracking_levels = [[task] for task in tracking] if ordered else [tracking]

    def per_level(value: float | Sequence[float]) -> float | list[float]:
        if np.isscalar(value) or len(value) != 3:
            return value  # (one value for all levels; or a wrong count, which Stack reports)
        return [value[0], *[value[1]] * len(tracking_levels), value[2]]

    safety: list[Task] = [JointLimitTask(margin=margin, fraction=limit_fraction)]
    if collision or (collision is None and model.collision_model is not None):
        safety.append(SelfCollisionAvoidance(model))
    return Stack(
        limits=[JointPositionLimits(fraction=limit_fraction), JointVelocityLimits()],
        levels=[
            safety,
            *tracking_levels,
            [Posture(q_pref, gain=posture_gain), (MinJointVelocity(), min_velocity_weight)],
        ],
        damping=per_level(damping),
        singular_damping=per_level(singular_damping),
        singular_threshold=singular_threshold,
        model=model,
    )
