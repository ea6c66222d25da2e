"""A stack: hard limits plus strictly ordered levels of weighted tasks."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from taskctl.model import RobotModel
from taskctl.task import Limit, State, Task, TaskError

TaskEntry = Task | tuple[Task, float]


@dataclass(frozen=True, eq=False)
class Level:
    """One priority level: weighted tasks summed together, with Tikhonov damping on qdot. Frozen: a level is
    changed by putting a new one in its place in ``Stack.levels``, which solvers notice (levels compare by
    identity).

    Attributes:
        tasks: ``(task, weight)`` pairs; weights are positive and multiply the task's squared residual.
        damping: weight λ² of ``‖qdot‖²`` added to the level's objective [(rad/s)⁻²].
        singular_damping: weight λ_s² of extra damping along the directions where the level's weighted
            equality rows (in the higher levels' null space) are nearly singular: ``λ_s²·(1 − σ²/ε²)²`` along
            each right singular direction of singular value σ < ε, none elsewhere [(rad/s)⁻²] (0: off).
            The HQP weights each joint by the share of its step the box leaves it, when the box cuts the
            level's step short: a direction singular for the joints left free is damped too.
        singular_threshold: ε, the singular value below which that damping starts (units of the rows per
            rad/s; for a pose task m/rad and rad/rad).
    """

    tasks: tuple[tuple[Task, float], ...]
    damping: float = 1e-6
    singular_damping: float = 0.0
    singular_threshold: float = 0.02


class Stack:
    """Hard limits plus ordered levels (level 0 has the highest priority).

    Example::

        stack = Stack(
            limits=[JointPositionLimits(), JointVelocityLimits()],
            levels=[[JointLimitTask()], [ee_task], [(Posture(q0), 1.0), (MinJointVelocity(), 1e-2)]],
        )

    Args:
        levels: one sequence per level, each entry a task (weight 1) or a ``(task, weight)`` pair.
        limits: hard velocity-bound limits, intersected into one box every level respects.
        damping, singular_damping, singular_threshold: of every level (see :class:`Level`), a single value
            or one per level.
        model: the robot the stack is for: when given, :meth:`check` runs here, at construction.
    """

    def __init__(
        self,
        levels: Sequence[Iterable[TaskEntry]],
        limits: Iterable[Limit] = (),
        damping: float | Sequence[float] = 1e-6,
        singular_damping: float | Sequence[float] = 0.0,
        singular_threshold: float | Sequence[float] = 0.02,
        *,
        model: RobotModel | None = None,
    ) -> None:
        if len(levels) == 0:
            raise ValueError("a stack needs at least one level")
        count = len(levels)
        dampings = zip(
            _per_level(damping, count, "damping"),
            _per_level(singular_damping, count, "singular_damping"),
            _per_level(singular_threshold, count, "singular_threshold", positive=True),
            strict=True,
        )
        self.levels = [Level(tuple(map(_entry, lvl)), *d) for lvl, d in zip(levels, dampings, strict=True)]
        if any(not lvl.tasks for lvl in self.levels):
            raise ValueError("every level needs at least one task")
        self.limits = list(limits)
        self._by_name: dict[str, Task] = {}
        for task in self.tasks():
            if task.name in self._by_name:
                raise ValueError(f"two tasks are named {task.name!r}; give them distinct names")
            self._by_name[task.name] = task
        if model is not None:
            self.check(model)

    def check(self, model: RobotModel) -> None:
        """Check that every task can work on ``model`` (e.g. that its frames exist): ``ValueError`` naming
        the task otherwise (see :meth:`taskctl.task.Task.check`)."""
        for task in self.tasks():
            task.check(model)

    def tasks(self) -> list[Task]:
        """Every task, level by level."""
        return [task for lvl in self.levels for task, _ in lvl.tasks]

    def task(self, name: str) -> Task:
        """The task called ``name``; ``KeyError`` naming the known tasks otherwise."""
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no task named {name!r}; tasks: {sorted(self._by_name)}") from None

    def replaced(self, name: str, task: Task) -> Stack:
        """A new stack with the same limits and levels, ``task`` in the place (and weight) of the task called
        ``name`` (e.g. a re-masked tracking task); this stack is unchanged."""
        self.task(name)
        return self._edited(lambda t, w: [(task, w)] if t.name == name else [(t, w)])

    def without(self, name: str) -> Stack:
        """A new stack without the task called ``name`` (a level left empty is dropped)."""
        self.task(name)
        return self._edited(lambda t, w: [] if t.name == name else [(t, w)])

    def with_task(self, task: Task, level: int, weight: float = 1.0) -> Stack:
        """A new stack with ``task`` added to ``level`` (``len(levels)``: a new lowest level, with the
        damping of the lowest one)."""
        if not 0 <= level <= len(self.levels):
            raise ValueError(f"level {level} is not in 0..{len(self.levels)}")
        levels = list(self.levels)
        if level == len(levels):
            levels.append(replace(levels[-1], tasks=()))
        levels[level] = replace(levels[level], tasks=(*levels[level].tasks, _entry((task, weight))))
        return Stack._of(levels, self.limits)

    def _edited(self, edit: Callable[[Task, float], list[tuple[Task, float]]]) -> Stack:
        levels = [replace(lv, tasks=tuple(x for t, w in lv.tasks for x in edit(t, w))) for lv in self.levels]
        return Stack._of([lvl for lvl in levels if lvl.tasks], self.limits)

    @classmethod
    def _of(cls, levels: list[Level], limits: list[Limit]) -> Stack:
        return cls(
            [lvl.tasks for lvl in levels],
            limits,
            [lvl.damping for lvl in levels],
            [lvl.singular_damping for lvl in levels],
            [lvl.singular_threshold for lvl in levels],
        )

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Intersection of all hard limits' bounds on qdot [rad/s] (±inf where nothing bounds a joint).

        Raises:
            TaskError: naming the limit, when its bounds are of the wrong shape; naming the joints, when the
                limits' bounds are NaN or cross (no velocity satisfies them all: e.g. a velocity limit scaled
                below the rate that a position limit demands to bring a joint back in).
        """
        n = state.model.nq
        lower, upper = np.empty(n), np.empty(n)
        self.box_into(state, lower, upper)
        if not _ordered(lower, upper):  # (False for a NaN bound)
            bad = np.flatnonzero(~(lower <= upper)).tolist()
            limits = ", ".join(limit.name for limit in self.limits)
            raise TaskError(f"the hard limits ({limits}) are NaN or cross at joint indices {bad}")
        return lower, upper

    def box_into(self, state: State, lower: np.ndarray, upper: np.ndarray) -> None:
        """:meth:`bounds` into ``lower``, ``upper`` (n,), unchecked, for a solver that checks the box itself
        (NaN or crossed where the limits' bounds are; the same errors on wrong shapes) [rad/s]."""
        lower.fill(-np.inf)
        upper.fill(np.inf)
        for limit in self.limits:
            limit.narrow(state, lower, upper)

    def reset(self) -> None:
        """Reset every task's internal history."""
        for task in self.tasks():
            task.reset()

    def __repr__(self) -> str:
        levels = "; ".join(", ".join(f"{t.name}×{w:g}" for t, w in lvl.tasks) for lvl in self.levels)
        return f"Stack(limits={[lim.name for lim in self.limits]}, levels=[{levels}])"


@njit(cache=True)
def _ordered(lower: np.ndarray, upper: np.ndarray) -> bool:
    """``lower ≤ upper`` at every joint (False at a NaN); compiled: the HQP checks the box at every tick."""
    for i in range(lower.shape[0]):  # noqa: SIM110 - a loop compiles; all() of a generator does not
        if not lower[i] <= upper[i]:
            return False
    return True


def _per_level(value: float | Sequence[float], count: int, label: str, positive: bool = False) -> list[float]:
    """One finite, non-negative (or positive) value per level, from one value or one per level."""
    values = [float(value)] * count if np.isscalar(value) else [float(v) for v in value]
    if len(values) != count:
        raise ValueError(f"{len(values)} {label} values for {count} levels")
    if any(not np.isfinite(v) or v < 0 or (positive and v == 0) for v in values):
        kind = "positive" if positive else "non-negative"
        raise ValueError(f"{label} must be finite and {kind}, got {values}")
    return values


def _entry(entry: TaskEntry) -> tuple[Task, float]:
    task, weight = entry if isinstance(entry, tuple) else (entry, 1.0)
    if not isinstance(task, Task):
        raise TypeError(f"a level entry must be a Task or (Task, weight), got {entry!r}")
    if not np.isfinite(weight) or weight <= 0:
        raise ValueError(f"weight of {task.name} must be positive and finite, got {weight}")
    return task, float(weight)
