"""Analytic 6-dof: the real arm's Jacobian with e0 locked, bell-damped inverse, locked joint by name."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from solver_cases import TASK, arm_stack, make_state

import robots.baxter as baxter
from taskctl.solution import Status
from taskctl.solvers import Analytic6Dof
from taskctl.solvers.analytic import BETA_ANALYTIC
from taskctl.solvers.regpinv import bell
from taskctl.stack import Stack
from taskctl.task import Constraint, Rows, State
from tasks import FramePose, JointVelocityLimits, standard_stack


def _small_offset(stack, model) -> None:
    pose = model.frame_pose("left_gripper")
    rotation = pin.exp3(np.array([0.01, -0.02, 0.005])) @ pose.rotation
    stack.task(TASK).set_target(pin.SE3(rotation, pose.translation + [0.003, 0.002, -0.004]))


@pytest.mark.parametrize("e0", [0.0, 0.7])
def test_solves_the_six_by_six_system_with_e0_locked(e0: float) -> None:
    # Locking e0 anywhere (not only at 0, B13): the 6×6 system of the real arm is solved exactly where it is
    # well conditioned (the bell damping vanishes: p(σ_min)² ≪ σ_min²).
    model, q0, stack = arm_stack()
    q = q0.copy()
    q[2] = e0
    state = make_state(model, q)
    _small_offset(stack, model)
    rows = stack.task(TASK).rows(state)
    J6 = np.delete(rows.A, 2, axis=1)
    assert bell(np.linalg.svd(J6, compute_uv=False).min(), BETA_ANALYTIC) < 1e-12
    solution = Analytic6Dof(stack).solve(state)
    assert solution.status is Status.OK and solution.solver == "analytic6"
    assert solution.qdot[2] == 0.0
    np.testing.assert_allclose(np.delete(solution.qdot, 2), np.linalg.solve(J6, rows.reference), atol=1e-10)


def test_locked_joint_is_found_by_name_on_the_right_arm() -> None:
    model = baxter.load("right")
    q0 = baxter.neutral("right")
    stack = standard_stack(model, frame="right_gripper", q_posture=q0)
    model.update(q0)
    stack.task("FramePose[right_gripper]").set_target(
        pin.SE3(np.eye(3), model.frame_pose("right_gripper").translation)
    )
    state = make_state(model, q0)
    assert Analytic6Dof(stack).solve(state).status is Status.FAILED  # left_e0 is not a joint of the right arm
    solution = Analytic6Dof(stack, locked_joint="right_e0").solve(state)
    assert solution.ok and solution.qdot[model.joint_names.index("right_e0")] == 0.0
    assert np.any(solution.qdot != 0)


def test_singular_configurations_give_finite_bounded_commands() -> None:
    # At q = 0 (stretched arm) the real arm's 6×6 Jacobian without e0 is nearly singular (σ_min ≈ 4.5e−3,
    # where the bell damping is ≈ 0.25); the 2020 6-dof DH model was even rank 4 there (B13).
    model = baxter.load("left")
    task = FramePose("left_gripper")
    stack = Stack([[task]], limits=[JointVelocityLimits()])
    state = make_state(model, np.zeros(7))
    J6 = np.delete(model.frame_jacobian("left_gripper"), 2, axis=1)
    assert bell(np.linalg.svd(J6, compute_uv=False).min(), BETA_ANALYTIC) > 0.1
    task.set_target(pin.SE3(np.eye(3), np.array([0.5, 1.5, 0.2])))
    solution = Analytic6Dof(stack).solve(state)
    assert solution.ok and np.all(np.abs(solution.qdot) <= model.v_max) and solution.qdot[2] == 0


def test_bad_input_and_configuration() -> None:
    model, q0, stack = arm_stack()
    state = make_state(model, q0, dt=float("nan"))
    failed = Analytic6Dof(stack).solve(state)
    assert failed.status is Status.FAILED and np.all(failed.qdot == 0)
    both = baxter.load("both")
    with pytest.raises(ValueError, match="one pose task"):
        Analytic6Dof(standard_stack(both, frame=["left_gripper", "right_gripper"]))
    with pytest.raises(ValueError, match="beta"):
        Analytic6Dof(stack, beta=-1.0)
    # a 14-joint model has no 6×6 system once one joint is locked
    two_arms = standard_stack(both, frame="left_gripper")
    both.update(np.zeros(14))
    two_arms.task(TASK).set_target_from_model(both)
    failed = Analytic6Dof(two_arms).solve(make_state(both, np.zeros(14)))
    assert failed.status is Status.FAILED and "6×6" in failed.message


def test_a_held_constraint_row_leaves_the_pose_to_the_other_joints() -> None:
    # s1 may not move up (a user constraint holding it): analytic6 then tracks the pose with the four other
    # free joints, in the least-squares sense (oracle: lstsq over those joints, s1 at its bound, e0 locked)
    @dataclass(eq=False)
    class HoldS1(Constraint):
        def rows(self, state: State) -> Rows:
            return Rows.inequality(np.eye(7)[1:2], -np.inf, 0.0)

    model = baxter.load("left")
    q0 = baxter.neutral("left")
    model.update(q0)
    pose = FramePose("left_gripper")
    stack = Stack([[HoldS1(), pose]])
    target = model.frame_pose("left_gripper")
    pose.set_target(pin.SE3(target.rotation, target.translation + [0.0, 0.0, -0.004]))
    state = make_state(model, q0)
    free = Analytic6Dof(stack).command(state)
    assert free[1] > 1e-4  # unconstrained, s1 would move up
    qdot = Analytic6Dof(stack).solve(state).qdot
    assert qdot[1] == pytest.approx(0.0, abs=1e-9) and qdot[2] == 0.0
    J = model.frame_jacobian("left_gripper")
    others = [0, 3, 4, 5, 6]
    expected = np.linalg.lstsq(J[:, others], pose.rows(state).lower, rcond=None)[0]
    np.testing.assert_allclose(qdot[others], expected, atol=1e-6)
