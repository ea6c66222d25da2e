"""Jacobian transpose: the 2020 gain law, dead band, velocity term, clamping and bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from solver_cases import TASK, arm_stack, make_state

import robots.baxter as baxter
from taskctl.solution import Status
from taskctl.solvers import JacobianTranspose
from taskctl.stack import Stack
from tasks import FramePose, JointVelocityLimits, MinJointVelocity


def _offset_target(stack, model, dp, rotation=None) -> None:
    rotation = np.eye(3) if rotation is None else rotation
    pose = model.frame_pose("left_gripper")
    stack.task(TASK).set_target(pin.SE3(rotation @ pose.rotation, pose.translation + np.asarray(dp)))


def test_matches_the_2020_law() -> None:
    # sofar §3.14: at dt = 0.01 the command is 2000‖η‖·J_Lᵀη + 200‖ρ‖·J_Aᵀρ.
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [0.004, -0.003, 0.002], pin.exp3(np.array([0.0, 0.01, -0.005])))
    state = make_state(model, q0)
    error = stack.task(TASK).error(model)
    J = model.frame_jacobian("left_gripper")
    eta, rho = error[:3], error[3:]
    expected = 2000 * np.linalg.norm(eta) * J[:3].T @ eta + 200 * np.linalg.norm(rho) * J[3:].T @ rho
    solution = JacobianTranspose(stack).solve(state)
    assert solution.status is Status.OK and solution.solver == "jtranspose"
    np.testing.assert_allclose(solution.qdot, expected, atol=1e-12)
    assert error @ (J @ solution.qdot) > 0  # a descent direction: it moves the robot toward the target (B12)


def test_gains_scale_with_the_period_and_weights() -> None:
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [0.002, 0.0, 0.0])
    base = JacobianTranspose(stack).solve(make_state(model, q0, dt=0.01)).qdot
    slower = JacobianTranspose(stack).solve(make_state(model, q0, dt=0.02)).qdot
    doubled = JacobianTranspose(stack, weights=[40, 40, 40, 4, 4, 4]).solve(make_state(model, q0)).qdot
    np.testing.assert_allclose(slower, base / 2, atol=1e-12)
    np.testing.assert_allclose(doubled, 2 * base, atol=1e-12)


def test_dead_band_and_velocity_term() -> None:
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [5e-5, 0.0, 0.0])
    qdot_prev = np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    state = make_state(model, q0, qdot_prev=qdot_prev)
    assert np.all(JacobianTranspose(stack).solve(state).qdot == 0.0)
    # ė = v_ref − J·q̇_prev = −J·q̇_prev (target at rest): the velocity term brakes the previous motion
    with_velocity = JacobianTranspose(stack, velocity_weights=[5.0] * 6).solve(state).qdot
    J = model.frame_jacobian("left_gripper")
    v_err = -J @ qdot_prev
    expected = 5 * (
        np.linalg.norm(v_err[:3]) * J[:3].T @ v_err[:3] + np.linalg.norm(v_err[3:]) * J[3:].T @ v_err[3:]
    )
    np.testing.assert_allclose(with_velocity, expected / 0.01, atol=1e-12)
    assert with_velocity @ qdot_prev < 0


def test_large_error_is_clamped_to_the_hard_bounds() -> None:
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [0.3, -0.3, 0.2])
    state = make_state(model, q0)
    lower, upper = stack.bounds(state)
    qdot = JacobianTranspose(stack).solve(state).qdot
    assert np.all(qdot >= lower) and np.all(qdot <= upper)
    assert np.any((qdot == upper) | (qdot == lower))


def test_bad_input_and_configuration() -> None:
    model, q0, stack = arm_stack()
    nan_state = make_state(model, q0)
    nan_state.qdot_prev = np.full(7, np.nan)
    failed = JacobianTranspose(stack).solve(nan_state)
    assert failed.status is Status.FAILED and np.all(failed.qdot == 0)
    position_only = FramePose("left_gripper", mask="position")
    position_only.set_target_from_model(model)
    failed = JacobianTranspose(Stack([[position_only]])).solve(make_state(model, q0))
    assert failed.status is Status.FAILED and "6-D pose task" in failed.message
    with pytest.raises(ValueError, match="six finite"):
        JacobianTranspose(stack, weights=[1, 2, 3])
    with pytest.raises(ValueError, match="no pose-tracking task"):
        JacobianTranspose(Stack([[MinJointVelocity()]]))


def test_zero_pose_singularity_gives_a_finite_command() -> None:
    model = baxter.load("left")
    task = FramePose("left_gripper")
    state = make_state(model, np.zeros(7))
    task.set_target(pin.SE3(np.eye(3), np.array([0.5, 1.5, 0.2])))
    solution = JacobianTranspose(Stack([[task]], limits=[JointVelocityLimits()])).solve(state)
    assert solution.ok and np.all(np.abs(solution.qdot) <= model.v_max)
