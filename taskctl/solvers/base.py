"""What the closed-form solvers share: input checks, failure handling, the final clamp to the hard bounds."""

from __future__ import annotations

import math
import time
from abc import abstractmethod

import numpy as np

from taskctl.solution import LevelReport, Solution, Solver, Status
from taskctl.stack import Stack
from taskctl.task import Rows, State, Task

#: Errors a solve turns into a failed Solution instead of raising into the control loop.
SOLVE_ERRORS = (ValueError, KeyError, RuntimeError, np.linalg.LinAlgError, FloatingPointError)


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

    def reports(self, qdot: np.ndarray) -> list[LevelReport]:
        """Per-level reports of the last command at the returned ``qdot`` (none by default)."""
        return []

    def solve(self, state: State) -> Solution:
        """The clamped command of this tick, or a failed Solution (never raises on numerical trouble)."""
        start = time.perf_counter()
        try:
            qdot = self._clamped_command(state)
        except SOLVE_ERRORS as exc:
            message = f"{type(exc).__name__}: {exc}"
            return Solution.failed(state.model.nq, self.name, message, elapsed_us(start))
        return Solution(qdot, Status.OK, self.name, self.reports(qdot), elapsed_us(start))

    def _clamped_command(self, state: State) -> np.ndarray:
        check_state(state)
        lower, upper = self.stack.bounds(state)
        if not (lower <= upper).all():  # (False for a NaN bound)
            raise ValueError(f"the hard bounds are NaN or crossed: {lower} > {upper}")
        raw = self.command(state)
        if not math.isfinite(raw.sum()):
            raise FloatingPointError("non-finite command")
        if self.keep_direction:
            raw = scale_into(raw, state.model.v_max)
        return clamp(raw, lower, upper)


def elapsed_us(start: float) -> float:
    """Microseconds since ``start`` (a ``time.perf_counter()`` value)."""
    return (time.perf_counter() - start) * 1e6


def pose_tasks(stack: Stack, name: str | None = None) -> list[Task]:
    """The stack's pose-tracking tasks: the one called ``name``, or every task that names a ``frame``.

    A pose-tracking task names its ``frame`` and its rows carry the 6-D pose ``error`` ``[p; ρ]`` (base frame,
    m and rad), the ``jacobian`` and the ``feedforward`` twist.

    Raises:
        KeyError: when no task has that name; ValueError: when the stack has no pose-tracking task.
    """
    if name is not None:
        return [stack.task(name)]
    found = [task for task in stack.tasks() if isinstance(getattr(task, "frame", None), str)]
    if not found:
        raise ValueError(f"no pose-tracking task (a task with a 'frame') in {stack!r}")
    return found


def pose_rows(task: Task, state: State) -> Rows:
    """The rows of a pose-tracking task, checked to carry a finite 6-D error, Jacobian and feed-forward."""
    rows = task.rows(state)
    n = state.model.nq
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
