"""The 2020 iCAT variants: tracking law swapped with the stack's target, optimization task selected."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from solver_cases import TASK, arm_stack, make_state

from taskctl.stack import Stack
from tasks import FramePose, FramePoseSecondOrder, MinJointVelocity, Posture, icat_variant
from tasks.variants import SameTarget, variant_levels


def _moving_target(stack, model) -> None:
    pose = model.frame_pose("left_gripper")
    twist = np.array([0.05, -0.02, 0.01, 0.1, 0.0, -0.05])
    accel = np.array([0.2, 0.0, -0.1, 0.0, 0.3, 0.0])
    stack.task(TASK).set_target(pin.SE3(pose.rotation, pose.translation + [0.01, 0, 0]), twist, accel)


def test_second_order_twin_follows_the_stack_target() -> None:
    model, q0, stack = arm_stack()
    _moving_target(stack, model)
    levels = variant_levels(stack, "ik2", "minvel")
    twin = levels[1][0][0]
    assert isinstance(twin, SameTarget) and twin.name == TASK
    direct = FramePoseSecondOrder("left_gripper")
    source = stack.task(TASK)
    direct.set_target(source.target, source.twist, source.accel)
    state = make_state(model, q0, qdot_prev=np.full(7, 0.05))
    np.testing.assert_array_equal(twin.rows(state).reference, direct.rows(state).reference)
    # a new target on the stack's task reaches the twin at the next tick
    source.set_target(model.frame_pose("left_gripper"))
    np.testing.assert_allclose(twin.rows(state).error, np.zeros(6), atol=1e-12)


def test_first_order_variant_uses_the_stack_task_itself() -> None:
    stack = arm_stack()[2]
    levels = variant_levels(stack, "ik1", "posture")
    assert levels[1][0][0] is stack.task(TASK)
    assert [type(task) for task, _ in levels[2]] == [Posture]
    assert [type(task) for task, _ in variant_levels(stack, "ik1", "minvel")[2]] == [MinJointVelocity]
    # the other way round: a second-order stack gets a first-order twin for ik1
    second = Stack([[FramePoseSecondOrder("left_gripper")], [MinJointVelocity()]])
    assert isinstance(variant_levels(second, "ik1", "minvel")[0][0][0].law, FramePose)


def test_posture_variant_pulls_toward_the_preferred_configuration() -> None:
    # Gripper held still (target = current pose) away from the preferred posture: the posture variant moves
    # the arm in the null space toward q_pref (B9: the 2020 sign drove it away), minvel keeps it still.
    model, q0, stack = arm_stack()
    q = q0 + np.array([0.2, 0.0, 0.3, 0.0, -0.2, 0.0, 0.0])
    state = make_state(model, q)
    stack.task(TASK).set_target_from_model(model)
    posture = icat_variant(stack, "ik1", "posture").solve(state)
    still = icat_variant(stack, "ik1", "minvel").solve(state)
    assert posture.ok and posture.solver == "icat-ik1-posture"
    assert posture.qdot @ (q0 - q) > 0.01
    np.testing.assert_allclose(model.frame_jacobian("left_gripper") @ posture.qdot, 0, atol=1e-6)
    np.testing.assert_allclose(still.qdot, 0, atol=1e-9)


def test_unknown_or_missing_parts_are_refused() -> None:
    stack = arm_stack()[2]
    with pytest.raises(ValueError, match="unknown variant"):
        variant_levels(stack, "ik3", "minvel")
    no_posture = Stack([[FramePose("left_gripper")], [MinJointVelocity()]])
    with pytest.raises(ValueError, match="no Posture task"):
        icat_variant(no_posture, "ik1", "posture")


def test_reset_reaches_the_twins() -> None:
    stack = arm_stack()[2]
    solver = icat_variant(stack, "ik2", "minvel")
    twin = solver.levels[1][0][0]
    resets = []
    twin.law.reset = lambda: resets.append("law")
    solver.reset()
    assert resets == ["law"]
