"""Shared helpers of the solver tests: a task with given rows, states, a closed loop on a moving target."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import robots.baxter as baxter
from taskctl.model import RobotModel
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
    position_excess: float
    failures: int
    solvers_used: set[str]
    target_travel: float


def closed_loop(
    solver_for: type[Solver] | object,
    move: float = 2.0,
    rest: float = 2.0,
    dt: float = 0.01,
    offset: np.ndarray = TARGET_OFFSET,
) -> LoopResult:
    """Follow the gripper pose of a quintic joint path (neutral → neutral + ``offset`` in ``move`` s, then
    ``rest`` s still) with the solver built by ``solver_for(stack)``; Euler integration at ``dt``.

    The target's twist and acceleration are exact (J·q̇ and J·q̈ + J̇q̇ of the path), so first- and second-order
    laws both see a consistent reference.
    """
    model, q0, stack = arm_stack()
    reference = baxter.load("left")
    task = stack.task(TASK)
    solver = solver_for(stack)
    q, qdot = q0.copy(), np.zeros(model.nq)
    steps = int(round((move + rest) / dt))
    errors = np.empty((steps, 2))
    velocity_excess = position_excess = 0.0
    failures, used = 0, set()
    start = task.target.translation.copy()
    for k in range(steps):
        q_ref, qd_ref, qdd_ref = _quintic(k * dt / move, move, offset)
        reference.update(q_ref)
        J = reference.frame_jacobian(FRAME)
        accel = J @ qdd_ref + reference.frame_jacobian_dot_qdot(FRAME, q_ref, qd_ref)
        task.set_target(reference.frame_pose(FRAME), J @ qd_ref, accel)
        solution = solver.solve(make_state(model, q, dt, qdot))
        failures += not solution.ok
        used.add(solution.solver)
        error = task.error(model)
        errors[k] = np.linalg.norm(error[:3]), np.linalg.norm(error[3:])
        qdot = solution.qdot
        velocity_excess = max(velocity_excess, float(np.max(np.abs(qdot) - model.v_max)))
        q = q + dt * qdot
        position_excess = max(position_excess, float(np.max(np.maximum(model.q_min - q, q - model.q_max))))
    travel = float(np.linalg.norm(task.target.translation - start))
    return LoopResult(errors[:, 0], errors[:, 1], velocity_excess, position_excess, failures, used, travel)


def _quintic(s: float, duration: float, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint path, velocity and acceleration of the target at normalized time ``s`` (held after s = 1)."""
    s = min(s, 1.0)
    moving = s < 1.0
    f = 10 * s**3 - 15 * s**4 + 6 * s**5
    fd = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration * moving
    fdd = (60 * s - 180 * s**2 + 120 * s**3) / duration**2 * moving
    return baxter.neutral("left") + f * offset, fd * offset, fdd * offset
