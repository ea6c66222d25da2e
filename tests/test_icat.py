"""iCAT: the recursion on raw matrices against sofar reference values and the classical null-space solution,
and the ICAT solver on Baxter stacks (priorities, hard bounds, reports, bad input)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from solver_cases import TASK, FixedRows, arm_stack, make_state

import robots.baxter as baxter
from robots.baxter import dh
from taskctl.solution import Status
from taskctl.solvers import DEFAULT, ICAT, SOFAR_2020, Regularization, icat_level
from taskctl.solvers.icat import IcatLevel
from taskctl.stack import Stack
from taskctl.task import Rows, State
from tasks import FramePose, JointLimitTask, JointVelocityLimits

# sofar §6.3: the "fixed" (V·P·Vᵀ) CLIK1 step at q = 0 for this twist, 2020 constants, limit set "sofar".
TWIST_2020 = np.array([-0.000529, 0.387769, 0.0, 0.0, 0.0, 0.20016])
QDOT1_FIXED = np.array([0.275135, 9.3e-5, 0.007465, -8.5e-6, -0.002095, -1.1e-4, -0.003481])


def clik1_step(J: np.ndarray, xdot: np.ndarray, regularization: Regularization = SOFAR_2020) -> np.ndarray:
    """Safety level (inactive at q = 0: zero activations) then the tracking level (A = I)."""
    rho, Q = icat_level(np.zeros(7), None, np.eye(7), np.zeros(7), np.zeros(7), regularization)
    rho, _ = icat_level(rho, Q, J, np.ones(6), xdot, regularization)
    return rho


def test_single_step_at_zero_pose_on_the_dh_model() -> None:
    qdot = clik1_step(dh.jacobian(np.zeros(7)), TWIST_2020)
    np.testing.assert_allclose(qdot, QDOT1_FIXED, atol=1e-6)


def test_single_step_at_zero_pose_on_the_baxter_model() -> None:
    # The same step on the MJCF model: the Jacobian moved to the DH end-effector point (0.019 m short of the
    # gripper), the twist rotated into the world frame. The DH upper arm is 7e-5 m shorter than the URDF's,
    # which moves q̇1 by 8e-6 (at the gripper point itself the regularization differs: q̇1 = 0.27493).
    model = baxter.load("left", limits="sofar")
    model.update(np.zeros(7))
    gripper = model.frame_pose("left_gripper")
    ee = gripper * dh.DH_EE_IN_GRIPPER
    J = model.frame_jacobian("left_gripper").copy()
    J[:3] -= np.cross(ee.translation - gripper.translation, J[3:].T).T
    R = dh.DH_BASE_IN_WORLD.rotation
    qdot = clik1_step(J, np.concatenate([R @ TWIST_2020[:3], R @ TWIST_2020[3:]]))
    np.testing.assert_allclose(qdot, QDOT1_FIXED, atol=1e-4)


def test_half_circle_twist_is_resolved_by_joint_one() -> None:
    # sofar §7: at q = (0.6, 0, …, 0) joint 1 at 0.3 rad/s moves the DH end effector by
    # (−0.1992, 0.29116, 0, 0, 0, 0.3). The stretched arm is near-singular, so the bell damping lets joints
    # 3, 5, 7 (almost coaxial there) take a few mrad/s with the 2020 constants; the twist is kept to 0.1 %.
    q = np.zeros(7)
    q[0] = 0.6
    J = dh.jacobian(q)
    xdot = 0.3 * J[:, 0]
    np.testing.assert_allclose(xdot, [-0.1992, 0.29116, 0, 0, 0, 0.3], atol=1e-4)
    qdot = clik1_step(J, xdot)
    np.testing.assert_allclose(qdot, [0.3, 0, 0, 0, 0, 0, 0], atol=1e-2)
    assert np.linalg.norm(J @ qdot - xdot) < 1e-3 * np.linalg.norm(xdot)
    # the default amplitude (1e−4 instead of 1) damps 40× less: joint 1 alone to 2e−4 rad/s
    qdot = clik1_step(J, xdot, DEFAULT)
    np.testing.assert_allclose(qdot, [0.3, 0, 0, 0, 0, 0, 0], atol=2e-4)
    assert np.linalg.norm(J @ qdot - xdot) < 1e-4 * np.linalg.norm(xdot)


def test_joint_limit_level_reference_values() -> None:
    # sofar §3.10: a1 = 0.77188, ṙ1 = −4.781 → partial q̇1 = a1²·ṙ1 = −2.84852 (the bell underflows at a1).
    activation = np.zeros(7)
    activation[0] = 0.77188
    rate = np.zeros(7)
    rate[0] = -4.781
    rho, Q = icat_level(np.zeros(7), None, np.eye(7), activation, rate)
    np.testing.assert_allclose(rho, [-2.84852, 0, 0, 0, 0, 0, 0], atol=1e-5)
    np.testing.assert_allclose(np.diag(Q), [1 - 0.77188] + [1.0] * 6, atol=1e-12)


def test_two_levels_match_the_null_space_solution() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        J1, J2 = rng.normal(size=(3, 7)), rng.normal(size=(3, 7))
        x1, x2 = rng.normal(size=3), rng.normal(size=3)
        rho, Q = icat_level(np.zeros(7), None, J1, np.ones(3), x1)
        rho, _ = icat_level(rho, Q, J2, np.ones(3), x2)
        J1_pinv = np.linalg.pinv(J1)
        N1 = np.eye(7) - J1_pinv @ J1
        expected = J1_pinv @ x1 + np.linalg.pinv(J2 @ N1) @ (x2 - J2 @ J1_pinv @ x1)
        np.testing.assert_allclose(rho, expected, atol=1e-8)
        np.testing.assert_allclose(J1 @ rho, x1, atol=1e-8)


def test_conflicting_lower_level_cannot_disturb_a_higher_one() -> None:
    J = np.eye(7)[:2]
    rho, Q = icat_level(np.zeros(7), None, J, np.ones(2), np.array([0.3, -0.2]))
    rho, _ = icat_level(rho, Q, np.eye(7), np.ones(7), np.ones(7))  # asks every joint for 1 rad/s
    np.testing.assert_allclose(rho, [0.3, -0.2, 1, 1, 1, 1, 1], atol=1e-12)


def test_joint_limit_task_enters_through_activation_and_reference() -> None:
    model = baxter.load("left", limits="sofar")
    q = np.array([1.65, -0.4, 0.2, 0.8, -0.3, 0.6, 0.1])
    state = make_state(model, q)
    task = JointLimitTask()
    rows = task.rows(state)
    assert rows.activation[0] == pytest.approx(0.77188, abs=1e-5)
    solution = ICAT(Stack([[task]])).solve(state)
    assert solution.ok
    np.testing.assert_allclose(solution.qdot, rows.activation**2 * rows.reference, atol=1e-12)


@pytest.fixture
def arm():
    model, q0, stack = arm_stack()
    return model, q0, stack, stack.task(TASK)


def test_reachable_twist_is_met_exactly_and_reported(arm) -> None:
    model, q0, stack, task = arm
    model.update(q0)
    target = model.frame_pose("left_gripper")
    task.set_target(pin.SE3(target.rotation, target.translation + [0.01, -0.005, 0.004]))
    state = make_state(model, q0)
    solution = ICAT(stack).solve(state)
    assert solution.status is Status.OK and solution.solver == "icat"
    rows = task.rows(state)
    np.testing.assert_allclose(rows.A @ solution.qdot, rows.reference, atol=1e-6)
    assert len(solution.levels) == 3 and solution.levels[1].residual < 1e-10
    assert solution.levels[2].residual > 0  # the optimization level gives way to the tracking level


def test_command_is_clamped_to_the_hard_bounds(arm) -> None:
    model, q0, stack, task = arm
    model.update(q0)
    far = model.frame_pose("left_gripper")
    task.set_target(pin.SE3(far.rotation, far.translation + [0.3, 0.3, -0.3]))
    state = make_state(model, q0)
    solution = ICAT(stack).solve(state)
    lower, upper = stack.bounds(state)
    assert solution.ok
    assert np.all(solution.qdot >= lower) and np.all(solution.qdot <= upper)
    assert np.any(np.isclose(solution.qdot, upper) | np.isclose(solution.qdot, lower))


def test_bad_input_gives_a_failed_solution() -> None:
    model = baxter.load("left")
    q0 = baxter.neutral("left")
    nan_rows = FixedRows(A=np.eye(7), b=np.full(7, np.nan))
    wrong_shape = FixedRows(A=np.eye(6), b=np.zeros(6))
    rest = FixedRows(A=np.eye(7), b=np.zeros(7))
    for stack, state in [
        (Stack([[nan_rows]]), make_state(model, q0)),
        (Stack([[wrong_shape]]), make_state(model, q0)),
        (Stack([[rest]]), State(model, np.full(7, np.nan), np.zeros(7), 0.01)),
        (Stack([[rest]]), make_state(model, q0, dt=0.0)),
    ]:
        solution = ICAT(stack).solve(state)
        assert solution.status is Status.FAILED and solution.message
        np.testing.assert_array_equal(solution.qdot, np.zeros(7))


def test_singular_jacobian_gives_a_finite_bounded_command() -> None:
    model = baxter.load("left")
    zero_task = FixedRows(A=np.zeros((6, 7)), b=np.ones(6))
    solution = ICAT(Stack([[zero_task]], limits=[JointVelocityLimits()])).solve(
        make_state(model, np.zeros(7))
    )
    assert solution.ok
    np.testing.assert_array_equal(solution.qdot, np.zeros(7))
    stretched = FramePose("left_gripper")  # the zero pose is a near-singular, stretched arm
    state = make_state(model, np.zeros(7))
    stretched.set_target(pin.SE3(np.eye(3), np.array([0.9, 1.2, 0.3])))
    solution = ICAT(Stack([[stretched]], limits=[JointVelocityLimits()])).solve(state)
    assert solution.ok and np.all(np.abs(solution.qdot) <= model.v_max)


def test_invalid_levels_are_rejected(arm) -> None:
    with pytest.raises(ValueError, match="every level"):
        ICAT(arm[2], levels=[[]])


def test_level_report_measures_excess_and_active_rows() -> None:
    rows = IcatLevel(
        A=np.eye(3),
        lower=np.array([0.0, -np.inf, 1.0]),
        upper=np.array([0.0, 2.0, np.inf]),
        activation=np.ones(3),
        reference=np.zeros(3),
        weight=np.array([4.0, 1.0, 1.0]),
    )
    residual, slack, active = rows.evaluate(np.array([0.5, 2.0, 3.0]))
    # row 0 (equality) misses by 0.5 with weight 4; row 1 sits on its upper bound; row 2 is inside
    assert residual == pytest.approx(4 * 0.25) and slack == pytest.approx(0.5) and active == 1


def test_small_joint_limit_activations_fade_out_of_the_safety_level() -> None:
    # sofar §7 (limit set "sofar"): a = 0.000987 at q4 = QMAX4 − 0.098, a = 0.000484 at q6 = QMAX6 − 0.0986.
    model = baxter.load("left", limits="sofar")
    q = np.zeros(7)
    q[3], q[5] = model.q_max[3] - 0.098, model.q_max[5] - 0.0986
    state = make_state(model, q)
    task = JointLimitTask()
    rows = task.rows(state)
    np.testing.assert_allclose(rows.activation[[3, 5]], [0.000987, 0.000484], rtol=2e-3)
    # the safety level alone gives ρ₁ = X#·X#·ṙ with X# = diag(a² / (a + p(a))) (2020 constants)
    solution = ICAT(Stack([[task]]), regularization=SOFAR_2020).solve(state)
    a = rows.activation
    gain = a**2 / (a + SOFAR_2020.amplitude * np.exp(-SOFAR_2020.beta * a**2))
    np.testing.assert_allclose(solution.qdot, gain**2 * rows.reference, atol=1e-15)
    assert np.all(np.abs(solution.qdot) < 1e-9)  # a band barely entered does not jerk the arm


@pytest.mark.parametrize("side", ["world", "tool"])
def test_orientation_error_turns_the_gripper_toward_the_target(side: str, arm) -> None:
    # sofar §7: R_g = Rz(0.1)·R_e gives ρ = (0, 0, 0.1); R_g = R_e·Rz(0.1) gives ρ = R_e·(0, 0, 0.1).
    model, q0, stack, task = arm
    state = make_state(model, q0)
    pose = model.frame_pose("left_gripper")
    turn = pin.exp3(np.array([0.0, 0.0, 0.1]))
    rotation = turn @ pose.rotation if side == "world" else pose.rotation @ turn
    task.set_target(pin.SE3(rotation, pose.translation))
    rho = task.error(model)[3:]
    expected = [0, 0, 0.1] if side == "world" else pose.rotation @ [0, 0, 0.1]
    np.testing.assert_allclose(rho, expected, atol=1e-12)
    solution = ICAT(stack).solve(state)
    twist = model.frame_jacobian("left_gripper") @ solution.qdot
    np.testing.assert_allclose(twist[3:] / np.linalg.norm(twist[3:]), rho / 0.1, atol=1e-6)
    assert np.linalg.norm(twist[:3]) < 1e-6


def test_row_weights_scale_rows_and_rates_by_their_square_root() -> None:
    rng = np.random.default_rng(3)
    J1, J2 = rng.normal(size=(3, 7)), rng.normal(size=(4, 7))
    x1, x2, w1, w2 = rng.normal(size=3), rng.normal(size=4), rng.uniform(0.1, 4, 3), rng.uniform(0.1, 4, 4)
    a1, a2 = rng.uniform(0.2, 1, 3), rng.uniform(0.2, 1, 4)
    rho, Q = icat_level(np.zeros(7), None, J1, a1, x1, weight=w1)
    rho, Q = icat_level(rho, Q, J2, a2, x2, weight=w2)
    s1, s2 = np.sqrt(w1), np.sqrt(w2)
    rho_ref, Q_ref = icat_level(np.zeros(7), None, s1[:, None] * J1, a1, s1 * x1)
    rho_ref, Q_ref = icat_level(rho_ref, Q_ref, s2[:, None] * J2, a2, s2 * x2)
    np.testing.assert_allclose(rho, rho_ref, atol=1e-12)
    np.testing.assert_allclose(Q, Q_ref, atol=1e-12)


def test_non_finite_activations_or_matrices_are_rejected() -> None:
    model = baxter.load("left")
    state = make_state(model, baxter.neutral("left"))

    class NanActivation(FixedRows):
        def rows(self, state: State) -> Rows:
            return Rows(self.A, self.b, self.b, np.full(7, np.nan), self.b)

    solution = ICAT(Stack([[NanActivation()]])).solve(state)
    assert (
        solution.status is Status.FAILED and "NanActivation: activation must be 7 finite" in solution.message
    )
    with pytest.raises(np.linalg.LinAlgError):
        icat_level(np.zeros(7), None, np.full((2, 7), np.inf), np.ones(2), np.zeros(2))


def test_level_reports_are_those_of_their_own_solve(arm) -> None:
    model, q0, stack, task = arm
    solver = ICAT(stack)
    first = solver.solve(make_state(model, q0))
    residuals = [report.residual for report in first.levels]
    task.set_target(pin.SE3(np.eye(3), np.array([0.9, 0.4, 0.3])))  # far away: a large residual
    second = solver.solve(make_state(model, q0))
    assert second.levels[1].residual > 1e-6
    assert [report.residual for report in first.levels] == residuals
    rows = task.rows(make_state(model, q0))
    expected = np.sum((rows.A @ second.qdot - rows.reference) ** 2)
    assert second.levels[1].residual == pytest.approx(expected, rel=1e-9)


def test_only_rows_left_to_the_solver_are_enforced() -> None:
    # a row without its own activation is enforced at the bound that the command crosses; a task's own
    # activation (its iCAT law) is followed as given
    model = baxter.load("left")
    state = make_state(model, baxter.neutral("left"))
    A = np.eye(7)[:1]

    class Left(FixedRows):
        def rows(self, state: State) -> Rows:
            return Rows.inequality(A, -np.inf, 0.1)

    class Own(FixedRows):
        def rows(self, state: State) -> Rows:
            return Rows(A, np.array([-np.inf]), np.array([0.1]), np.zeros(1), np.zeros(1))

    push = FixedRows(name="push", A=A, b=np.array([0.5]))  # asks s0 for 0.5 rad/s
    held = ICAT(Stack([[Left(name="left")], [push]])).solve(state)
    assert held.ok and held.qdot[0] == pytest.approx(0.1, abs=1e-9)
    free = ICAT(Stack([[Own(name="own")], [push]])).solve(state)
    assert free.ok and free.qdot[0] == pytest.approx(0.5, abs=1e-6)  # its activation 0: not blended in
    level = IcatLevel.of([(Left(name="left"), 1.0)], state)
    assert not level.activation.any() and level.enforce(np.full(7, 0.5))
    assert level.activation[0] == 1.0 and level.reference[0] == 0.1 and not level.enforce(np.full(7, 0.5))
