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
from numba import njit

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

    A row is an equality row when ``lower == upper`` (by value: solvers compare the entries, never the
    arrays' identity), an inequality row when ``lower < upper`` (±inf for a free side); ``lower > upper`` or a
    NaN bound is invalid, and every solver then fails the tick naming the task (:func:`check_rows`). Build
    rows with :meth:`equality` or :meth:`inequality`.

    Attributes:
        A: m×n task matrix.
        lower, upper: m bounds (equal for equality rows; ±inf for a free side).
        activation: m values in [0, 1] or None. None (the default of :meth:`inequality`) lets each solver
            derive it from the bounds: iCAT activates an inequality row exactly while its bound would be
            crossed. A task may give its own (iCAT's raised cosine of a band): iCAT then follows it as
            given (the task states its iCAT law). 1 for equality rows.
        reference: m desired values of ``A @ qdot`` for iCAT's active rows, or None (derived: ``lower`` for
            an equality row; for an inequality row the bound it would cross). A task that gives its own
            activation gives its reference too (e.g. the rate back toward a safe band).
        error: the task-space error where the task has one (e.g. ``[position; rotation vector]`` in the base
            frame, m and rad), else None.
        jacobian: the task Jacobian where the task has one (usually ``A``), else None.
        feedforward: the reference rate without feedback (e.g. the target twist), where the task has one.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    activation: np.ndarray | None = None
    reference: np.ndarray | None = None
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

    @classmethod
    def inequality(
        cls,
        A: np.ndarray,
        lower: np.ndarray | float = -np.inf,
        upper: np.ndarray | float = np.inf,
        *,
        activation: np.ndarray | None = None,
        reference: np.ndarray | None = None,
        jacobian: np.ndarray | None = None,
    ) -> Rows:
        """Rows asking for ``lower <= A @ qdot <= upper`` (a scalar bound applies to every row; ±inf: free).

        Without ``activation`` and ``reference`` the solvers derive them (see the class docstring); give
        both or neither.
        """
        if (activation is None) != (reference is None):
            raise ValueError("give both activation and reference, or neither")
        m = np.shape(A)[0]
        lower = np.broadcast_to(np.asarray(lower, dtype=float), (m,)).copy()
        upper = np.broadcast_to(np.asarray(upper, dtype=float), (m,)).copy()
        return cls(A, lower, upper, activation, reference, jacobian=jacobian)


def fast_path_rows(A: np.ndarray, lower: np.ndarray, upper: np.ndarray | None = None) -> Rows:
    """The rows a :meth:`Task.write_rows` fast path receives: views on a solver's buffers, ``upper`` None
    for equality rows (then a read-only view of ``lower``, so that no write goes to two places);
    ``activation`` and ``reference`` None (a fast path writes A, lower and upper only)."""
    if upper is None:
        upper = lower.view()
        upper.flags.writeable = False
    return Rows(A, lower, upper)


class TaskError(ValueError):
    """A task (or hard limit) raised, or returned rows no solver can use; the message names the task."""


def check_rows(name: str, rows: Rows, n: int, *, closed_form: bool = False) -> None:
    """Raise :class:`TaskError` naming task ``name`` when its rows cannot be solved for ``n`` joints: wrong
    shapes, a non-finite matrix entry, a NaN or crossed bound (``lower > upper``), a bound that no value
    meets (``lower = +inf`` or ``upper = -inf``); with ``closed_form`` (for solvers that read them) also an
    activation or reference of the wrong shape or not finite."""
    A, lower, upper = rows.A, rows.lower, rows.upper
    m = A.shape[0] if A.ndim == 2 else -1
    if A.shape != (m, n) or lower.shape != (m,) or upper.shape != (m,):
        shapes = f"A{A.shape}, lower{lower.shape}, upper{upper.shape}"
        raise TaskError(f"{name}: rows of shapes {shapes} for {n} joints")
    given = (("activation", rows.activation), ("reference", rows.reference)) if closed_form else ()
    metadata = [(label, value) for label, value in given if value is not None]
    if _valid(A, lower, upper) and all(value.shape == (m,) and _all_finite(value) for _, value in metadata):
        return
    if not np.isfinite(A).all():
        raise TaskError(f"{name}: non-finite entries in A")
    nan = np.isnan(lower) | np.isnan(upper)
    if nan.any():
        raise TaskError(f"{name}: NaN bounds at rows {np.flatnonzero(nan).tolist()}")
    crossed = lower > upper
    if crossed.any():
        raise TaskError(f"{name}: crossed bounds (lower > upper) at rows {np.flatnonzero(crossed).tolist()}")
    if (lower == np.inf).any() or (upper == -np.inf).any():
        raise TaskError(f"{name}: a row with lower = +inf or upper = -inf cannot be met")
    for label, value in metadata:
        if value.shape != (m,) or not _all_finite(value):
            raise TaskError(f"{name}: {label} must be {m} finite values")


@njit(cache=True)
def _valid(A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Every entry of A finite, and ``lower ≤ upper`` row by row with ``lower < +inf`` and ``upper > −inf``
    (NaN fails); compiled: the solvers check every task's rows at every tick."""
    if not np.isfinite(A).all():
        return False
    for i in range(lower.shape[0]):
        if not (lower[i] <= upper[i] and lower[i] < np.inf and upper[i] > -np.inf):
            return False
    return True


@njit(cache=True)
def _all_finite(values: np.ndarray) -> bool:
    """Every entry finite (compiled)."""
    return np.isfinite(values).all()


def failure_reason(exc: Exception) -> str:
    """The reason a solve failed, for ``Solution.message``: a :class:`TaskError`'s own message (it names the
    task), else the exception's type and message."""
    return str(exc) if isinstance(exc, TaskError) else f"{type(exc).__name__}: {exc}"


def task_rows(task: Task, state: State) -> Rows:
    """``task.rows(state)``; whatever the task raises comes out as a :class:`TaskError` naming it."""
    try:
        return task.rows(state)
    except Exception as exc:
        raise TaskError(f"{task.name}: {type(exc).__name__}: {exc}") from exc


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
        an earlier tick (see :func:`fast_path_rows`: ``A``, ``lower``, ``upper`` as views on the solver's
        buffers that share no memory; for equality rows ``upper`` is a read-only view of ``lower``: write the
        values into ``lower``); overwrite the entries that changed so that it holds this tick's rows, and
        return True. ``out.A`` is read-only when it holds the identity: a task must then keep it.

        Return False, writing nothing, when the rows' shapes change, or when the task has no fast path (the
        default): the solver then calls :meth:`rows`. It also does when the written rows do not fit its
        buffers (e.g. an inequality row became an equality row), possibly after ``write_rows`` in the same
        tick: both must be pure functions of the state. Only A, lower and upper count; ``rows`` gives the
        rest.
        """
        return False

    def check(self, model: RobotModel) -> None:  # noqa: B027 - optional hook
        """Raise ``ValueError`` naming the task when it cannot work on ``model`` (e.g. an unknown frame);
        called by :meth:`taskctl.stack.Stack.check` when the stack is built for a model."""

    def reset(self) -> None:  # noqa: B027 - optional hook, most tasks are stateless
        """Forget any internal history (called by the controller's reset)."""


@dataclass(eq=False)
class RowWeights(Task):
    """Per-row weights for another task: ``weights[i]`` multiplies the squared residual of its row ``i``
    (e.g. mink's position and orientation costs of a pose task: ``RowWeights(pose, [1, 1, 1, .1, .1, .1])``).

    Row ``i`` is scaled by ``√weights[i]`` (A, both bounds and the reference), which weighs its residual by
    ``weights[i]`` in its level's sum and leaves every row's feasible set, hence the priorities, as they were;
    the task's weight in its level multiplies on top. Activation, error, Jacobian and feed-forward are the
    task's own.

    Attributes:
        task: the weighted task (named like it unless ``name`` is given).
        weights: one positive, finite weight per row.
    """

    task: Task
    weights: np.ndarray

    def __post_init__(self) -> None:
        if not self.name:
            self.name = self.task.name
        weights = np.array(self.weights, dtype=float)
        if weights.ndim != 1 or not (np.isfinite(weights).all() and (weights > 0).all()):
            raise ValueError(
                f"{self.name}: weights must be positive and finite, one per row, got {self.weights!r}"
            )
        self.weights, self._scale = weights, np.sqrt(weights)

    def rows(self, state: State) -> Rows:
        """The task's rows, row ``i`` scaled by ``√weights[i]``."""
        rows = task_rows(self.task, state)
        scale = self._scale
        if rows.lower.shape != scale.shape:
            raise ValueError(f"{self.name}: {scale.shape[0]} weights for {rows.lower.shape[0]} rows")
        reference = None if rows.reference is None else rows.reference * scale
        return Rows(
            rows.A * scale[:, None], rows.lower * scale, rows.upper * scale, rows.activation, reference,
            rows.error, rows.jacobian, rows.feedforward,
        )  # fmt: skip

    def check(self, model: RobotModel) -> None:
        """The weighted task's check."""
        self.task.check(model)

    def reset(self) -> None:
        """Reset the weighted task."""
        self.task.reset()


class PoseTask(Task):
    """The explicit protocol of a frame-pose tracking task (what pose-only solvers such as ``jtranspose`` and
    ``analytic6`` follow).

    Its rows are the frame's twist rows ``J·qdot = desired`` ([linear; angular], base frame), restricted to
    :attr:`full_pose` or not, with ``error`` = ``[p_ref − p; ρ]`` [m; rad], ``jacobian`` = J and
    ``feedforward`` = the target twist, on the same rows.

    Attributes:
        frame: the tracked frame of the robot model.
    """

    frame: str

    @property
    def full_pose(self) -> bool:
        """True when the rows are all six ``[x y z rx ry rz]`` (no mask)."""
        return True


class Constraint(Task):
    """A task whose rows are all inequality rows (``lower < upper``): a region to stay in, not a motion.

    Every solver keeps its rows (the HQP slacks them only where the hierarchy is infeasible); pose-only
    solvers enforce them by a least-norm correction of their command.
    """


class Objective(Task):
    """A low-priority preference (minimum velocity, posture): solvers with a null space (HQP, iCAT) pursue
    it in the higher levels' null space; pose-only solvers, which have none, leave it out and list it in
    their ``unpursued`` attribute."""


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

    def narrow(self, state: State, lower: np.ndarray, upper: np.ndarray) -> None:
        """Narrow the box ``[lower, upper]`` (float arrays of shape (n,)) in place to this tick's
        :meth:`bounds` (a NaN bound makes the box's NaN). A limit may override it to skip building its
        arrays, with the same result.

        Raises:
            TaskError: naming the limit, when its bounds are not of shape (n,).
        """
        lo, hi = self.bounds(state)
        n = lower.shape[0]
        if np.shape(lo) != (n,) or np.shape(hi) != (n,):
            raise TaskError(f"{self.name}: bounds of shapes {np.shape(lo)}, {np.shape(hi)} for {n} joints")
        np.maximum(lower, lo, out=lower)
        np.minimum(upper, hi, out=upper)
