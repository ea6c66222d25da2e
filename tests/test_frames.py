"""Frame tasks (tasks.frames, tasks.tracking's position/orientation tasks): errors against direct formulas,
row matrices against finite differences of the task function, the centre of mass against an independent
mass-weighted sum, and each task converging under the HQP."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import baxter
from taskctl import HQP, Controller, Stack, State, solvers
from tasks import (
    AxisAlignment,
    CenterOfMass,
    FrameOrientation,
    FramePose,
    FramePosition,
    JointPositionLimits,
    JointVelocityLimits,
    LookAt,
    MinJointVelocity,
    RelativeFramePose,
)
from tasks.frames import _tangent_basis

BOTH = baxter.load("both")
Q = np.r_[0.2, -0.6, 0.1, 1.2, -0.2, 0.7, 0.3, -0.3, -0.5, 0.2, 1.0, 0.3, 0.6, -0.2]
EPS = 1e-6


def _state(q: np.ndarray) -> State:
    BOTH.update(q)
    return State(BOTH, q, np.zeros(BOTH.nq), 0.01)


def _finite_difference(function, q: np.ndarray) -> np.ndarray:  # noqa: ANN001 - q -> vector
    """Central differences of ``function`` (m values) at q: m×n."""
    columns = []
    for i in range(q.shape[0]):
        step = np.zeros_like(q)
        step[i] = EPS
        columns.append((function(q + step) - function(q - step)) / (2 * EPS))
    return np.stack(columns, axis=1)


def _converges(task, extra_levels=(), ticks: int = 300) -> np.ndarray:  # noqa: ANN001
    """Run the HQP on [task] (+ MinJointVelocity) for ``ticks`` ticks from Q; the final configuration."""
    stack = Stack(
        [*extra_levels, [task], [(MinJointVelocity(), 1e-3)]],
        limits=[JointPositionLimits(), JointVelocityLimits()],
    )
    controller = Controller(stack, HQP(stack), BOTH)
    q = Q.copy()
    for k in range(ticks):
        step = controller.step(q, 0.01 * k)
        assert step.ok, step.solution.message
        q = step.q_next
    BOTH.update(q)
    return q


def test_position_and_orientation_tasks_have_their_own_errors() -> None:
    BOTH.update(Q)
    pose = BOTH.frame_pose("left_gripper")
    target = pin.SE3(
        pin.exp3(np.array([0.02, -0.03, 0.01])) @ pose.rotation, pose.translation + [0.01, 0, 0.02]
    )
    position, orientation = FramePosition("left_gripper"), FrameOrientation("left_gripper")
    for task in (position, orientation):
        task.set_target(target)
    np.testing.assert_allclose(position.error(BOTH), target.translation - pose.translation, atol=1e-15)
    np.testing.assert_allclose(
        orientation.error(BOTH), pin.log3(target.rotation @ pose.rotation.T), atol=1e-12
    )
    rows = position.rows(_state(Q))
    np.testing.assert_allclose(rows.A, BOTH.frame_jacobian("left_gripper")[:3])
    np.testing.assert_allclose(rows.lower, 10.0 * position.error(BOTH))
    masked = FramePose("left_gripper", mask="orientation")
    masked.set_target(target)
    np.testing.assert_allclose(masked.rows(_state(Q)).lower, orientation.rows(_state(Q)).lower)
    assert masked.error(BOTH).shape == (3,)


def test_relative_jacobian_matches_finite_differences_of_the_relative_pose() -> None:
    task = RelativeFramePose("left_gripper", "right_gripper")
    J = task.jacobian(_state(Q).model).copy()
    BOTH.update(Q)
    reference = task.relative_pose(BOTH)

    def relative(q: np.ndarray) -> np.ndarray:
        BOTH.update(q)
        current = task.relative_pose(BOTH)  # [translation; rotation vector of R·R_refᵀ], root coordinates
        return np.r_[current.translation, pin.log3(current.rotation @ reference.rotation.T)]

    np.testing.assert_allclose(_finite_difference(relative, Q), J, atol=1e-7)


def test_relative_pose_converges_to_its_target() -> None:
    task = RelativeFramePose("left_gripper", "right_gripper", gain=5.0)
    BOTH.update(Q)
    start = task.relative_pose(BOTH)
    task.set_target(
        pin.SE3(pin.exp3(np.array([0.0, 0.1, 0.0])) @ start.rotation, start.translation + [0.0, 0.05, 0.03])
    )
    _converges(task)
    assert np.linalg.norm(task.error(BOTH)) < 1e-4


@pytest.mark.parametrize("kind", ["axis", "look-at"])
def test_alignment_rows_match_finite_differences(kind: str) -> None:
    if kind == "axis":
        task = AxisAlignment("left_gripper", axis=(1.0, 0.0, 1.0))
        task.set_target([0.3, -0.2, 1.0])
    else:
        task = LookAt("left_gripper", axis=(0.0, 0.0, 1.0))
        task.set_target([0.9, 0.4, -0.4])
    rows = task.rows(_state(Q))
    BOTH.update(Q)
    a0 = task.world_axis(BOTH)
    helper = np.eye(3)[int(np.argmin(np.abs(a0)))]
    u = np.cross(a0, helper) / np.linalg.norm(np.cross(a0, helper))
    B = np.stack([u, np.cross(a0, u)])  # the tangent basis at Q, held fixed

    def misalignment(q: np.ndarray) -> np.ndarray:  # B·(a − d): its rate is the rows' A·qdot
        BOTH.update(q)
        a = task.world_axis(BOTH)
        d = task.direction if kind == "axis" else task.point - BOTH.frame_pose("left_gripper").translation
        return B @ (a - d / np.linalg.norm(d))

    np.testing.assert_allclose(_finite_difference(misalignment, Q), rows.A, atol=1e-7)
    np.testing.assert_allclose(rows.lower, 10.0 * rows.error)
    assert rows.A.shape == (2, BOTH.nq)


def test_look_at_points_the_axis_at_the_point_and_leaves_the_roll_free() -> None:
    point = np.array([0.9, 0.4, -0.4])
    task = LookAt("left_gripper")
    task.set_target(point)
    q = _converges(task)
    pose = BOTH.frame_pose("left_gripper")
    direction = (point - pose.translation) / np.linalg.norm(point - pose.translation)
    assert np.arccos(np.clip(task.world_axis(BOTH) @ direction, -1, 1)) < 1e-3
    assert np.linalg.matrix_rank(task.rows(_state(q)).A) == 2


def test_axis_alignment_converges() -> None:
    task = AxisAlignment("right_gripper", axis=(0, 0, 1), gain=5.0)
    task.set_target([0.0, 0.0, -1.0])  # gripper pointing down
    _converges(task)
    assert task.world_axis(BOTH) @ np.array([0.0, 0.0, -1.0]) > 1 - 1e-6


def test_center_of_mass_matches_an_independent_weighted_sum_and_finite_differences() -> None:
    BOTH.update(Q)
    model, data = BOTH.model, BOTH.model.createData()
    pin.forwardKinematics(model, data, Q)
    moving = range(1, model.njoints)  # (the links fixed to the base, joint 0's, do not count)
    masses = [model.inertias[j].mass for j in moving]
    weighted = sum(
        m * (data.oMi[j].act(model.inertias[j].lever)) for j, m in zip(moving, masses, strict=True)
    )
    np.testing.assert_allclose(BOTH.center_of_mass(), weighted / sum(masses), atol=1e-12)

    def com(q: np.ndarray) -> np.ndarray:
        BOTH.update(q)
        return BOTH.center_of_mass()

    J = (BOTH.update(Q), BOTH.center_of_mass_jacobian().copy())[1]
    np.testing.assert_allclose(_finite_difference(com, Q), J, atol=1e-8)


def test_center_of_mass_task_moves_the_com() -> None:
    task = CenterOfMass(gain=5.0)
    BOTH.update(Q)
    task.set_target(BOTH.center_of_mass() + [0.02, -0.01, 0.01])
    _converges(task)
    assert np.linalg.norm(task.error(BOTH)) < 1e-5


def test_targets_and_arguments_are_validated() -> None:
    with pytest.raises(ValueError, match="axis"):
        AxisAlignment("left_gripper", axis=(0, 0, 0))
    with pytest.raises(ValueError, match="direction"):
        AxisAlignment("left_gripper").set_target([np.nan, 0, 1])
    with pytest.raises(RuntimeError, match="no target"):
        LookAt("left_gripper").rows(_state(Q))
    with pytest.raises(ValueError, match="position"):
        CenterOfMass().set_target([0, 0])
    look = LookAt("left_gripper")
    BOTH.update(Q)
    look.set_target(BOTH.frame_pose("left_gripper").translation)
    with pytest.raises(ValueError, match="at the target point"):
        look.rows(_state(Q))


@pytest.mark.parametrize(
    "task", [LookAt("left_gripper"), CenterOfMass(), RelativeFramePose("left_gripper", "right_gripper")]
)
def test_pose_only_solvers_refuse_these_tasks_by_name(task) -> None:  # noqa: ANN001
    stack = Stack(
        [[FramePose("left_gripper")], [task]], limits=[JointPositionLimits(), JointVelocityLimits()]
    )
    for name in ("jtranspose", "analytic6"):
        with pytest.raises(ValueError, match=f"cannot honour {re.escape(task.name)}"):
            solvers.make(name, stack)


def test_frame_names_are_checked_when_the_stack_is_checked() -> None:
    stack = Stack([[LookAt("no_such_frame")], [RelativeFramePose("left_gripper", "nowhere")]])
    with pytest.raises(ValueError, match="LookAt"):
        stack.check(BOTH)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-6))
def test_the_tangent_basis_is_orthonormal_and_across_the_axis(vector: list[float]) -> None:
    a = np.array(vector) / np.linalg.norm(vector)
    B = _tangent_basis(a)
    np.testing.assert_allclose(B @ B.T, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(B @ a, np.zeros(2), atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7))
def test_axis_alignment_error_vanishes_when_the_axis_already_points_along_the_target(
    offsets: list[float],
) -> None:
    arm = baxter.load("left")
    q = np.clip(Q[:7] + np.array(offsets), arm.q_min, arm.q_max)
    arm.update(q)
    task = AxisAlignment("left_gripper", axis=(0.0, 1.0, 0.0))
    task.set_target(task.world_axis(arm))
    np.testing.assert_allclose(task.error(arm), np.zeros(2), atol=1e-12)
    rows = task.rows(State(arm, q, np.zeros(7), 0.01))
    assert np.isfinite(rows.A).all() and np.abs(rows.lower).max() < 1e-11
