"""What the closed-form solvers share: input checks, failure handling, the final clamp to the hard bounds."""

from __future__ import annotations

import math
import time
from abc import abstractmethod
from collections.abc import Sequence

import numpy as np

from taskctl import hqp_active_set
from taskctl.solution import LevelReport, Solution, Solver, Status
from taskctl.stack import Stack
from taskctl.task import (
    Constraint,
    Objective,
    PoseTask,
    Rows,
    State,
    Task,
    TaskError,
    check_rows,
    failure_reason,
    task_rows,
)

#: What a solve turns into a failed Solution instead of raising into the control loop: any error (a task's or
#: limit's code is the user's; its exception is reported with the task's name).
SOLVE_ERRORS = (Exception,)


def check_state(state: State) -> None:
    """Raise ``ValueError`` when ``state`` cannot be solved: wrong shapes, non-finite values, a bad period."""
    n = state.model.nq
    for label, value in (("q", state.q), ("qdot_prev", state.qdot_prev)):
        arr = np.asarray(value)
        if arr.shape != (n,) or not math.isfinite(arr.sum()):  # (a NaN or ±inf entry, or an overflow: not)
            raise ValueError(f"{label} must be a finite ({n},) vector, got {arr!r}")
    if not (math.isfinite(state.dt) and state.dt > 0):
        raise ValueError(f"dt must be positive and finite, got {state.dt}")


def clamp(qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``qdot`` clamped joint by joint into the hard bounds ``[lower, upper]`` [rad/s].

    This is the 2020 weighter's saturation: it does not preserve the direction of the command; the closed loop
    corrects the task error it causes at the next tick.
    """
    return np.clip(qdot, lower, upper)


def scale_into(qdot: np.ndarray, v_max: np.ndarray) -> np.ndarray:
    """``qdot`` scaled uniformly so that every ``|qdot_i| ≤ v_max_i`` [rad/s]: the direction, hence the
    task-space direction, is kept (the Sat[] of Simetti & Casalino)."""
    peak = float(np.max(np.abs(qdot) / v_max))
    return qdot / peak if peak > 1.0 else qdot


class ClosedFormSolver(Solver):
    """A solver computing one unconstrained command, then saturated into the hard limits.

    Subclasses implement :meth:`command`; :meth:`solve` validates the state, turns numerical errors and
    non-finite results into a failed Solution (zero velocity, with the reason) and saturates: with
    ``keep_direction`` the command is first scaled uniformly into the joints' speed limits ``±v_max``
    (:func:`scale_into`), then clamped joint by joint into the stack's hard bounds (:func:`clamp`; this binds
    near a position limit, where scaling would stop the whole arm).
    """

    #: Scale into the speed limits before the clamp (pseudo-inverse solvers), or only clamp.
    keep_direction: bool = True

    @abstractmethod
    def command(self, state: State) -> np.ndarray:
        """The unclamped joint velocity command (n,) [rad/s]; may raise one of ``SOLVE_ERRORS``."""

    def corrected(self, qdot: np.ndarray, state: State) -> np.ndarray:
        """``qdot`` corrected before saturation (unchanged by default; see :class:`PoseFollower`)."""
        return qdot

    def reports(self, qdot: np.ndarray) -> Sequence[LevelReport]:
        """Per-level reports of the last command at the returned ``qdot`` (none by default)."""
        return []

    def solve(self, state: State) -> Solution:
        """The clamped command of this tick, or a failed Solution (never raises on numerical trouble)."""
        start = time.perf_counter()
        try:
            qdot = self._clamped_command(state)
        except SOLVE_ERRORS as exc:
            return Solution.failed(state.model.nq, self.name, failure_reason(exc), elapsed_us(start))
        return Solution(qdot, Status.OK, self.name, self.reports(qdot), elapsed_us(start))

    def _clamped_command(self, state: State) -> np.ndarray:
        check_state(state)
        lower, upper = self.stack.bounds(state)
        raw = self.corrected(self.command(state), state)
        if raw.shape != (state.model.nq,) or not math.isfinite(raw.sum()):
            raise FloatingPointError("non-finite command")
        if self.keep_direction:
            raw = scale_into(raw, state.model.v_max)
        return clamp(raw, lower, upper)


def elapsed_us(start: float) -> float:
    """Microseconds since ``start`` (a ``time.perf_counter()`` value)."""
    return (time.perf_counter() - start) * 1e6


class PoseFollower(ClosedFormSolver):
    """A closed-form solver that follows pose tasks only (``jtranspose``, ``analytic6``).

    It honours a stack or refuses it when built (``ValueError`` naming the task), never skipping a task
    silently. Each task of the stack must be:

    - a :class:`~taskctl.task.PoseTask` with all six rows, followed by :meth:`command` (with ``task``,
      only the one of that name; any other pose task is refused);
    - a :class:`~taskctl.task.Constraint` at or above the level of the pose tasks: its rows are kept by a
      least-norm correction of the command (:func:`keep_rows`), which moves no locked joint;
    - an :class:`~taskctl.task.Objective` below them: left out (no null space to pursue it in), and named
      in :attr:`unpursued`.

    Attributes:
        tasks: the followed pose tasks; constraints: the kept constraint tasks; unpursued: the names of the
            objectives left out.
    """

    #: Joints the command never moves (also not the constraint correction).
    locked_joints: tuple[str, ...] = ()

    def __init__(self, stack: Stack, task: str | None = None) -> None:
        super().__init__(stack)
        if task is not None:
            stack.task(task)  # (KeyError naming the known tasks)
        self.tasks: list[PoseTask] = []
        self.constraints: list[Constraint] = []
        self.unpursued: tuple[str, ...] = ()
        followed = [
            (k, entry)
            for k, level in enumerate(stack.levels)
            for entry, _ in level.tasks
            if isinstance(entry, PoseTask) and task in (None, entry.name)
        ]
        if not followed:
            for entry in stack.tasks():
                if not isinstance(entry, Constraint | Objective):
                    raise ValueError(f"{self.name} cannot honour {entry.name}: {_why(entry, task)}")
            raise ValueError(f"{self.name}: no pose task (a PoseTask) to follow in {stack!r}")
        pose_level = followed[0][0]
        for k, level in enumerate(stack.levels):
            for entry, _ in level.tasks:
                if any(entry is pose for _, pose in followed):
                    if not entry.full_pose:
                        raise ValueError(f"{self.name} cannot honour {entry.name}: it follows 6-D pose tasks")
                    if k != pose_level:
                        raise ValueError(f"{self.name} cannot honour {entry.name}: pose tasks at two levels")
                    self.tasks.append(entry)
                elif isinstance(entry, Constraint) and k <= pose_level:
                    self.constraints.append(entry)
                elif isinstance(entry, Objective) and k > pose_level:
                    self.unpursued += (entry.name,)
                else:
                    raise ValueError(f"{self.name} cannot honour {entry.name}: {_why(entry, task)}")

    def corrected(self, qdot: np.ndarray, state: State) -> np.ndarray:
        """``qdot`` with every constraint row kept (:func:`keep_rows`)."""
        if not self.constraints:
            return qdot
        n = state.model.nq
        rows = [_checked(task, state, n) for task in self.constraints]
        if len(rows) == 1:
            A, lower, upper = rows[0].A, rows[0].lower, rows[0].upper
        else:
            A = np.vstack([r.A for r in rows])
            lower, upper = np.concatenate([r.lower for r in rows]), np.concatenate([r.upper for r in rows])
        if self.locked_joints:
            A = A.copy()
            A[:, [state.model.joint_names.index(name) for name in self.locked_joints]] = 0.0
        kept, held = hold_rows(qdot, A, lower, upper)
        if not held.any():
            return kept
        return keep_rows(self.within(kept, A[held], state), A, lower, upper)

    def within(self, qdot: np.ndarray, held: np.ndarray, state: State) -> np.ndarray:
        """The command re-solved in the null space of the constraint rows ``held`` at their bounds (which
        ``qdot`` meets), as far as the solver can; ``qdot`` itself by default."""
        return qdot


def _why(task: Task, selected: str | None) -> str:
    """Why a pose-only solver refuses ``task`` (see :class:`PoseFollower`)."""
    if isinstance(task, PoseTask):
        return f"a pose task other than the selected {selected!r}"
    if isinstance(task, Constraint):
        return "a constraint below the pose tasks' level"
    if isinstance(task, Objective):
        return "an objective above the pose tasks' level"
    return (
        "it is not a PoseTask it follows, a Constraint it keeps or an Objective below them "
        "(declare the task's kind, or use hqp or icat, which honour any task)"
    )


def _checked(task: Task, state: State, n: int) -> Rows:
    """The task's rows at ``state``, checked (:func:`~taskctl.task.check_rows`)."""
    rows = task_rows(task, state)
    check_rows(task.name, rows, n)
    return rows


#: How far [units of the row] a kept row may stay outside its bounds.
KEEP_TOLERANCE = 1e-9


def keep_rows(qdot: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``qdot`` moved the least (Euclidean norm) so that ``lower ≤ A·qdot ≤ upper`` holds row by row [rad/s]
    (see :func:`hold_rows`)."""
    return hold_rows(qdot, A, lower, upper)[0]


def hold_rows(
    qdot: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`keep_rows` and the mask of the rows it holds at a bound.

    The correction is the projection of ``qdot`` onto the rows' polyhedron, ``argmin ‖x − qdot‖`` subject
    to ``lower ≤ A·x ≤ upper``, by the HQP's compiled dual active-set method (:mod:`taskctl.hqp_active_set`):
    nearly parallel rows at their bounds together are as well posed as any others. When no ``x`` meets
    every row (conflicting rows; also rows parallel to about 1e-6 whose opposite bounds leave a slab thinner
    than rounding resolves) the method declines, and an active-set pass meets them in the least-squares
    sense instead: the rows outside their bounds are held at the crossed bound by the least-norm correction,
    the others checked again, at most one pass per row. Either way a zero column of ``A`` (a locked joint)
    is never moved.
    """
    projected = _projection(qdot, A, lower, upper)
    if projected is not None:
        value = A @ projected
        return projected, (value <= lower + KEEP_TOLERANCE) | (value >= upper - KEEP_TOLERANCE)
    held = np.zeros(A.shape[0], dtype=bool)
    target = np.zeros(A.shape[0])
    for _ in range(A.shape[0]):
        value = A @ qdot
        below = (value < lower - KEEP_TOLERANCE) & ~held
        above = (value > upper + KEEP_TOLERANCE) & ~held
        if not (below.any() or above.any()):
            break
        target[below], target[above] = lower[below], upper[above]
        held |= below | above
        Ah = A[held]
        gram = Ah @ Ah.T
        gram[np.diag_indices_from(gram)] += 1e-12 * (1.0 + np.trace(gram))
        qdot = qdot + Ah.T @ np.linalg.solve(gram, target[held] - Ah @ qdot)
    return qdot, held


def _projection(qdot: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    """The point of ``{x : lower ≤ A·x ≤ upper}`` nearest to ``qdot``, or None when the active-set method
    declines (rows that no x meets)."""
    n = qdot.shape[0]
    floats, ints = hqp_active_set.workspace_size(n)
    unbounded = np.full(n, np.inf)
    x = np.empty(n)
    A, lower, upper = (np.ascontiguousarray(a, dtype=float) for a in (A, lower, upper))
    scratch, active = np.empty(floats), np.empty(ints, dtype=np.int64)
    if not hqp_active_set.solve(np.eye(n), -qdot, A, lower, upper, -unbounded, unbounded, x, scratch, active):
        return None
    return x


def pose_rows(task: Task, state: State) -> Rows:
    """The rows of a pose-tracking task, checked (:func:`~taskctl.task.check_rows`) to be six equality rows
    carrying a finite 6-D error, Jacobian and feed-forward."""
    n = state.model.nq
    rows = _checked(task, state, n)
    if not rows.is_equality:
        raise TaskError(f"{task.name}: a pose task's rows must be equality rows (lower == upper)")
    for label, value, shape in (
        ("error", rows.error, (6,)),
        ("jacobian", rows.jacobian, (6, n)),
        ("feedforward", rows.feedforward, (6,)),
    ):
        if value is None or value.shape != shape:
            raise ValueError(f"{task.name}: needs a 6-D pose task with a {shape} {label}")
        if not math.isfinite(value.sum()):  # (a NaN or ±inf entry: not)
            raise ValueError(f"{task.name}: non-finite {label}")
    return rows
