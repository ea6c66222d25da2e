"""The control step (taskctl.controller): timing, integration, saturation, failures, and properties."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robots import baxter
from taskctl import HQP, Rows, Solution, Solver, Stack, State, Status, Task
from taskctl.controller import Controller
from taskctl.solution import LevelReport
from tasks import standard_stack
from tasks.optimization import MinJointVelocity, Posture
from tasks.safety import JointPositionLimits, JointVelocityLimits
from tasks.tracking import FramePose

ARM = baxter.load("left")
FRAME = "FramePose[left_gripper]"
Q0 = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])

settings.register_profile(
    "controller-properties", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
PROPERTIES = settings.get_profile("controller-properties")


class ConstantSolver(Solver):
    """Returns a fixed command (or fails), and records the states it saw."""

    name = "constant"

    def __init__(self, stack: Stack, qdot: np.ndarray, ok: bool = True) -> None:
        super().__init__(stack)
        self.qdot, self.fail = qdot, not ok
        self.states: list[State] = []
        self.resets = 0

    def solve(self, state: State) -> Solution:
        self.states.append(state)
        if self.fail:
            return Solution.failed(state.model.nq, self.name, "told to fail")
        return Solution(self.qdot.copy(), Status.OK, self.name)

    def reset(self) -> None:
        self.resets += 1


def holding_stack(q: np.ndarray = Q0) -> Stack:
    stack = standard_stack(ARM)
    ARM.update(q)
    stack.task(FRAME).set_target_from_model(ARM)
    return stack


def test_trapezoid_is_euler_first_then_averaged_and_reset_rearms_euler() -> None:
    # B17: the 2020 integrator kept the stale previous velocity and skipped the Euler step after a reset.
    qdot = np.full(7, 0.1)
    solver = ConstantSolver(holding_stack(), qdot)
    controller = Controller(solver.stack, solver, ARM, dt_nominal=0.01, integration="trapezoid")
    first = controller.step(Q0, 5.0)
    np.testing.assert_allclose(first.q_next, Q0 + 0.01 * qdot)
    solver.qdot = np.full(7, 0.3)
    second = controller.step(Q0, 5.02)
    assert second.dt == pytest.approx(0.02)
    np.testing.assert_allclose(second.q_next, Q0 + 0.02 * 0.5 * (0.1 + 0.3))
    np.testing.assert_allclose(solver.states[1].qdot_prev, qdot)
    controller.reset()
    assert solver.resets == 1
    third = controller.step(Q0, 7.0)  # Euler again, nominal dt, no stale velocity
    assert third.dt == 0.01
    np.testing.assert_allclose(third.q_next, Q0 + 0.01 * 0.3)
    np.testing.assert_array_equal(solver.states[2].qdot_prev, np.zeros(7))


def test_euler_integrates_the_held_command_exactly() -> None:
    solver = ConstantSolver(holding_stack(), np.full(7, 0.1))
    controller = Controller(solver.stack, solver, ARM, dt_nominal=0.01)
    assert controller.integration == "euler"
    controller.step(Q0, 5.0)
    solver.qdot = np.full(7, 0.3)
    step = controller.step(Q0, 5.02)
    np.testing.assert_allclose(step.q_next, Q0 + 0.02 * 0.3)
    np.testing.assert_allclose(solver.states[1].qdot_prev, np.full(7, 0.1))


def test_unknown_integration_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="euler, trapezoid"):
        Controller(holding_stack(), None, ARM, integration="rk4")


@pytest.mark.parametrize("t", [np.int64(2), np.float32(2.0), np.float64(2.0), 2, 2.0])
def test_numpy_and_python_scalars_are_times(t) -> None:
    controller = Controller(holding_stack(), ConstantSolver(holding_stack(), np.zeros(7)), ARM)
    controller.step(Q0, np.int64(0))
    step = controller.step(Q0, t)
    assert step.dt == pytest.approx(0.1)  # 2 s after 0 s: bounded to dt_max
    assert isinstance(solver_time := controller._t_prev, float) and solver_time == 2.0


@pytest.mark.parametrize("t", [True, "1.0", None, np.array([1.0]), 1j])
def test_non_numbers_are_refused_as_times_with_their_type(t) -> None:
    controller = Controller(holding_stack(), None, ARM)
    with pytest.raises(ValueError, match=f"real number of seconds, got {type(t).__name__}"):
        controller.step(Q0, t)


def test_warm_up_leaves_the_controller_as_a_fresh_one() -> None:
    stack = holding_stack()
    controller = Controller(stack, HQP(stack), ARM)
    warm = controller.warm_up(Q0 + 0.01)
    assert warm.ok and controller.steps == 0 and controller.failures == 0
    fresh_stack = holding_stack()
    fresh = Controller(fresh_stack, HQP(fresh_stack), ARM)
    for t in (3.0, 3.01):
        a, b = controller.step(Q0, t), fresh.step(Q0, t)
        assert a.dt == b.dt
        np.testing.assert_allclose(a.q_next, b.q_next, atol=1e-12)


def test_dt_is_measured_and_bounded() -> None:
    solver = ConstantSolver(holding_stack(), np.zeros(7))
    controller = Controller(solver.stack, solver, ARM, dt_nominal=0.01, dt_min=1e-3, dt_max=0.05)
    assert controller.step(Q0, 1.0).dt == 0.01
    assert controller.step(Q0, 1.0).dt == 1e-3  # same time stamp
    assert controller.step(Q0, 1.004).dt == pytest.approx(0.004)
    assert controller.step(Q0, 9.0).dt == 0.05  # a stall
    with pytest.raises(ValueError, match="backwards"):
        controller.step(Q0, 8.0)


@pytest.mark.parametrize(
    ("q", "t"),
    [(np.full(7, np.nan), 0.0), (np.zeros(6), 0.0), (Q0, float("nan")), (Q0, float("inf")), (Q0, "now")],
)
def test_bad_input_raises(q, t) -> None:
    controller = Controller(holding_stack(), None, ARM)
    with pytest.raises(ValueError):
        controller.step(q, t)


def test_bad_periods_are_rejected() -> None:
    with pytest.raises(ValueError):
        Controller(holding_stack(), None, ARM, dt_nominal=0.5, dt_max=0.1)


def test_a_command_outside_the_hard_bounds_is_scaled_as_a_whole_and_clamped() -> None:
    command = np.linspace(-3.0, 3.0, 7) * ARM.v_max
    solver = ConstantSolver(holding_stack(), command)
    controller = Controller(solver.stack, solver, ARM)
    step = controller.step(Q0, 0.0)  # Q0 is far from the limits: the bounds are ±v_max
    assert step.scaled and step.scale == pytest.approx(1.0 / 3.0)
    np.testing.assert_allclose(step.qdot, command / 3.0)  # the direction is the solver's
    assert np.all(np.abs(step.qdot) <= ARM.v_max * (1 + 1e-12))
    assert controller.scaled == 1
    q = ARM.q_max - 1e-3
    solver.qdot = 0.5 * ARM.v_max
    near = controller.step(q, 0.01)
    assert near.scaled  # the position limits' bounds bind near q_max
    assert np.all(near.q_next <= ARM.q_max)


def test_a_command_inside_the_bounds_is_not_touched() -> None:
    command = 0.5 * ARM.v_max
    solver = ConstantSolver(holding_stack(), command)
    controller = Controller(solver.stack, solver, ARM)
    step = controller.step(Q0, 0.0)
    assert step.scale == 1.0 and not step.scaled and controller.scaled == 0
    np.testing.assert_array_equal(step.qdot, command)


class SumAtLeast(Task):
    """``sum(qdot) >= 0.5`` rad/s: one inequality row."""

    def rows(self, state: State) -> Rows:
        n = state.model.nq
        lower = np.array([0.5])
        return Rows(np.ones((1, n)), lower, np.array([np.inf]), np.ones(1), lower.copy())


def test_a_stack_without_limits_gets_the_solvers_command_unchanged() -> None:
    # issue 17: the per-joint clip to ±v_max broke this level-0 row (solved to 0.5, commanded 0.0003).
    stack = Stack([[SumAtLeast()]])
    controller = Controller(stack, HQP(stack), ARM)
    step = controller.step(Q0, 0.0)
    assert step.ok and step.scale == 1.0
    np.testing.assert_array_equal(step.qdot, step.solution.qdot)
    assert step.qdot.sum() >= 0.5 - 1e-6  # (the level damping)


def test_a_failed_solve_holds_with_zero_velocity_and_is_counted() -> None:
    solver = ConstantSolver(holding_stack(), np.full(7, 0.2))
    controller = Controller(solver.stack, solver, ARM)
    controller.step(Q0, 0.0)
    solver.fail = True
    step = controller.step(Q0, 0.01)
    assert not step.ok and "told to fail" in step.solution.message
    np.testing.assert_array_equal(step.qdot, np.zeros(7))
    np.testing.assert_array_equal(step.q_next, Q0)
    assert controller.failures == 1 and controller.steps == 2
    solver.fail = False
    np.testing.assert_array_equal(controller.step(Q0, 0.02).q_next, Q0 + 0.01 * 0.2)


def test_every_failed_solve_is_logged_with_its_reason(caplog: pytest.LogCaptureFixture) -> None:
    solver = ConstantSolver(holding_stack(), np.zeros(7), ok=False)
    controller = Controller(solver.stack, solver, ARM)
    with caplog.at_level("WARNING", logger="taskctl.controller"):
        controller.step(Q0, 0.0)
        controller.step(Q0, 0.01)
    failed = [r for r in caplog.records if r.name == "taskctl.controller"]
    assert len(failed) == 2
    assert all("told to fail" in r.getMessage() and "constant" in r.getMessage() for r in failed)


@dataclass(eq=False)
class AbovePlane(Task):
    """Keep ``left_gripper`` above the plane ``z = height`` [m] (base frame): one inequality row."""

    height: float = 0.0

    def rows(self, state: State) -> Rows:
        J = state.model.frame_jacobian("left_gripper")[2:3].copy()
        z = state.model.frame_pose("left_gripper").translation[2]
        lower = np.array([(self.height - z) / state.dt])
        return Rows(J, lower, np.array([np.inf]), np.ones(1), lower.copy())


def lowest_height_over_plane(integration: str, speed: float = 0.3) -> float:
    """Drive the target 0.3 m down through a plane 5 cm below the gripper; the lowest gripper height above
    the plane [m] (negative: crossed)."""
    ARM.update(Q0)
    start = ARM.frame_pose("left_gripper")
    plane = start.translation[2] - 0.05
    stack = Stack(
        [[AbovePlane(height=plane)], [FramePose("left_gripper")], [Posture(Q0)]],
        limits=[JointPositionLimits(), JointVelocityLimits()],
    )
    controller = Controller(stack, HQP(stack), ARM, integration=integration)
    q, lowest = Q0.copy(), np.inf
    for k in range(int(0.3 / speed / 0.01) + 30):
        depth = min(speed * 0.01 * k, 0.3)
        twist = np.array([0.0, 0.0, -speed if depth < 0.3 else 0.0, 0.0, 0.0, 0.0])
        stack.task(FRAME).set_target(pin.SE3(start.rotation, start.translation - [0, 0, depth]), twist)
        q = controller.step(q, 0.01 * k).q_next
        ARM.update(q)
        lowest = min(lowest, ARM.frame_pose("left_gripper").translation[2] - plane)
    assert controller.failures == 0 and controller.scaled == 0
    return lowest


def test_euler_keeps_a_plane_inequality_and_the_trapezoid_crosses_it() -> None:
    # issue 17: the averaged rule mixes the previous tick's approach velocity into the step at the plane.
    assert lowest_height_over_plane("euler") > -2e-6  # the arm's curvature over one tick: ≈ 0.5 µm
    assert lowest_height_over_plane("trapezoid") < -1e-4


class NanTask(Task):
    def rows(self, state: State) -> Rows:
        return Rows.equality(np.eye(state.model.nq), np.full(state.model.nq, np.nan))


def test_hqp_failure_on_nan_rows_inside_the_loop_is_safe() -> None:
    stack = Stack([[NanTask()]])
    controller = Controller(stack, HQP(stack), ARM)
    step = controller.step(Q0, 0.0)
    assert not step.ok and "NanTask: NaN bounds" in step.solution.message
    np.testing.assert_array_equal(step.qdot, np.zeros(7))
    assert controller.failures == 1


def test_readme_example_tracks_a_moving_target() -> None:
    model = baxter.load("left")
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    stack = standard_stack(model, q_posture=q)
    controller = Controller(stack, HQP(stack), model)
    model.update(q)
    start = model.frame_pose("left_gripper")

    def target(t: float) -> tuple[pin.SE3, np.ndarray]:
        offset = np.array([0.0, 0.1 * np.sin(t), 0.05 * t])
        return pin.SE3(start.rotation, start.translation + offset), np.array(
            [0, 0.1 * np.cos(t), 0.05, 0, 0, 0]
        )

    for k in range(300):
        stack.task(FRAME).set_target(*target(0.01 * k))
        q = controller.step(q, 0.01 * k).q_next
    stack.task(FRAME).set_target(*target(3.0))  # q is the integrated position at t = 3 s
    model.update(q)
    assert np.linalg.norm(stack.task(FRAME).error(model)) < 1e-4
    assert controller.failures == 0


# --------------------------------------------------------------------------------------------------------
# Properties: for random q inside the limits and random targets the command respects the velocity limits, the
# integrated q the position limits, nothing is NaN; a reachable target is tracked exactly (up to damping).

unit = st.floats(0.0, 1.0)
small = st.floats(-1.0, 1.0)
# Without self-collision avoidance: a uniform random q is often deep inside the torso, where the collision
# rows (not only the limits) bound qdot; test_random_self_penetrating_states_give_clean_commands covers those.
STACK = standard_stack(ARM, collision=False)
CONTROLLER = Controller(STACK, HQP(STACK), ARM)
COLLIDING = standard_stack(ARM)
COLLIDING_CONTROLLER = Controller(COLLIDING, HQP(COLLIDING), ARM)


@PROPERTIES
@given(
    st.lists(unit, min_size=7, max_size=7), st.lists(small, min_size=12, max_size=12), st.floats(1e-3, 0.05)
)
def test_limits_hold_for_random_states_and_targets(
    position: list[float], target: list[float], dt: float
) -> None:
    q = ARM.q_min + np.asarray(position) * (ARM.q_max - ARM.q_min)
    ARM.update(q)
    pose = ARM.frame_pose("left_gripper")
    values = np.asarray(target)
    goal = pin.SE3(pin.exp3(values[3:6]) @ pose.rotation, pose.translation + 0.3 * values[:3])
    STACK.task(FRAME).set_target(goal, np.concatenate([values[6:9], values[9:]]))
    CONTROLLER.reset()
    first = CONTROLLER.step(q, 0.0)
    second = CONTROLLER.step(first.q_next, dt)
    for step in (first, second):
        assert step.ok, step.solution.message
        assert np.all(np.isfinite(step.qdot)) and np.all(np.isfinite(step.q_next))
        assert np.all(np.abs(step.qdot) <= ARM.v_max)
        assert np.all(step.q_next >= ARM.q_min) and np.all(step.q_next <= ARM.q_max)


@PROPERTIES
@given(st.lists(unit, min_size=7, max_size=7), st.lists(small, min_size=7, max_size=7))
def test_a_reachable_target_is_tracked_exactly(position: list[float], direction: list[float]) -> None:
    # q at least 0.2 rad inside its limits: every bound is then ±v_max, so any |qdot*| ≤ v_max is allowed.
    q = ARM.q_min + 0.2 + np.asarray(position) * (ARM.q_max - ARM.q_min - 0.4)
    ARM.update(q)
    J = ARM.frame_jacobian("left_gripper").copy()
    qdot_star = 0.5 * ARM.v_max * np.asarray(direction)
    twist = J @ qdot_star
    STACK.task(FRAME).set_target(ARM.frame_pose("left_gripper"), twist)
    CONTROLLER.reset()
    step = CONTROLLER.step(q, 0.0)
    assert step.ok
    # Exact up to the level's damping bias, ≈ λ/σ_min² of the relative error.
    sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
    damping = STACK.levels[1].damping
    rounding = 1e-8 * (1.0 + np.linalg.norm(step.qdot))
    tolerance = rounding + 2.0 * damping / sigma_min**2 * np.linalg.norm(twist)
    assert np.linalg.norm(J @ step.qdot - twist) <= tolerance


@PROPERTIES
@given(st.lists(unit, min_size=7, max_size=7), st.floats(1e-3, 0.05))
def test_random_self_penetrating_states_give_clean_commands(position: list[float], dt: float) -> None:
    """With the standard stack's self-collision avoidance, from any q within the limits (often with the arm
    inside the torso): finite commands within the limits, or a counted failure holding still."""
    q = ARM.q_min + np.asarray(position) * (ARM.q_max - ARM.q_min)
    ARM.update(q)
    COLLIDING.task(FRAME).set_target(ARM.frame_pose("left_gripper"))
    COLLIDING_CONTROLLER.reset()
    for t in (0.0, dt):
        step = COLLIDING_CONTROLLER.step(q, t)
        assert np.all(np.isfinite(step.qdot)) and np.all(np.abs(step.qdot) <= ARM.v_max)
        assert np.all(step.q_next >= ARM.q_min) and np.all(step.q_next <= ARM.q_max)
        assert step.ok or not step.qdot.any()
        q = step.q_next


def test_a_degraded_solve_is_counted_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    """An ok solve with a FAILED level (the HQP keeping the levels above one no backend solved) is a
    reported event: counted in ``degraded`` and logged at WARNING, the command applied."""

    class Degraded(Solver):
        name = "degraded"

        def solve(self, state: State) -> Solution:
            levels = [LevelReport(0.0, 0.0, 0, Status.OK, 0.0), LevelReport(1.0, 0.0, 0, Status.FAILED, 0.0)]
            return Solution(
                np.full(state.model.nq, 0.01), Status.OK, self.name, levels, 0.0, "level 1 failed"
            )

    model = baxter.load("left")
    stack = Stack([[MinJointVelocity()]])
    controller = Controller(stack, Degraded(stack), model)
    with caplog.at_level(logging.WARNING, logger="taskctl.controller"):
        step = controller.step(model.neutral(), 0.0)
    assert step.ok and controller.degraded == 1 and controller.failures == 0
    np.testing.assert_allclose(step.qdot, 0.01)
    assert "degraded solve" in caplog.text and "level 1 failed" in caplog.text
