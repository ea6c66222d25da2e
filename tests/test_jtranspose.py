"""Jacobian transpose: Buss's optimal step (the default), the 2020 error-norm law, dead band, velocity term,
clamping and bad input."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import pytest
from solver_cases import FRAME, TASK, arm_stack, make_state

import robots.baxter as baxter
from taskctl.solution import Status
from taskctl.solvers import JacobianTranspose
from taskctl.solvers.jtranspose import WP_2020, WP_BUSS, buss_step
from taskctl.stack import Stack
from taskctl.task import PoseTask, Rows, State
from tasks import FramePose, JointVelocityLimits, MinJointVelocity, standard_stack

LAWS = ["buss", "norm"]
#: A small pose error: translation [m] and rotation vector [rad] of the target from the current pose.
SMALL_DP, SMALL_ROTATION = [0.004, -0.003, 0.002], np.array([0.0, 0.01, -0.005])


def _offset_target(stack, model, dp, rotation=None, frame: str = FRAME) -> None:
    rotation = np.eye(3) if rotation is None else rotation
    pose = model.frame_pose(frame)
    stack.task(f"FramePose[{frame}]").set_target(
        pin.SE3(rotation @ pose.rotation, pose.translation + np.asarray(dp))
    )


def _weighted_residuals(jacobians, errors, weights, direction, alphas: np.ndarray) -> np.ndarray:
    """``Σ‖e_i − α·J_i·d‖²_W`` for each α of ``alphas``, evaluated as it reads (no expansion)."""
    total = np.zeros(len(alphas))
    for J, e in zip(jacobians, errors, strict=True):
        left = e[:, None] - np.outer(J @ direction, alphas)
        total += np.sum(weights[:, None] * left**2, axis=0)
    return total


def _brute_force_alpha(jacobians, errors, weights, direction) -> float:
    """The α ≥ 0 minimising the linearised residual on a grid over [0, 1/σ_min(W^½·J)²] (which bounds the
    optimum along a direction in the row space of ``W^½·J``), refined twice around the best point."""
    stacked = np.vstack([np.sqrt(weights)[:, None] * J for J in jacobians])
    lo, hi = 0.0, 1.0 / np.linalg.svd(stacked, compute_uv=False).min() ** 2
    for _ in range(3):
        grid = np.linspace(lo, hi, 10_001)
        best = float(grid[np.argmin(_weighted_residuals(jacobians, errors, weights, direction, grid))])
        spacing = grid[1] - grid[0]
        lo, hi = max(best - spacing, 0.0), best + spacing
    return best


@pytest.mark.parametrize("frames", [(FRAME,), (FRAME, "left_upper_forearm")])
def test_buss_step_is_the_minimiser_of_the_linearised_residual(frames) -> None:
    # One task, and two tasks in the same level: the line search runs over their stacked errors.
    model = baxter.load("left")
    q0 = baxter.neutral("left")
    stack = standard_stack(model, frame=list(frames), q_posture=q0)
    model.update(q0)
    for frame in frames:
        _offset_target(stack, model, SMALL_DP, pin.exp3(SMALL_ROTATION), frame)
    state = make_state(model, q0)
    weights = np.asarray(WP_BUSS)
    jacobians = [model.frame_jacobian(frame) for frame in frames]
    errors = [stack.task(f"FramePose[{frame}]").error(model) for frame in frames]
    direction = sum(J.T @ (weights * e) for J, e in zip(jacobians, errors, strict=True))
    alpha = _brute_force_alpha(jacobians, errors, weights, direction)
    moved = [J @ direction for J in jacobians]  # J_i·d
    closed_form = sum(e @ (weights * v) for e, v in zip(errors, moved, strict=True)) / sum(
        v @ (weights * v) for v in moved
    )
    assert alpha > 0 and closed_form == pytest.approx(alpha, rel=1e-6)

    full = JacobianTranspose(stack, step=1.0).solve(state)
    lower, upper = stack.bounds(state)
    assert full.ok and np.all(full.qdot > lower) and np.all(full.qdot < upper)  # not clamped
    np.testing.assert_allclose(full.qdot * state.dt, alpha * direction, rtol=1e-6, atol=1e-12)
    default = JacobianTranspose(stack).solve(state)
    np.testing.assert_allclose(default.qdot, 0.8 * full.qdot, rtol=1e-12)

    # One step reduces the linearised error by (2β − β²)·α·⟨e, J·d⟩_W, and the true error too (it is small).
    before = _weighted_residuals(jacobians, errors, weights, direction, np.array([0.0]))[0]
    decrease = alpha * (direction @ direction)
    for beta, solution in ((1.0, full), (0.8, default)):
        step = solution.qdot * state.dt
        after = _weighted_residuals(jacobians, errors, weights, step, np.array([1.0]))[0]
        assert after == pytest.approx(before - (2 * beta - beta**2) * decrease, rel=1e-5)
        assert after < 0.6 * before
        model.update(q0 + step)
        true_errors = [stack.task(f"FramePose[{frame}]").error(model) for frame in frames]
        assert sum(e @ (weights * e) for e in true_errors) < 0.6 * before


def test_buss_step_is_buss_formula_for_unit_weights_and_scale_free() -> None:
    # W = I, one task: α·d = ⟨e, JJᵀe⟩/‖JJᵀe‖²·Jᵀe; α·d is linear in e and blind to a uniform scale of W.
    rng = np.random.default_rng(3)
    J, e, weights = rng.normal(size=(6, 7)), rng.normal(size=6), rng.uniform(0.5, 4.0, 6)
    g = J @ J.T @ e
    np.testing.assert_allclose(buss_step([J], [e], np.ones(6)), (e @ g) / (g @ g) * J.T @ e, rtol=1e-12)
    np.testing.assert_allclose(buss_step([J], [2 * e], weights), 2 * buss_step([J], [e], weights), rtol=1e-12)
    np.testing.assert_allclose(buss_step([J], [e], 7 * weights), buss_step([J], [e], weights), rtol=1e-12)
    assert np.all(buss_step([J], [np.zeros(6)], weights) == 0)
    assert np.all(buss_step([np.zeros((6, 7))], [e], weights) == 0)  # J·d = 0: zero, not NaN


def test_matches_the_2020_law() -> None:
    # sofar §3.14: at dt = 0.01 the command is 2000‖η‖·J_Lᵀη + 200‖ρ‖·J_Aᵀρ.
    model, q0, stack = arm_stack()
    _offset_target(stack, model, SMALL_DP, pin.exp3(SMALL_ROTATION))
    state = make_state(model, q0)
    error = stack.task(TASK).error(model)
    J = model.frame_jacobian("left_gripper")
    eta, rho = error[:3], error[3:]
    expected = 2000 * np.linalg.norm(eta) * J[:3].T @ eta + 200 * np.linalg.norm(rho) * J[3:].T @ rho
    solution = JacobianTranspose(stack, law="norm").solve(state)
    assert solution.status is Status.OK and solution.solver == "jtranspose"
    np.testing.assert_allclose(solution.qdot, expected, atol=1e-12)
    assert error @ (J @ solution.qdot) > 0  # a descent direction: it moves the robot toward the target (B12)


@pytest.mark.parametrize(("law", "factor"), [("norm", 2.0), ("buss", 1.0)])
def test_gains_scale_with_the_period_and_weights(law: str, factor: float) -> None:
    # Doubling every weight doubles the 2020 command; Buss's step depends only on the weights' ratios.
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [0.002, 0.0, 0.0])
    base = JacobianTranspose(stack, law=law, weights=WP_2020)
    doubled = JacobianTranspose(stack, law=law, weights=2 * np.asarray(WP_2020))
    qdot = base.solve(make_state(model, q0, dt=0.01)).qdot
    np.testing.assert_allclose(base.solve(make_state(model, q0, dt=0.02)).qdot, qdot / 2, atol=1e-12)
    np.testing.assert_allclose(doubled.solve(make_state(model, q0)).qdot, factor * qdot, atol=1e-12)


@pytest.mark.parametrize("law", LAWS)
def test_dead_band_and_velocity_term(law: str) -> None:
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [5e-5, 0.0, 0.0])
    qdot_prev = np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    state = make_state(model, q0, qdot_prev=qdot_prev)
    assert np.all(JacobianTranspose(stack, law=law).solve(state).qdot == 0.0)
    # ė = v_ref − J·q̇_prev = −J·q̇_prev (target at rest): the velocity term brakes the previous motion
    with_velocity = JacobianTranspose(stack, law=law, velocity_weights=[5.0] * 6).solve(state).qdot
    J = model.frame_jacobian("left_gripper")
    v_err = -J @ qdot_prev
    expected = 5 * (
        np.linalg.norm(v_err[:3]) * J[:3].T @ v_err[:3] + np.linalg.norm(v_err[3:]) * J[3:].T @ v_err[3:]
    )
    np.testing.assert_allclose(with_velocity, expected / 0.01, atol=1e-12)
    assert with_velocity @ qdot_prev < 0


@pytest.mark.parametrize("law", LAWS)
def test_large_error_is_clamped_to_the_hard_bounds(law: str) -> None:
    model, q0, stack = arm_stack()
    _offset_target(stack, model, [0.3, -0.3, 0.2])
    state = make_state(model, q0)
    lower, upper = stack.bounds(state)
    qdot = JacobianTranspose(stack, law=law).solve(state).qdot
    assert np.all(qdot >= lower) and np.all(qdot <= upper)
    assert np.any((qdot == upper) | (qdot == lower))


@dataclass
class ZeroJacobianPose(PoseTask):
    """A pose task with a given error and an all-zero Jacobian (no joint moves the frame)."""

    frame: str = "left_gripper"
    offset: np.ndarray = field(default_factory=lambda: np.full(6, 0.01))

    def rows(self, state: State) -> Rows:
        J = np.zeros((6, state.model.nq))
        return Rows.equality(J, self.offset, error=self.offset, jacobian=J, feedforward=np.zeros(6))


@pytest.mark.parametrize("law", LAWS)
def test_bad_input_fails_cleanly(law: str) -> None:
    model, q0, stack = arm_stack()
    _offset_target(stack, model, SMALL_DP)
    solver = JacobianTranspose(stack, law=law)
    for label in ("q", "qdot_prev"):
        state = make_state(model, q0)
        setattr(state, label, np.full(7, np.nan))
        failed = solver.solve(state)
        assert failed.status is Status.FAILED and label in failed.message and np.all(failed.qdot == 0)
    zero = ZeroJacobianPose()
    failed = JacobianTranspose(Stack([[zero]]), law=law).solve(make_state(model, q0))
    assert failed.status is Status.FAILED and "no descent direction" in failed.message
    assert np.all(failed.qdot == 0)
    zero.offset = np.full(6, 1e-5)  # within the dead band: on target, nothing to do
    on_target = JacobianTranspose(Stack([[zero]]), law=law).solve(make_state(model, q0))
    assert on_target.ok and np.all(on_target.qdot == 0)


def test_bad_configuration() -> None:
    model, q0, stack = arm_stack()
    position_only = FramePose("left_gripper", mask="position")
    position_only.set_target_from_model(model)
    with pytest.raises(ValueError, match="cannot honour FramePose.left_gripper.: it follows 6-D pose tasks"):
        JacobianTranspose(Stack([[position_only]]))
    with pytest.raises(ValueError, match="six finite"):
        JacobianTranspose(stack, weights=[1, 2, 3])
    with pytest.raises(ValueError, match="not all be zero"):
        JacobianTranspose(stack, weights=[0] * 6)
    with pytest.raises(ValueError, match="law must be one of buss, norm"):
        JacobianTranspose(stack, law="newton")
    for step in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="step must be in"):
            JacobianTranspose(stack, step=step)
    with pytest.raises(ValueError, match="no pose task"):
        JacobianTranspose(Stack([[MinJointVelocity()]]))


@pytest.mark.parametrize("law", LAWS)
def test_zero_pose_singularity_gives_a_finite_command(law: str) -> None:
    model = baxter.load("left")
    task = FramePose("left_gripper")
    state = make_state(model, np.zeros(7))
    task.set_target(pin.SE3(np.eye(3), np.array([0.5, 1.5, 0.2])))
    solution = JacobianTranspose(Stack([[task]], limits=[JointVelocityLimits()]), law=law).solve(state)
    assert solution.ok and np.all(np.abs(solution.qdot) <= model.v_max)
