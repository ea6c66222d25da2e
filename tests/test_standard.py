"""The standard stack (tasks.standard)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots import baxter
from taskctl import HQP, Controller, RobotModel, Stack, State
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
    with pytest.raises(ValueError, match="unknown frame"):
        standard_stack(ARM, "no_such_frame")
    with pytest.raises(KeyError, match="no task named"):
        standard_stack(ARM).task("FramePose[elbow]")


def _largest_steps(singular_damping: float, linear: np.ndarray, angular: np.ndarray) -> np.ndarray:
    """Per tick, the largest joint-velocity change [rad/s] of the HQP on the standard stack (closed loop,
    kinematic) while the target sweeps from the neutral pose at a constant twist for 3 s (out of reach
    before the end)."""
    model = baxter.load("left")
    stack = standard_stack(model, singular_damping=singular_damping)
    controller = Controller(stack, HQP(stack), model, dt_nominal=0.01)
    q = baxter.neutral()
    model.update(q)
    start = model.frame_pose("left_gripper")
    task = stack.task("FramePose[left_gripper]")
    previous, steps = np.zeros(model.nq), []
    for k in range(300):
        t = 0.01 * k
        task.set_target(
            pin.SE3(pin.exp3(angular * t) @ start.rotation, start.translation + linear * t),
            np.concatenate([linear, angular]),
        )
        step = controller.step(q, t)
        steps.append(np.abs(step.qdot - previous).max())
        previous, q = step.qdot, step.q_next
    return np.array(steps[1:])  # (after the onset)


@pytest.mark.parametrize(
    "linear, angular",
    [([0.06, 0.0, 0.0], [0.0, 0.15, 0.0]), ([0.08, 0.0, 0.0], [0.0, 0.0, 0.3])],
)
def test_a_target_running_out_of_reach_does_not_make_the_arm_chatter(linear, angular) -> None:
    # With the former singular damping (2e-4) these sweeps swung joints between ±1.5 rad/s tick by tick.
    linear, angular = np.array(linear), np.array(angular)
    assert (_largest_steps(2e-4, linear, angular) > 0.5).sum() > 50
    steps = _largest_steps(1e-2, linear, angular)
    assert (steps > 0.5).sum() <= 3 and steps.max() < 1.0  # (a few steps, where the arm meets its reach)


@pytest.mark.parametrize("linear", [[0.08, 0.0, 0.0], [0.0, -0.08, 0.0], [0.0, 0.0, 0.08]])
def test_a_joint_stopped_by_its_band_does_not_make_the_arm_chatter(linear) -> None:
    # Rotating about y while reaching, w1 runs into its joint-limit band as the arm stretches; the joints
    # left are singular without it. When the singularity analysis counted w1 fully, e0 and w0 swung between
    # their velocity limits (steps of 3 rad/s, 23 to 76 of them in these 3 s).
    steps = _largest_steps(1e-2, np.array(linear), np.array([0.0, 0.3, 0.0]))
    assert (steps > 0.5).sum() <= 3 and steps.max() < 1.5
