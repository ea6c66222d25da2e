"""Strict hierarchical QP (HQP): a cascade of small QPs, one per stack level (Kanoun/Escande scheme).

Level ``k`` minimises, over the joint velocity ``qdot`` [rad/s],

    ½ Σ_task weight·‖slack‖² + ½ λ_k ‖qdot‖²

where every task row has a slack (the distance of ``A·qdot`` to ``[lower, upper]``), subject to the hard
limits' box and to what the higher levels fixed:

- their equality rows keep the value they reached (``E·qdot = E·qdot_k``): the cascade works in the null space
  ``qdot = x_k + Z·z`` of every fixed equality row (QR with column pivoting of the reduced rows, relative
  rank tolerance);
- their inequality rows keep their bounds, widened to contain the value they reached (no row may get
  worse than at its level's optimum); joint-space rows (``A = I``) are folded into the box.

So a lower level never worsens a higher level's optimum (up to the solver tolerance). A level is solved in
closed form (Cholesky solve of its normal equations) when that optimum satisfies its inequality rows, the
fixed inequalities and the box; otherwise as a QP: by a compiled dual active-set method
(:mod:`taskctl.hqp_active_set`) inside the cascade, or, where that method declines (ill-conditioned levels),
by the level's QP backend, whose workspace is kept across ticks.
Levels with zero damping get a 1e-12 floor so that the normal equations stay positive definite.

Per tick, the tasks' rows are copied into buffers laid out at the first solve (:mod:`taskctl.hqp_rows`), so
the rows a task returns need only be valid until its next ``rows`` call. The closed-form numerics are
compiled (:mod:`taskctl.hqp_kernels`), and so is the building of a level's QP (into a buffer kept per
level); only a backend's call is made from here.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence

import numpy as np

from taskctl import hqp_active_set
from taskctl import hqp_kernels as kernels
from taskctl.backends import Backend, make_backend
from taskctl.hqp_rows import RowLayout
from taskctl.solution import LazyLevelReports, Solution, Solver, Status
from taskctl.stack import Level, Stack
from taskctl.task import Rows, State, Task, TaskError, check_rows, failure_reason, task_rows

_MIN_DAMPING = 1e-12
_OK = Status.OK  # (an Enum member looked up on its class costs ~0.2 µs a solve)
_LAST_RESORTS = ("daqp", "proxqp")
"""The backends tried after the fallback (see :class:`HQP`)."""
_RETRY_ROOMS = (1e-8, 1e-7, 1e-6)
"""How far [row units, rad/s] the higher levels' rows and the box are widened, in turn, for a level that
every backend failed to solve (see :meth:`HQP._qp_level`)."""
_KNOWN_LAYOUTS = 16
"""Row layouts kept with their buffers, most recent first: a tick whose rows fit one of them (e.g. as many
collision rows as a few ticks ago) reuses it instead of deriving a new one."""
_BOX_SLACK = 1e-5
"""How far [rad/s] the cascade's result may stray outside the hard-limit box before the solve fails.
The command is clamped into the box in any case; a regularised backend retry (daqp's proximal retry) can
leave a few 1e-6 rad/s of excess on a level whose optimum lies on the box."""


class HQP(Solver):
    """Strict lexicographic priority between the stack's levels, weighted sum within a level.

    Args:
        stack: the task stack (hard limits + levels).
        backend: QP backend of every level: ``daqp`` (default), ``proxqp``, ``osqp``, ``clarabel`` or
            ``qpsolvers:<name>``.
        tolerance: feasibility tolerance when accepting a closed-form step and when fixing a higher level's
            inequality rows [rad/s]; rows within ``max(tolerance, 1e-7)`` of a bound count as active.
        rank_tolerance: when fixing equality rows, directions whose QR pivot (column-pivoted, of the rows
            in the null space; of the order of a singular value) is below this fraction of the largest pivot
            (or of 1) count as free.
        closed_form: take the closed-form step whenever it is optimal (False: every level is solved as a QP).
        active_set: solve a level's QP by the compiled active-set method first (False: by the backends only).
        fallback: backend tried when a level's backend fails (degenerate or badly conditioned levels), or
            None. Its use is reported in ``Solution.message``. The default, native ``clarabel`` (interior
            point, robust), costs ≈ 60-90 µs a level, ``qpsolvers:clarabel`` ≈ 0.6-0.9 ms. After it (with
            a fallback), native ``daqp`` is the last resort (its cold solve retries with proximal
            regularisation). A fallback starts from a clean workspace (no warm start from another problem).

    A level whose every backend fails is a reported, recoverable event: the cascade stops there and returns
    the optimum of the levels above (feasible for the hard limits and for every higher level), with
    ``Status.FAILED`` in the reports of that level and of the levels below and the reason in
    ``Solution.message``; the Solution itself is OK (a safe command that keeps the higher priorities), so a
    controller does not drop them for zero velocity.
    """

    def __init__(
        self,
        stack: Stack,
        backend: str = "daqp",
        *,
        tolerance: float = 1e-9,
        rank_tolerance: float = 1e-9,
        closed_form: bool = True,
        active_set: bool = True,
        fallback: str | None = "clarabel",
    ) -> None:
        super().__init__(stack)
        self.backend = backend
        self.name = f"hqp-{backend}"
        self.tolerance = tolerance
        self.rank_tolerance = rank_tolerance
        self.closed_form = closed_form
        self.active_set = active_set
        chain = [backend] if fallback is None else [backend, fallback, *_LAST_RESORTS]
        names = list(dict.fromkeys(chain))  # (each once, in order)
        self._backends: list[list[Backend]] = [[make_backend(name) for name in names] for _ in stack.levels]
        self._layout: RowLayout | None = None
        self._work: _CascadeBuffers | None = None  # (of the layout)
        self._known: deque[tuple[RowLayout, _CascadeBuffers]] = deque(maxlen=_KNOWN_LAYOUTS)
        self._counts = np.zeros(3, dtype=np.int64)  # (see kernels.SOLVED_LEVELS)
        self._box = (np.empty(0), np.empty(0))  # (the hard limits' box of a solve, kept per joint count)

    @property
    def levels_solved(self) -> int:
        """Levels solved since construction (every level of every solve that reached the cascade)."""
        return int(self._counts[kernels.SOLVED_LEVELS])

    @property
    def qp_levels(self) -> int:
        """Of those, the levels that went through their QP (their closed form was not optimal)."""
        return int(self._counts[kernels.QP_LEVELS])

    @property
    def backend_levels(self) -> int:
        """Of those, the levels whose QP went to a backend (the compiled active-set method declined)."""
        return int(self._counts[kernels.BACKEND_LEVELS])

    def reset(self) -> None:
        """Drop every level's backend workspace (warm start)."""
        for backends in self._backends:
            for backend in backends:
                backend.reset()

    def solve(self, state: State) -> Solution:
        """Joint velocities [rad/s] within the hard limits; a failed Solution (zero qdot) with the reason when
        a task or limit raises (naming it), on invalid rows (wrong shapes, non-finite entries, NaN or crossed
        bounds: see :func:`~taskctl.task.check_rows`) and crossed hard limits. A level whose backends all fail
        does not fail the solve: see :class:`HQP`."""
        start = time.perf_counter()
        n = state.model.nq
        qdot, called = np.empty(n), []
        box_lo, box_hi = self._box if len(self._box[0]) == n else self._new_box(n)
        try:
            self.stack.box_into(state, box_lo, box_hi)  # (checked by the cascade)
            layout = self._layout  # the rows, unchecked (the cascade checks them), in the current layout:
            if layout is None or layout.n != n or not layout.update(self.stack.levels, state, called):
                self._gather(state, n, called)  # (no layout yet, or rows that do not fit it)
            k, clamp = self._run(0, box_lo, box_hi, qdot)
            if k == kernels.BAD_ROWS:  # (rows that fit the layout, invalid for it: another layout, or wrong)
                self._gather(state, n, called)
                k, clamp = self._run(0, box_lo, box_hi, qdot)
        except Exception as exc:  # (a task's or limit's code is the user's: whatever it raises)
            return Solution.failed(n, self.name, failure_reason(exc), _elapsed_us(start))
        notes: list[str] = []
        unsolved = None
        if k >= 0:
            k, clamp, unsolved = self._by_backends(k, box_lo, box_hi, qdot, notes)
        if k == kernels.BAD_BOX:
            return Solution.failed(n, self.name, self._bad_box(state), _elapsed_us(start))
        if not clamp <= _BOX_SLACK:
            message = "no finite solution within the hard limits"
            return Solution.failed(n, self.name, message, _elapsed_us(start))
        work = self._work
        reports = LazyLevelReports(_Reported(work.report.tolist()), work.times.tolist(), unsolved)
        elapsed_us = (time.perf_counter() - start) * 1e6  # (not by _elapsed_us: a call costs ~0.5 µs cold)
        return Solution(qdot, _OK, self.name, reports, elapsed_us, "; ".join(notes))

    def _new_box(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Room for the box of n joints (kept for the next solves)."""
        self._box = (np.empty(n), np.empty(n))
        return self._box

    def _by_backends(
        self, k: int, box_lo: np.ndarray, box_hi: np.ndarray, qdot: np.ndarray, notes: list[str]
    ) -> tuple[int, float, int | None]:
        """Go on from level k, which the compiled active-set method declined: each such level by its
        backends (:meth:`_qp_level`), the others by the cascade. Returns the cascade's last ``(k, clamp)``
        and the level whose every backend failed (the cascade stopped there: qdot holds the optimum of the
        levels above), or None; what was noted goes to ``notes``."""
        layout, work = self._layout, self._work
        count = len(layout.levels)
        while k >= 0:
            self._counts[kernels.BACKEND_LEVELS] += 1
            used = self._qp_level(layout, work, k, k < count - 1)
            if used is None:
                tried = ", ".join(b.name for b in self._backends[k])
                notes.append(f"level {k}: backend(s) {tried} failed; the optimum of the levels above kept")
                clamp = kernels.finish(work.floats, work.ints, box_lo, box_hi, qdot)
                rows = (layout.buffer, layout.weights, work.table)
                kernels.level_report(*rows, qdot, self.tolerance, work.ints, work.report)
                work.times[k + 1 :] = 0.0
                return k, clamp, k
            if used:
                notes.append(used)
            k, clamp = self._run(k + 1, box_lo, box_hi, qdot)
        return k, clamp, None

    def _bad_box(self, state: State) -> str:
        """Why the hard limits' box is invalid (the cascade found a NaN or crossed bound)."""
        try:
            self.stack.bounds(state)
        except Exception as exc:
            return failure_reason(exc)
        return "the hard limits gave NaN or crossed bounds"

    def _qp_level(self, layout: RowLayout, work: _CascadeBuffers, k: int, fix: bool) -> str | None:
        """Solve level ``k`` (whose closed-form step was not optimal) by its QP, move the cascade's x to its
        optimum and fix what it determined (if ``fix``); its time is added to the level's. Returns what
        solved it ("" for the level's own backend, else a note), None when every backend failed.

        The backends are tried in turn, then again with the higher levels' rows and the box widened by each
        of ``_RETRY_ROOMS`` instead of the tolerance (a higher level may leave a degenerate vertex, with
        more active rows than free directions, on which every method can fail)."""
        start = time.perf_counter()
        backends = self._backends[k]
        for room in (self.tolerance, *(room for room in _RETRY_ROOMS if room > self.tolerance)):
            for used, backend in enumerate(backends):
                if used or room != self.tolerance:
                    backend.reset()  # (a fallback's workspace holds another tick's problem)
                if work.qp_level(layout, k, backend, room):
                    if fix:
                        args = (layout.buffer, layout.weights, work.table, k, self.rank_tolerance)
                        kernels.fix_level(*args, work.floats, work.ints)
                    work.times[k] += (time.perf_counter() - start) * 1e6
                    if room != self.tolerance:
                        return f"level {k}: solved by {backend.name} with the rows above widened by {room:g}"
                    return f"level {k}: {backends[0].name} failed, solved by {backend.name}" if used else ""
        return None

    def _run(self, first: int, box_lo: np.ndarray, box_hi: np.ndarray, qdot: np.ndarray) -> tuple[int, float]:
        """:func:`~taskctl.hqp_kernels.run` from level ``first`` on the current layout."""
        layout, work = self._layout, self._work
        return kernels.run(
            layout.buffer, layout.weights, work.levels, first, box_lo, box_hi, self.closed_form,
            self.active_set, self.tolerance, self.rank_tolerance, work.floats, work.ints, work.qps, qdot,
            self._counts,
        )  # fmt: skip

    def _gather(self, state: State, n: int, called: list[Rows | None]) -> None:
        """Every task's rows of this tick, valid, in the buffers of a known or a new layout, made current
        (when the current layout's :meth:`RowLayout.update` failed or the cascade found the rows invalid:
        ``called`` holds what it computed); ``ValueError`` naming the task or level on wrong shapes or invalid
        rows."""
        levels = self.stack.levels
        # Another layout also when the rows are invalid for their kinds (e.g. lower == upper in an inequality
        # row written by a fast path): either they fit another layout, or they are invalid.
        rows = _all_rows(levels, state, called)
        for known, work in self._known:  # (a task whose row count changes, e.g. collision rows, goes back)
            if known.n == n and known.laid_out_for(levels) and known.fill(levels, rows) and known.valid():
                self._layout, self._work = known, work
                return
        layout = self._layout = RowLayout(levels, rows, n)
        layout.fill(levels, rows)  # (a layout always takes the rows it was derived from)
        self._work = _CascadeBuffers(layout, levels)
        self._known.appendleft((layout, self._work))
        if not layout.valid():
            k = layout.invalid_level()
            for (task, _), given in zip(levels[k].tasks, rows[k], strict=True):
                check_rows(task.name, given, n)  # (raises naming the task and what is wrong)
            names = [task.name for task, _ in levels[k].tasks]
            raise TaskError(f"invalid rows in level {k} {names}")


def _all_rows(levels: list[Level], state: State, called: list[Rows | None]) -> list[list[Rows]]:
    """Every task's rows of this tick, level by level: those in ``called`` (task by task from the first; None
    for a task not called), the others from the tasks."""
    flat = iter(called)
    rows = []
    for level in levels:
        rows.append([_called_or_rows(next(flat, None), task, state) for task, _ in level.tasks])
    return rows


def _called_or_rows(called: Rows | None, task: Task, state: State) -> Rows:
    return task_rows(task, state) if called is None else called


class _CascadeBuffers:
    """The cascade's state for one row layout (see :mod:`taskctl.hqp_kernels`) and one QP buffer per level
    (a backend may keep what it was given until its next call)."""

    def __init__(self, layout: RowLayout, levels: Sequence[Level]) -> None:
        table = layout.table
        most_eq = int((table[:, 1] - table[:, 0]).max(initial=0))
        most_in = int((table[:, 3] - table[:, 2]).max(initial=0))
        floats, ints = hqp_active_set.workspace_size(layout.n + most_in)
        self.ints = np.zeros(kernels.INT_SIZE + table.size + ints, dtype=np.int64)
        self.ints[: kernels.FREE] = layout.n, layout.n_eq, layout.n_in, most_eq, most_in
        self.ints[kernels.TABLE], self.ints[kernels.QP_INTS] = kernels.INT_SIZE, kernels.INT_SIZE + table.size
        self.table = self.ints[kernels.INT_SIZE : kernels.INT_SIZE + table.size].reshape(table.shape)
        """The layout's level table (the cascade's copy, in the int array)."""
        self.table[:] = table
        cascade = kernels.workspace_size(layout.n, layout.n_in, most_eq)
        self.floats = np.zeros(cascade + floats + layout.n + most_in)
        self.ints[kernels.QP_FLOATS] = cascade
        self.levels = np.zeros((len(levels), kernels.LEVEL_SIZE))
        """Each level's settings, time and report (see :data:`~taskctl.hqp_kernels.LEVEL_SIZE`)."""
        for row, lvl in zip(self.levels, levels, strict=True):
            row[: kernels.TIME] = max(lvl.damping, _MIN_DAMPING), lvl.singular_damping, lvl.singular_threshold
        self.times = self.levels[:, kernels.TIME]
        """Each level's time of the last solve [µs] (a view)."""
        self.report = self.levels[:, kernels.REPORT :]
        """Each level's residual, slack and active rows at the last solve's qdot (see
        :func:`~taskctl.hqp_kernels.level_report`; a view)."""
        self.qps = np.zeros((len(table), kernels.qp_size(layout.n, layout.n_in, most_in)))
        """One QP buffer per level (a backend may keep what it was given until its next call)."""
        self._problems: list[tuple[tuple[int, int], tuple[np.ndarray, ...]] | None] = [None] * len(table)

    def qp_level(self, layout: RowLayout, k: int, backend: Backend, tol: float) -> bool:
        """Solve level ``k`` (its normal equations in the workspace) as a QP over ``(dz, slack)`` (see
        :func:`~taskctl.hqp_kernels.qp_problem`) and move ``x`` to its optimum; False when the backend
        failed."""
        qp = self.qps[k]
        nv, nc = kernels.qp_problem(
            layout.buffer, layout.weights, self.table, k, tol, self.floats, self.ints, qp
        )
        y, ok = backend.solve(*self._problem(k, nv, nc))
        if not ok or y.shape != (nv,) or not np.isfinite(y).all():
            return False
        kernels.qp_step(self.floats, self.ints, y)
        return True

    def _problem(self, k: int, nv: int, nc: int) -> tuple[np.ndarray, ...]:
        """The arrays of level k's QP of nv variables and nc rows (views on its buffer, kept per size)."""
        kept = self._problems[k]
        if kept is None or kept[0] != (nv, nc):
            kept = self._problems[k] = ((nv, nc), kernels.qp_views(self.qps[k], nv, nc, self.ints))
        return kept[1]


class _Reported:
    """The numbers behind one solve's level reports, as the cascade computed them (a copy)."""

    def __init__(self, values: list[list[float]]) -> None:
        self._values = values

    def of(self, level: int) -> tuple[float, float, int]:
        """``(residual, slack, active)`` of a level."""
        residual, slack, active = self._values[level]
        return residual, slack, int(active)


def _elapsed_us(start: float) -> float:
    return (time.perf_counter() - start) * 1e6
