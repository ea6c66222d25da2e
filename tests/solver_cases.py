"""Shared helpers of the solver tests: a task with given rows, states, a closed loop on a moving target."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import robots.baxter as baxter
from taskctl.controller import DEFAULT_INTEGRATION, Controller, Integration
from taskctl.model import RobotModel
from taskctl.reference import Reference, ReferenceSource
from taskctl.solution import Solver
from taskctl.stack import Stack
from taskctl.task import Rows, State, Task
from tasks import standard_stack

FRAME = "left_gripper"
TASK = f"FramePose[{FRAME}]"


@dataclass
class FixedRows(Task):
    """A task returning the rows ``A·qdot = b`` (``b`` may be non-finite, to inject bad input)."""

    A: np.ndarray = field(default_factory=lambda: np.eye(7))
    b: np.ndarray = field(default_factory=lambda: np.zeros(7))

    def rows(self, state: State) -> Rows:
        return Rows.equality(self.A, self.b)


def make_state(
    model: RobotModel, q: np.ndarray, dt: float = 0.01, qdot_prev: np.ndarray | None = None
) -> State:
    """The model updated at ``q`` and the state of one tick."""
    q = np.asarray(q, dtype=float)
    model.update(q)
    return State(model, q, np.zeros(model.nq) if qdot_prev is None else qdot_prev, dt)


def arm_stack() -> tuple[RobotModel, np.ndarray, Stack]:
    """The left arm (URDF limits), its neutral pose and the standard stack, target = the current pose."""
    model = baxter.load("left")
    q0 = baxter.neutral("left")
    stack = standard_stack(model, q_posture=q0)
    model.update(q0)
    stack.task(TASK).set_target_from_model(model)
    return model, q0, stack


#: Joint offset of the moving target from the neutral pose [rad] (e0 fixed, so analytic6 can reach it too).
TARGET_OFFSET = np.array([0.3, -0.2, 0.0, 0.25, 0.2, -0.3, 0.3])


@dataclass
class LoopResult:
    """Per-tick pose errors of a closed-loop run and its limit checks."""

    position_error: np.ndarray
    orientation_error: np.ndarray
    velocity_excess: float
    bound_excess: float
    failures: int
    solvers_used: set[str]
    target_travel: float


class QuinticTarget:
    """The gripper pose of a quintic joint path, neutral → neutral + ``offset`` in ``move`` s, then held.

    Twist and acceleration are exact (J·q̇ and J·q̈ + J̇q̇ of the path), so first- and second-order laws both
    see a consistent reference.
    """

    def __init__(self, offset: np.ndarray, move: float, rest: float) -> None:
        self.offset, self.move, self.duration = np.asarray(offset, dtype=float), move, move + rest
        self.model = baxter.load("left")

    def at(self, t: float) -> Reference:
        s = min(t / self.move, 1.0)
        moving = s < 1.0
        q = baxter.neutral("left") + (10 * s**3 - 15 * s**4 + 6 * s**5) * self.offset
        qd = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.move * moving * self.offset
        qdd = (60 * s - 180 * s**2 + 120 * s**3) / self.move**2 * moving * self.offset
        self.model.update(q)
        J = self.model.frame_jacobian(FRAME)
        accel = J @ qdd + self.model.frame_jacobian_dot_qdot(FRAME, q, qd)
        return Reference(t, self.model.frame_pose(FRAME), J @ qd, accel)


def track(
    solver: Solver,
    stack: Stack,
    model: RobotModel,
    source: ReferenceSource,
    q0: np.ndarray,
    dt: float = 0.01,
    integration: Integration = DEFAULT_INTEGRATION,
) -> LoopResult:
    """Drive ``solver`` with the project's :class:`~taskctl.controller.Controller` (scaling into the hard
    bounds, ``integration``, clamp to the position limits) along ``source`` from ``q0``, one tick every ``dt``
    for ``source.duration`` s. ``bound_excess`` is how far the solver's command left the stack's hard bounds
    of its tick (the controller's clamp would hide a position-limit violation of q itself)."""
    task = stack.task(TASK)
    controller = Controller(stack, solver, model, dt_nominal=dt, integration=integration)
    q, qdot = np.asarray(q0, dtype=float).copy(), np.zeros(model.nq)
    steps = int(round(source.duration / dt))
    errors = np.empty((steps, 2))
    velocity_excess = bound_excess = 0.0
    used = set()
    start = source.at(0.0).pose.translation
    for k in range(steps):
        task.set_target(source.at(k * dt))
        step = controller.step(q, k * dt)
        used.add(step.solution.solver)
        error = task.error(model)
        errors[k] = np.linalg.norm(error[:3]), np.linalg.norm(error[3:])
        velocity_excess = max(velocity_excess, float(np.max(np.abs(step.solution.qdot) - model.v_max)))
        lower, upper = stack.bounds(State(model, q, qdot, step.dt))
        excess = np.maximum(lower - step.solution.qdot, step.solution.qdot - upper)
        bound_excess = max(bound_excess, float(excess.max()))
        q, qdot = step.q_next, step.qdot
    travel = float(np.linalg.norm(task.target.translation - start))
    return LoopResult(
        errors[:, 0], errors[:, 1], velocity_excess, bound_excess, controller.failures, used, travel
    )


def closed_loop(
    solver_for: Callable[[Stack], Solver],
    move: float = 2.0,
    rest: float = 2.0,
    dt: float = 0.01,
    offset: np.ndarray = TARGET_OFFSET,
) -> LoopResult:
    """:func:`track` of the solver built by ``solver_for(stack)`` on the standard stack, following a
    :class:`QuinticTarget` from the neutral pose."""
    model, q0, stack = arm_stack()
    return track(solver_for(stack), stack, model, QuinticTarget(offset, move, rest), q0, dt)
