"""Joint constraints (tasks.constraints): frozen joints stay exactly still while a pose task below moves the
others; a linear equality between joints is reached and then held while the gripper moves."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots import baxter
from taskctl import HQP, Controller, Stack, State
from tasks import (
    FramePose,
    JointFreeze,
    JointPositionLimits,
    JointVelocityLimits,
    LinearEquality,
    MinJointVelocity,
)

ARM = baxter.load("left")
Q = np.array([0.2, -0.6, 0.1, 1.2, -0.2, 0.7, 0.3])


def _run(top, ticks: int = 150) -> tuple[np.ndarray, list[np.ndarray], FramePose]:  # noqa: ANN001
    pose = FramePose("left_gripper", gain=5.0)
    stack = Stack(
        [[top], [pose], [(MinJointVelocity(), 1e-3)]], limits=[JointPositionLimits(), JointVelocityLimits()]
    )
    controller = Controller(stack, HQP(stack), ARM)
    ARM.update(Q)
    start = ARM.frame_pose("left_gripper")
    q, commands = Q.copy(), []
    for k in range(ticks):
        pose.set_target(pin.SE3(start.rotation, start.translation + [0.0, 0.0, 0.05 * min(1.0, k / 50)]))
        step = controller.step(q, 0.01 * k)
        assert step.ok, step.solution.message
        commands.append(step.qdot)
        q = step.q_next
    ARM.update(q)
    return q, commands, pose


def test_frozen_joints_do_not_move_and_the_others_still_track() -> None:
    q, commands, pose = _run(JointFreeze(["left_e0"]))  # (the 2020 analytic solver's locked joint)
    frozen = [ARM.joint_names.index("left_e0")]
    assert np.abs(np.array(commands)[:, frozen]).max() < 1e-9
    np.testing.assert_allclose(q[frozen], Q[frozen], atol=1e-9)
    assert np.linalg.norm(pose.error(ARM)[:3]) < 2e-3  # 6 of 7 joints left: the pose is still reachable


def test_freeze_rows_and_unknown_joints() -> None:
    ARM.update(Q)
    rows = JointFreeze(["left_w2", "left_s1"]).rows(State(ARM, Q, np.zeros(7), 0.01))
    np.testing.assert_array_equal(rows.A, np.eye(7)[[6, 1]])
    np.testing.assert_array_equal(rows.lower, [0.0, 0.0])
    with pytest.raises(ValueError, match="right_s0"):
        JointFreeze(["right_s0"]).rows(State(ARM, Q, np.zeros(7), 0.01))
    with pytest.raises(ValueError, match="distinct"):
        JointFreeze(["left_s1", "left_s1"])


def test_linear_equality_couples_two_joints() -> None:
    C = np.zeros((1, 7))
    C[0, 0], C[0, 2] = 1.0, 1.0  # s0 + e0 = 0.5
    task = LinearEquality(C, [0.5], gain=10.0)
    q, _, pose = _run(task, ticks=200)
    assert abs(q[0] + q[2] - 0.5) < 1e-6
    np.testing.assert_allclose(task.error(ARM), [0.5 - q[0] - q[2]], atol=1e-12)
    assert np.linalg.norm(pose.error(ARM)[:3]) < 2e-3


def test_linear_equality_validates_its_arguments() -> None:
    with pytest.raises(ValueError, match="m×n"):
        LinearEquality(np.zeros((2, 7)), [0.0])
    with pytest.raises(ValueError, match="finite"):
        LinearEquality(np.full((1, 7), np.nan), [0.0])
    with pytest.raises(ValueError, match="columns"):
        LinearEquality(np.zeros((1, 6)), [0.0]).rows(State(ARM, Q, np.zeros(7), 0.01))
