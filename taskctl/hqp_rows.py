"""The HQP's row buffers: every task's rows gathered, per tick, into stack-wide arrays laid out once.

A :class:`RowLayout` is derived from one tick's rows: each task gets fixed rows of the equality buffers
(``E·qdot = b``) and of the inequality buffers (``lower ≤ C·qdot ≤ upper``), level after level, and each level
views on its own rows (:class:`LevelRows`). Later ticks copy the rows into place (a read-only matrix that a
task returns again, such as a shared identity, is not copied again) and validate every buffer with one check;
the layout is derived anew when the stack's tasks or their rows' shapes or kinds change.

A task's rows are of one of three kinds, by value: all equality rows (``lower == upper``; the same array
twice is recognised without comparing), all inequality rows (``lower < upper`` row by row), or mixed (its
rows with ``lower == upper`` are equality rows). A fast path receives views that share no memory
(:func:`~taskctl.task.fast_path_rows`).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from taskctl.hqp_kernels import finite_and_ordered
from taskctl.stack import Level
from taskctl.task import Rows, State, Task, TaskError, fast_path_rows


@lru_cache(maxsize=8)
def identity(n: int) -> np.ndarray:
    """The read-only n×n identity."""
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


class _Block:
    """The rows of one task matrix in a buffer; it knows whether it holds the identity.

    A matrix that owns read-only data and is given again is not copied again: its entries cannot have changed.
    """

    def __init__(self, dest: np.ndarray) -> None:
        self.dest = dest
        self.identity = False
        self._source: np.ndarray | None = None

    def for_writing(self) -> np.ndarray:
        """The block for :meth:`Task.write_rows`: read-only when it holds the identity (which must stay)."""
        if not self.identity:
            return self.dest
        view = self.dest.view()
        view.flags.writeable = False
        return view

    def put(self, A: np.ndarray) -> None:
        """Copy ``A`` into the block (unless it is the read-only matrix copied last time)."""
        if A is self._source:
            return
        self.dest[...] = A
        n = A.shape[1]
        self.identity = A.shape[0] == n and bool((identity(n) == A).all())
        flags = A.flags
        self._source = A if flags.owndata and not flags.writeable else None


class _Slot:
    """Where one task's rows go. ``put`` copies a tick's rows into the buffers and returns False, copying
    nothing more, when they are not of the slot's task, weight, shapes or kind (derive a new layout).

    Attributes:
        E, C: the blocks of its equality and inequality rows (None where the task has none, or when its rows
            are mixed: then they are never joint-space).
        m_eq, m_in: its numbers of equality and inequality rows.
    """

    def __init__(self, task: object, weight: float, rows: Rows, m_eq: int) -> None:
        self.task, self.weight = task, weight
        m = rows.m
        self.shapes = (rows.A.shape, (m,), (m,))
        self.m_eq, self.m_in = m_eq, m - m_eq
        self.E: _Block | None = None
        self.C: _Block | None = None
        self._fast = type(task).write_rows is not Task.write_rows  # (the default has no fast path)
        self.fast_rows: Rows | None = None
        """What the task's fast path (:meth:`Task.write_rows`) writes, as views on the buffers; None when the
        task has none, or the slot's kind takes none (then ``put`` its rows)."""

    def _renew_fast_rows(self) -> None:
        """Make :attr:`fast_rows` anew (its blocks may have become, or stopped being, the identity)."""
        if self._fast:
            self.fast_rows = self._rows_view()

    def _rows_view(self) -> Rows | None:
        """The slot's rows as views on the buffers (None: no fast path for this kind of slot)."""
        return None

    def accepts(self, task: object, weight: float, rows: Rows) -> bool:
        """True when ``rows`` are from this slot's task and weight and have its shapes (kinds: subclasses)."""
        return (
            task is self.task
            and weight == self.weight
            and (rows.A.shape, rows.lower.shape, rows.upper.shape) == self.shapes
        )


class _EmptySlot(_Slot):
    """A task without rows (e.g. a collision task with no pair near): nothing to copy."""

    def __init__(self, task: object, weight: float, rows: Rows) -> None:
        super().__init__(task, weight, rows, 0)

    def put(self, task: object, weight: float, rows: Rows) -> bool:
        return self.accepts(task, weight, rows)


class _EqualitySlot(_Slot):
    """A task whose rows are all equality rows (``lower == upper``)."""

    def __init__(self, task: object, weight: float, rows: Rows, E: np.ndarray, b: np.ndarray) -> None:
        super().__init__(task, weight, rows, rows.m)
        self.E, self._b = _Block(E), b
        self._renew_fast_rows()

    def put(self, task: object, weight: float, rows: Rows) -> bool:
        if not (_all_equal(rows) and self.accepts(task, weight, rows)):
            return False
        self.E.put(rows.A)
        self._b[:] = rows.lower
        self._renew_fast_rows()
        return True

    def _rows_view(self) -> Rows:
        return fast_path_rows(self.E.for_writing(), self._b)


class _InequalitySlot(_Slot):
    """A task without equality rows (``lower < upper`` row by row, as :meth:`RowLayout.valid` checks)."""

    def __init__(self, task: object, weight: float, rows: Rows, views: tuple[np.ndarray, ...]) -> None:
        super().__init__(task, weight, rows, 0)
        C, self._lower, self._upper = views
        self.C = _Block(C)
        self._renew_fast_rows()

    def put(self, task: object, weight: float, rows: Rows) -> bool:
        if rows.lower is rows.upper or not self.accepts(task, weight, rows):
            return False
        self.C.put(rows.A)
        self._lower[:] = rows.lower
        self._upper[:] = rows.upper
        self._renew_fast_rows()
        return True

    def _rows_view(self) -> Rows:
        return fast_path_rows(self.C.for_writing(), self._lower, self._upper)


class _MixedSlot(_Slot):
    """A task whose rows with ``lower == upper`` (``mask``) are equality rows, the others inequality rows."""

    def __init__(self, task: object, weight: float, rows: Rows, views: tuple[np.ndarray, ...]) -> None:
        self.mask = rows.lower == rows.upper
        super().__init__(task, weight, rows, int(self.mask.sum()))
        self._views = views

    def put(self, task: object, weight: float, rows: Rows) -> bool:
        if rows.lower is rows.upper or not self.accepts(task, weight, rows):
            return False
        eq = rows.lower == rows.upper
        if not np.array_equal(eq, self.mask):
            return False
        ineq = ~eq
        E, b, C, lower, upper = self._views
        E[:], b[:] = rows.A[eq], rows.lower[eq]
        C[:], lower[:], upper[:] = rows.A[ineq], rows.lower[ineq], rows.upper[ineq]
        return True


class LevelRows:
    """One level's rows (views on the layout's buffers), each row with its task's weight.

    Attributes:
        E, b, e_weight: equality rows ``E·qdot = b``.
        C, lower, upper, c_weight: inequality rows ``lower ≤ C·qdot ≤ upper`` (±inf for a free side).
    """

    def __init__(self, layout: RowLayout, eq: slice, ineq: slice) -> None:
        self.E, self.b, self.e_weight = layout.E[eq], layout.b[eq], layout.e_weight[eq]
        self.C, self.lower, self.upper = layout.C[ineq], layout.lower[ineq], layout.upper[ineq]
        self.c_weight = layout.c_weight[ineq]


class RowLayout:
    """Stack-wide row buffers and where each task's rows go in them (see the module docstring).

    Args:
        levels: the stack's levels.
        rows: this tick's rows of every task, level by level.
        n: number of joints.

    Raises:
        ValueError: naming the task, when a task's rows have wrong shapes.
    """

    def __init__(self, levels: Sequence[Level], rows: Sequence[Sequence[Rows]], n: int) -> None:
        for level, level_rows in zip(levels, rows, strict=True):
            for (task, _), task_rows in zip(level.tasks, level_rows, strict=True):
                _check_shapes(task.name, task_rows, n)
        counts = [[_equality_count(r) for r in level_rows] for level_rows in rows]
        n_eq = sum(map(sum, counts))
        n_in = sum(r.m for level_rows in rows for r in level_rows) - n_eq
        self.n = n
        self.n_eq, self.n_in = n_eq, n_in
        # Every row lives in one buffer (the cascade's input); E, b and C lead, so that one sum checks
        # that all of them are finite.
        self.buffer = np.zeros(n_eq * (n + 1) + n_in * (n + 2))
        self._numbers = self.buffer[: n_eq * (n + 1) + n_in * n]
        self.E, self.b, self.C, self.lower, self.upper = self._views(self.buffer)
        self.weights = np.zeros(n_eq + n_in)
        self.e_weight, self.c_weight = self.weights[:n_eq], self.weights[n_eq:]
        self.slots: list[list[_Slot]] = []
        self.levels: list[LevelRows] = []
        e = c = 0
        ranges: list[int] = []
        for level, level_rows, level_counts in zip(levels, rows, counts, strict=True):
            slots = []
            for (task, weight), task_rows, m_eq in zip(level.tasks, level_rows, level_counts, strict=True):
                slots.append(self._slot(task, weight, task_rows, m_eq, e, c))
                e, c = e + slots[-1].m_eq, c + slots[-1].m_in
            e0, c0 = e - sum(s.m_eq for s in slots), c - sum(s.m_in for s in slots)
            self.slots.append(slots)
            self.levels.append(LevelRows(self, slice(e0, e), slice(c0, c)))
            ranges += [e0, e, c0, c]
        self._levels = list(levels)  # (frozen: their tasks, weights and damping are those laid out)
        self._flat = [slot for slots in self.slots for slot in slots]
        self.table = np.array(ranges, dtype=np.int64).reshape(len(self.levels), 4)
        """Each level's rows: ``e0, e1, c0, c1`` (equality rows e0:e1, inequality rows c0:c1)."""

    def _slot(self, task: object, weight: float, rows: Rows, m_eq: int, e: int, c: int) -> _Slot:
        """The slot of a task whose rows start at equality row ``e`` and inequality row ``c``."""
        m_in = rows.m - m_eq
        self.e_weight[e : e + m_eq] = weight
        self.c_weight[c : c + m_in] = weight
        eq_views = (self.E[e : e + m_eq], self.b[e : e + m_eq])
        in_views = (self.C[c : c + m_in], self.lower[c : c + m_in], self.upper[c : c + m_in])
        if rows.m == 0:
            return _EmptySlot(task, weight, rows)
        if m_eq == rows.m:
            return _EqualitySlot(task, weight, rows, *eq_views)
        if m_eq == 0:
            return _InequalitySlot(task, weight, rows, in_views)
        return _MixedSlot(task, weight, rows, eq_views + in_views)

    def fill(self, levels: Sequence[Level], rows: Sequence[Sequence[Rows]]) -> bool:
        """Copy a tick's rows into the buffers; False when the stack's tasks, or their rows' shapes or kinds,
        are not this layout's (then derive a new one)."""
        for level, level_rows, slots in zip(levels, rows, self.slots, strict=True):
            if len(slots) != len(level_rows):
                return False
            for slot, (task, weight), task_rows in zip(slots, level.tasks, level_rows, strict=True):
                if not slot.put(task, weight, task_rows):
                    return False
        return True

    def update(self, levels: Sequence[Level], state: State, called: list[Rows | None]) -> bool:
        """Bring a tick's rows of every task into the buffers, each through its task's fast path
        (:meth:`Task.write_rows`) or by copying its ``rows``. False when the stack's tasks, or their rows'
        shapes or kinds, are not this layout's: then ``called`` holds, task by task up to the misfit, the rows
        that ``rows`` returned (None where the fast path wrote them), for deriving a new layout."""
        if not self.laid_out_for(levels):
            return False
        for slot in self._flat:
            task, out = slot.task, slot.fast_rows
            try:
                if out is not None and task.write_rows(state, out):
                    called.append(None)
                    continue
                rows = task.rows(state)
            except Exception as exc:
                raise TaskError(f"{task.name}: {type(exc).__name__}: {exc}") from exc
            called.append(rows)
            if not slot.put(task, slot.weight, rows):
                return False
        return True

    def laid_out_for(self, levels: Sequence[Level]) -> bool:
        """True when ``levels`` are the very levels (the same objects) this layout was derived for."""
        laid_out = self._levels  # (a list; a Level compares by identity)
        return levels == laid_out if type(levels) is list else list(levels) == laid_out

    def valid(self) -> bool:
        """True when every matrix entry and equality value is finite and every inequality row has
        ``lower < upper`` (NaN fails; so do a +inf lower and a −inf upper)."""
        return finite_and_ordered(self._numbers, self.lower, self.upper)

    def invalid_level(self) -> int:
        """Index of the first level whose rows are not valid (see :meth:`valid`), or -1."""
        for k, level in enumerate(self.levels):
            numbers = np.concatenate([level.E.ravel(), level.b, level.C.ravel()])
            if not finite_and_ordered(numbers, level.lower, level.upper):
                return k
        return -1

    def _views(self, buffer: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(E, b, C, lower, upper)`` on a buffer of this layout's size."""
        n_eq, n_in, n = self.n_eq, self.n_in, self.n
        e_end = n_eq * (n + 1)
        c_end = e_end + n_in * n
        E, b = buffer[: n_eq * n].reshape(n_eq, n), buffer[n_eq * n : e_end]
        C, bounds = buffer[e_end:c_end].reshape(n_in, n), buffer[c_end:].reshape(2, n_in)
        return E, b, C, bounds[0], bounds[1]


def _all_equal(rows: Rows) -> bool:
    """True when every row is an equality row (the same array twice: without comparing)."""
    return rows.lower is rows.upper or bool(np.array_equal(rows.lower, rows.upper))


def _equality_count(rows: Rows) -> int:
    """Number of equality rows of a task's rows."""
    return rows.m if rows.lower is rows.upper else int((rows.lower == rows.upper).sum())


def _check_shapes(name: str, rows: Rows, n: int) -> None:
    m = rows.lower.shape[0] if rows.lower.ndim == 1 else -1
    if rows.A.shape != (m, n) or rows.upper.shape != (m,):
        shapes = f"A{rows.A.shape}, lower{rows.lower.shape}, upper{rows.upper.shape}"
        raise ValueError(f"task {name}: rows of shapes {shapes} for {n} joints")
