"""The standard stack (tasks.standard)."""

from __future__ import annotations

import numpy as np
import pytest

from robots import baxter
from taskctl import HQP, RobotModel, Stack, State
from tasks import (
    FramePose,
    JointLimitTask,
    JointPositionLimits,
    JointVelocityLimits,
    MinJointVelocity,
    Posture,
    SelfCollisionAvoidance,
    standard_stack,
)

ARM = baxter.load("left")


def test_layout() -> None:
    stack = standard_stack(ARM)
    assert [type(limit) for limit in stack.limits] == [JointPositionLimits, JointVelocityLimits]
    assert [[type(task) for task, _ in level.tasks] for level in stack.levels] == [
        [JointLimitTask, SelfCollisionAvoidance],
        [FramePose],
        [Posture, MinJointVelocity],
    ]
    assert stack.task("FramePose[left_gripper]").frame == "left_gripper"
    np.testing.assert_array_equal(stack.task("Posture").q_pref, ARM.neutral())


def test_collision_avoidance_is_on_when_the_model_has_collision_geometry() -> None:
    def safety(stack: Stack) -> list[type]:
        return [type(task) for task, _ in stack.levels[0].tasks]

    assert safety(standard_stack(ARM, collision=False)) == [JointLimitTask]
    bare = RobotModel(ARM.model, ARM.q_min, ARM.q_max, ARM.v_max, ["left_gripper"])
    assert safety(standard_stack(bare)) == [JointLimitTask]
    with pytest.raises(ValueError, match="collision_model"):
        standard_stack(bare, collision=True)


def test_two_arms_track_both_grippers_at_one_level() -> None:
    both = baxter.load("both")
    stack = standard_stack(both, ("left_gripper", "right_gripper"))
    q = both.neutral()
    both.update(q)
    for frame in ("left_gripper", "right_gripper"):
        stack.task(f"FramePose[{frame}]").set_target_from_model(both)
    assert len(stack.levels[1].tasks) == 2
    assert HQP(stack).solve(State(both, q, np.zeros(14), 0.01)).ok


def test_unknown_frames_and_task_names_are_rejected() -> None:
    with pytest.raises(KeyError, match="unknown frame"):
        standard_stack(ARM, "no_such_frame")
    with pytest.raises(KeyError, match="no task named"):
        standard_stack(ARM).task("FramePose[elbow]")
