"""Shared solver plumbing: state checks, clamping, pose-task lookup and failure handling."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import piqp
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from solver_cases import TASK, FixedRows, arm_stack, make_state

from taskctl.solution import Status
from taskctl.solvers import make
from taskctl.solvers.base import ClosedFormSolver, check_state, clamp, keep_rows, pose_rows, scale_into
from taskctl.stack import Stack
from taskctl.task import PoseTask, Rows, State
from tasks import FramePose, JointLimitTask, MinJointVelocity, Posture


class Constant(ClosedFormSolver):
    """Returns a given command, or raises."""

    name = "constant"

    def __init__(self, stack: Stack, qdot: np.ndarray | Exception) -> None:
        super().__init__(stack)
        self.qdot = qdot

    def command(self, state: State) -> np.ndarray:
        if isinstance(self.qdot, Exception):
            raise self.qdot
        return self.qdot


def test_check_state_rejects_bad_states() -> None:
    model, q0, _ = arm_stack()
    check_state(make_state(model, q0))
    for q, qdot_prev, dt in [
        (q0[:6], np.zeros(7), 0.01),
        (q0, np.full(7, np.inf), 0.01),
        (q0, np.zeros(7), -1.0),
    ]:
        with pytest.raises(ValueError):
            check_state(State(model, q, qdot_prev, dt))


def test_clamp_into_the_box() -> None:
    np.testing.assert_array_equal(clamp(np.array([2.0, -2.0, 0.1]), -np.ones(3), np.ones(3)), [1, -1, 0.1])


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (np.full(7, np.nan), "non-finite command"),
        (np.linalg.LinAlgError("SVD did not converge"), "LinAlgError: SVD did not converge"),
        (KeyError("frame"), "KeyError"),
    ],
)
def test_errors_become_failed_solutions(command, message: str) -> None:
    model, q0, stack = arm_stack()
    solution = Constant(stack, command).solve(make_state(model, q0))
    assert solution.status is Status.FAILED and message in solution.message
    np.testing.assert_array_equal(solution.qdot, np.zeros(7))


def test_commands_keep_their_direction_within_the_speed_limits() -> None:
    model, q0, stack = arm_stack()
    state = make_state(model, q0)
    command = np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0])  # twice s0's 1.5 rad/s, half w2's 4 rad/s
    solution = Constant(stack, command).solve(state)
    assert solution.ok
    np.testing.assert_allclose(solution.qdot, command / 2, atol=1e-15)


def test_then_clamped_into_the_stack_bounds() -> None:
    model, _, stack = arm_stack()
    q = model.q_max - 0.001  # every joint 1 mrad below its upper limit: bounds of 0.05 rad/s upward
    state = make_state(model, q)
    lower, upper = stack.bounds(state)
    for keep_direction in (True, False):
        solver = Constant(stack, np.full(7, 100.0))
        solver.keep_direction = keep_direction
        solution = solver.solve(state)
        assert solution.ok
        np.testing.assert_allclose(solution.qdot, upper, atol=1e-15)
    assert np.all(upper < 0.06)


def test_scale_into() -> None:
    np.testing.assert_array_equal(scale_into(np.array([2.0, -1.0]), np.array([1.0, 1.0])), [1.0, -0.5])
    np.testing.assert_array_equal(scale_into(np.array([0.5, -1.0]), np.array([1.0, 1.0])), [0.5, -1.0])


def test_pose_followers_follow_pose_tasks_by_type_or_name() -> None:
    stack = arm_stack()[2]
    solver = make("jtranspose", stack)
    assert [t.name for t in solver.tasks] == [TASK]
    assert [t.name for t in solver.constraints] == ["JointLimitTask", "SelfCollisionAvoidance"]
    assert solver.unpursued == ("Posture", "MinJointVelocity")
    assert make("jtranspose", stack, task=TASK).tasks == [stack.task(TASK)]
    with pytest.raises(KeyError):
        make("jtranspose", stack, task="nope")
    with pytest.raises(ValueError, match="no pose task"):
        make("jtranspose", Stack([[MinJointVelocity()]]))


@pytest.mark.parametrize("name", ["jtranspose", "analytic6"])
def test_pose_followers_refuse_what_they_cannot_honour(name: str) -> None:
    pose = FramePose("left_gripper")
    cases = {
        "FixedRows": Stack([[FixedRows()], [pose]]),  # a user task of no declared kind
        "JointLimitTask": Stack([[pose], [JointLimitTask()]]),  # a constraint below the pose task
        "Posture": Stack([[Posture([0.0] * 7)], [pose]]),  # an objective above it
        "FramePose[left_gripper]": Stack([[FramePose("left_gripper", mask="position")]]),  # not 6-D
    }
    for refused, stack in cases.items():
        with pytest.raises(ValueError, match=rf"{name} cannot honour {refused.replace('[', '.')}"):
            make(name, stack)
    with pytest.raises(ValueError, match="a pose task other than the selected"):
        make(name, Stack([[pose, FramePose("right_gripper")]]), task=pose.name)


def test_keep_rows_is_the_least_norm_correction() -> None:
    A = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
    lower, upper = np.array([-0.5, -np.inf]), np.array([np.inf, 1.0])
    kept = keep_rows(np.array([0.0, 0.0, -1.0]), A, lower, upper)
    np.testing.assert_allclose(kept, [0.0, 0.0, -0.5])  # only the crossed row's direction moves
    kept = keep_rows(np.array([2.0, 0.0, -1.0]), A, lower, upper)
    np.testing.assert_allclose(kept, [1.5, -0.5, -0.5])  # both crossed: held at their bounds, least norm
    np.testing.assert_array_equal(
        keep_rows(np.array([0.5, 0.2, 1.0]), A, lower, upper), [0.5, 0.2, 1.0]
    )  # nothing to do


def test_nearly_parallel_rows_are_kept_by_a_small_correction() -> None:
    """Two rows 1e-6 rad apart, both crossed, with bounds 1e-3 apart: held at their bounds together they
    would ask for x₂ = 1e-3/1e-6; the nearest point that keeps them is a correction of about 1."""
    A = np.array([[1.0, 0.0], [1.0, 1e-6]])
    lower, upper = np.array([1.0, 1.001]), np.full(2, np.inf)
    kept = keep_rows(np.zeros(2), A, lower, upper)
    assert np.all(A @ kept >= lower - 1e-9) and np.linalg.norm(kept) < 1.002


def test_conflicting_rows_are_met_in_the_least_squares_sense() -> None:
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    kept = keep_rows(np.array([3.0, 2.0]), A, np.array([-np.inf, 1.0]), np.array([0.0, np.inf]))
    np.testing.assert_allclose(kept, [0.5, 2.0])  # x₁ ≤ 0 and x₁ ≥ 1: halfway; x₂ untouched


@st.composite
def feasible_rows(draw: st.DrawFn) -> tuple[np.ndarray, ...]:
    """A command and rows that some point meets: scaled 1e-2..1e2, duplicated, one-sided and equality rows."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n, m = draw(st.integers(1, 14)), draw(st.integers(1, 20))
    A = rng.normal(size=(m, n)) * 10.0 ** rng.uniform(-2.0, 2.0, size=(m, 1))
    if m > 2 and draw(st.booleans()):
        A[1] = A[0] + 1e-5 * rng.normal(size=n)  # (nearly parallel)
    value = A @ rng.normal(size=n)
    lower = value - rng.uniform(0.0, 1.0, size=m) * (rng.random(m) < 0.9)
    upper = value + rng.uniform(0.0, 1.0, size=m) * (rng.random(m) < 0.9)
    lower[rng.random(m) < 0.3] = -np.inf
    upper[rng.random(m) < 0.3] = np.inf
    return 3.0 * rng.normal(size=n), A, lower, upper


@settings(max_examples=500, deadline=None, derandomize=True, database=None)
@given(case=feasible_rows())
def test_kept_rows_are_the_projection_onto_the_rows(case: tuple[np.ndarray, ...]) -> None:
    """The kept command meets every row and is the nearest such point (against PIQP's projection)."""
    qdot, A, lower, upper = case
    kept = keep_rows(qdot, A, lower, upper)
    scale = float(np.abs(A).max())
    assert np.all(A @ kept >= lower - 1e-8 * scale) and np.all(A @ kept <= upper + 1e-8 * scale)
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = solver.settings.eps_rel = 1e-10
    n = qdot.shape[0]
    free, none = np.full(n, np.inf), np.zeros((0, n), order="F")
    solver.setup(
        np.eye(n, order="F"), -qdot, none, np.zeros(0), np.asfortranarray(A), lower, upper, -free, free
    )
    assert solver.solve() == piqp.PIQP_SOLVED
    nearest = np.linalg.norm(np.array(solver.result.x) - qdot)
    assert np.linalg.norm(kept - qdot) <= nearest + 1e-7 * max(1.0, nearest)


def test_pose_rows_needs_a_six_dimensional_pose_task() -> None:
    model, q0, stack = arm_stack()
    state = make_state(model, q0)
    assert pose_rows(stack.task(TASK), state).error.shape == (6,)
    orientation = FramePose("left_gripper", mask="orientation")
    orientation.set_target_from_model(model)
    with pytest.raises(ValueError, match="6-D pose task"):
        pose_rows(orientation, state)
    with pytest.raises(ValueError, match="6-D pose task"):
        pose_rows(FixedRows(), state)


@dataclass
class BrokenPose(PoseTask):
    """A pose task whose Jacobian went non-finite (e.g. a corrupted model)."""

    frame: str = "left_gripper"

    def rows(self, state: State) -> Rows:
        J = np.full((6, 7), np.nan)
        return Rows.equality(J, np.zeros(6), error=np.zeros(6), jacobian=J, feedforward=np.zeros(6))


@pytest.mark.parametrize("name", ["icat", "icat-ik1-minvel", "analytic6", "jtranspose"])
def test_non_finite_jacobian_fails_cleanly(name: str) -> None:
    model, q0, _ = arm_stack()
    stack = Stack([[BrokenPose()], [MinJointVelocity()]])
    solution = make(name, stack).solve(make_state(model, q0))
    assert solution.status is Status.FAILED and "non-finite" in solution.message
    np.testing.assert_array_equal(solution.qdot, np.zeros(7))
