"""The task protocol: what every task and every hard limit gives a solver.

The decision variable of every level is the joint velocity ``qdot`` [rad/s], held over the control period
``dt`` [s]. A task asks for ``lower <= A @ qdot <= upper`` row by row (``lower == upper`` for an equality row,
±inf for the free side of a one-sided inequality). Hard limits are not tasks: they are velocity box bounds
that every level of every solver must respect.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from taskctl.model import RobotModel


@dataclass
class State:
    """What a task sees at one control tick.

    Attributes:
        model: the robot model, already ``update``-d at ``q``.
        q: joint positions [rad].
        qdot_prev: the previous joint velocity command [rad/s] (zeros after a reset).
        dt: the control period of this tick [s] (measured, bounded by the controller).
        t: time of this tick [s] (monotonic clock).
    """

    model: RobotModel
    q: np.ndarray
    qdot_prev: np.ndarray
    dt: float
    t: float = 0.0


@dataclass
class Rows:
    """The rows a task contributes at one tick: ``lower <= A @ qdot <= upper``.

    Attributes:
        A: m×n task matrix.
        lower, upper: m bounds (equal for equality rows; ±inf for a free side).
        activation: m values in [0, 1]: how active each row is (1 for plain equality rows; iCAT-style
            raised-cosine values for inequality tasks). Solvers may blend rows with it.
        reference: m desired values of ``A @ qdot`` for closed-form solvers (equal to ``lower`` for equality
            rows; for an inequality row, the rate that moves back toward the safe band).
        error: the task-space error where the task has one (e.g. ``[position; rotation vector]`` in the base
            frame, m and rad), else None.
        jacobian: the task Jacobian where the task has one (usually ``A``), else None.
        feedforward: the reference rate without feedback (e.g. the target twist), where the task has one.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    activation: np.ndarray
    reference: np.ndarray
    error: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    feedforward: np.ndarray | None = None

    @property
    def m(self) -> int:
        """Number of rows."""
        return self.A.shape[0]

    @property
    def is_equality(self) -> bool:
        """True when every row is an equality row."""
        return bool(np.array_equal(self.lower, self.upper))

    @classmethod
    def equality(
        cls,
        A: np.ndarray,
        b: np.ndarray,
        *,
        error: np.ndarray | None = None,
        jacobian: np.ndarray | None = None,
        feedforward: np.ndarray | None = None,
    ) -> Rows:
        """Rows asking for ``A @ qdot == b``, fully active."""
        b = np.asarray(b, dtype=float)
        return cls(A, b, b, np.ones(b.shape[0]), b, error, jacobian, feedforward)


@dataclass
class Task(ABC):
    """A task: given the state, it returns rows on ``qdot``; subclasses state their units and frames."""

    name: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        if not self.name:
            self.name = type(self).__name__

    @abstractmethod
    def rows(self, state: State) -> Rows:
        """The task's rows at this tick."""

    def write_rows(self, state: State, out: Rows) -> bool:
        """Optional fast path for solvers that keep row buffers (the HQP): ``out`` holds this task's rows of
        an earlier tick (``A``, ``lower``, ``upper`` as views on the solver's buffers, ``upper is lower`` for
        equality rows); overwrite the entries that changed so that it holds this tick's rows, and return True.
        ``out.A`` is read-only when it holds the identity: a task must then keep it.

        Return False, writing nothing, when the rows' shapes change, or when the task has no fast path (the
        default): the solver then calls :meth:`rows`. It also does when the written rows do not fit its
        buffers (e.g. an inequality row became an equality row), possibly after ``write_rows`` in the same
        tick: both must be pure functions of the state. Only A, lower and upper count; ``rows`` gives the
        rest.
        """
        return False

    def reset(self) -> None:  # noqa: B027 - optional hook, most tasks are stateless
        """Forget any internal history (called by the controller's reset)."""


@dataclass
class Limit(ABC):
    """A hard limit: velocity box bounds ``lower <= qdot <= upper`` [rad/s] that every solver must respect."""

    name: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        if not self.name:
            self.name = type(self).__name__

    @abstractmethod
    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` on qdot at this tick, each of shape (n,)."""
