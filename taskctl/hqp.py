"""Strict hierarchical QP (HQP): a cascade of small QPs, one per stack level (Kanoun/Escande scheme).

Level ``k`` minimises, over the joint velocity ``qdot`` [rad/s],

    ½ Σ_task weight·‖slack‖² + ½ λ_k ‖qdot‖²

where every task row has a slack (the distance of ``A·qdot`` to ``[lower, upper]``), subject to the hard
limits' box and to what the higher levels fixed:

- their equality rows keep the value they reached (``E·qdot = E·qdot_k``): the cascade works in the null space
  ``qdot = x_k + Z·z`` of every fixed equality row (SVD of the reduced rows, relative rank tolerance);
- their inequality rows keep their bounds, widened to contain the value they reached (no row may get
  worse than at its level's optimum); joint-space rows (``A = I``) are folded into the box.

So a lower level never worsens a higher level's optimum (up to the solver tolerance). A level is solved in
closed form (Cholesky solve of its normal equations) when that optimum satisfies its inequality rows, the
fixed inequalities and the box; otherwise by the level's QP backend, whose workspace is kept across ticks.
Levels with zero damping get a 1e-12 floor so that the normal equations stay positive definite.

Per tick, the tasks' rows are copied into buffers laid out at the first solve (:mod:`taskctl.hqp_rows`), so
the rows a task returns need only be valid until its next ``rows`` call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import lapack

from taskctl.backends import Backend, make_backend
from taskctl.hqp_rows import LevelRows, RowLayout, all_true
from taskctl.solution import Solution, Solver, Status
from taskctl.stack import Level, Stack
from taskctl.task import Rows, State, Task

_MIN_DAMPING = 1e-12
_BOX_SLACK = 1e-5
"""How far [rad/s] the cascade's result may stray outside the hard-limit box before the solve fails.
The command is clamped into the box in any case; a regularised backend retry (daqp's proximal retry) can
leave a few 1e-6 rad/s of excess on a level whose optimum lies on the box."""
_NO_ROWS = np.zeros(0)
_NO_ROWS.flags.writeable = False


class HQP(Solver):
    """Strict lexicographic priority between the stack's levels, weighted sum within a level.

    Args:
        stack: the task stack (hard limits + levels).
        backend: QP backend of every level: ``daqp`` (default), ``proxqp``, ``osqp`` or ``qpsolvers:<name>``.
        tolerance: feasibility tolerance when accepting a closed-form step and when fixing a higher level's
            inequality rows [rad/s]; rows within ``max(tolerance, 1e-7)`` of a bound count as active.
        rank_tolerance: singular values below this fraction of the largest (or of 1) count as zero when
            fixing equality rows.
        closed_form: take the closed-form step whenever it is optimal (False: always call the backend).
        fallback: backend tried when a level's backend fails (degenerate or badly conditioned levels), or
            None. Its use is reported in ``Solution.message``.
    """

    def __init__(
        self,
        stack: Stack,
        backend: str = "daqp",
        *,
        tolerance: float = 1e-9,
        rank_tolerance: float = 1e-9,
        closed_form: bool = True,
        fallback: str | None = "qpsolvers:clarabel",
    ) -> None:
        super().__init__(stack)
        self.backend = backend
        self.name = f"hqp-{backend}"
        self.tolerance = tolerance
        self.rank_tolerance = rank_tolerance
        self.closed_form = closed_form
        self._backends: list[list[Backend]] = [
            [make_backend(name) for name in (backend, fallback) if name] for _ in stack.levels
        ]
        self._layout: RowLayout | None = None

    def reset(self) -> None:
        """Drop every level's backend workspace (warm start)."""
        for backends in self._backends:
            for backend in backends:
                backend.reset()

    def solve(self, state: State) -> Solution:
        """Joint velocities [rad/s] within the hard limits; a failed Solution (zero qdot) with the reason on
        wrongly shaped or non-finite rows and on a backend failure."""
        start = time.perf_counter()
        n = state.model.nq
        try:
            box_lo, box_hi = self.stack.bounds(state)
            if box_lo.shape != (n,) or not all_true(box_lo <= box_hi):  # (NaN fails the comparison)
                raise ValueError("the hard limits gave NaN or wrongly shaped bounds")
            layout = self._gather(state, n)
        except ValueError as exc:
            return Solution.failed(n, self.name, str(exc), _elapsed_us(start))
        cascade = _Cascade(box_lo, box_hi, self.tolerance, self.rank_tolerance)
        times, notes = [], []
        last = len(layout.levels) - 1
        for k, rows in enumerate(layout.levels):
            tick = time.perf_counter()
            damping = max(self.stack.levels[k].damping, _MIN_DAMPING)
            backends = self._backends[k]
            used = cascade.solve_level(rows, damping, backends, self.closed_form, k < last)
            if used is None:
                tried = ", ".join(b.name for b in backends)
                return Solution.failed(
                    n, self.name, f"level {k}: backend(s) {tried} failed", _elapsed_us(start)
                )
            if used > 0:
                notes.append(f"level {k}: {backends[0].name} failed, solved by {backends[used].name}")
            times.append((time.perf_counter() - tick) * 1e6)
        x = cascade.x
        qdot = np.maximum(x, box_lo)  # within the backends' tolerance already
        np.minimum(qdot, box_hi, out=qdot)
        clamped = np.subtract(qdot, x)
        if not np.abs(clamped, out=clamped).max() <= _BOX_SLACK:  # (also when x has NaN or ±inf entries)
            message = "no finite solution within the hard limits"
            return Solution.failed(n, self.name, message, _elapsed_us(start))
        reports = layout.reports(qdot, max(self.tolerance, 1e-7), times)
        return Solution(qdot, Status.OK, self.name, reports, _elapsed_us(start), "; ".join(notes))

    def _gather(self, state: State, n: int) -> RowLayout:
        """Every task's rows of this tick in the layout's buffers (a new layout when the stack or the rows'
        shapes or kinds changed); ``ValueError`` naming the task or level on wrong shapes or invalid rows."""
        levels = self.stack.levels
        layout = self._layout
        called: list[Rows | None] = []
        if layout is not None and layout.n == n and layout.update(levels, state, called) and layout.valid():
            return layout
        # Derived anew also when the rows are invalid for their kinds (e.g. lower == upper in an inequality
        # row written by a fast path): either they fit another layout, or they are invalid.
        rows = _all_rows(levels, state, called)
        layout = self._layout = RowLayout(levels, rows, n)
        layout.fill(levels, rows)  # (a layout always takes the rows it was derived from)
        if not layout.valid():
            names = [task.name for task, _ in levels[layout.invalid_level()].tasks]
            raise ValueError(f"non-finite rows in level {names}")
        return layout


def _all_rows(levels: list[Level], state: State, called: list[Rows | None]) -> list[list[Rows]]:
    """Every task's rows of this tick, level by level: those in ``called`` (task by task from the first; None
    for a task not called), the others from the tasks."""
    flat = iter(called)
    rows = []
    for level in levels:
        rows.append([_called_or_rows(next(flat, None), task, state) for task, _ in level.tasks])
    return rows


def _called_or_rows(called: Rows | None, task: Task, state: State) -> Rows:
    return task.rows(state) if called is None else called


@dataclass
class _NormalEquations:
    """A level's least-squares problem in the null-space coordinates ``dz``: ``H·dz = grad``.

    Attributes:
        H: the matrix, or a float ``h`` for ``h·I``.
        grad: the right-hand side (None for ``H·dz`` when H is a float).
        dz: its solution (None when the Cholesky factorisation failed).
        Ez: the level's equality rows in the null space (for fixing them); None for a level without equality
            rows and for a joint-space level (whose identity rows fix every joint velocity).
    """

    H: np.ndarray | float
    grad: np.ndarray | None
    dz: np.ndarray | None
    Ez: np.ndarray | None

    def matrix_and_gradient(self, r: int) -> tuple[np.ndarray, np.ndarray]:
        """``(H, grad)`` as an r×r matrix and a vector."""
        if isinstance(self.H, np.ndarray):
            return self.H, self.grad
        return self.H * np.eye(r), self.H * self.dz


class _Cascade:
    """One cascade: the current solution ``x``, the null-space basis ``Z`` of the fixed equality rows (None =
    identity), the box (narrowed by fixed joint-space rows) and the fixed rows ``G_lo ≤ G·x ≤ G_hi``."""

    def __init__(self, box_lo: np.ndarray, box_hi: np.ndarray, tol: float, rank_tol: float) -> None:
        # The start nearest to 0 within the box: the QPs' bounds, widened to contain x, keep the box then.
        self.x = np.maximum(box_lo, 0.0)
        np.minimum(self.x, box_hi, out=self.x)
        self.Z: np.ndarray | None = None
        self.tol, self.rank_tol = tol, rank_tol
        self._set_box(box_lo, box_hi)
        self.G: np.ndarray | None = None
        self.G_lo = self.G_hi = _NO_ROWS

    def _set_box(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo, self.hi = lo, hi
        self._widened: tuple[np.ndarray, np.ndarray] | None = None

    def _widened_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box widened by ``tol`` (computed when first needed after each change of the box)."""
        if self._widened is None:
            self._widened = (self.lo - self.tol, self.hi + self.tol)
        return self._widened

    def solve_level(
        self, rows: LevelRows, damping: float, backends: list[Backend], closed_form: bool, fix: bool
    ) -> int | None:
        """Solve one level, move ``x`` to its optimum, and fix what it determined (if ``fix``). Returns the
        index of the backend that solved it (0 also for the closed form), None when every backend failed."""
        Z = self.Z
        r = self.x.shape[0] if Z is None else Z.shape[1]
        if r == 0:
            return 0
        if closed_form and Z is None and self.G is None and not rows.E.shape[0] and rows.joint_c:
            self._joint_level(rows, damping, fix)
            return 0
        normal = self._normal_equations(rows, damping)
        used, dz = 0, normal.dz
        candidate = None if dz is None else self._moved(dz)
        if candidate is None or not closed_form or not self._feasible(candidate, rows):
            H, grad = normal.matrix_and_gradient(r)
            for used, backend in enumerate(backends):  # noqa: B007 - the index is returned
                dz = self._solve_qp(rows, H, grad, backend)
                if dz is not None:
                    break
            else:
                return None
            candidate = self._moved(dz)
        self.x = candidate
        if fix:
            self._fix(rows, normal.Ez)
        return used

    def _joint_level(self, rows: LevelRows, damping: float, fix: bool) -> None:
        """Solve a level of one joint-space inequality task while only the box is fixed, joint by joint, and
        fix it (if ``fix``): ``x = argmin w·dist(x, [lower, upper])² + λ·x²`` is ``w/(w + λ)`` of the point of
        ``[lower, upper]`` nearest to 0, clamped into the box (the objective is convex in each joint); the box
        then narrows to ``[lower, upper]`` widened to contain x (as :meth:`_fix` does)."""
        lower, upper = rows.lower, rows.upper
        x = np.maximum(lower, 0.0)  # the point nearest to 0 (lower < upper, as the layout checked)
        np.minimum(x, upper, out=x)
        weight = float(rows.c_weight[0])
        x *= weight / (weight + damping)
        np.maximum(x, self.lo, out=x)
        self.x = np.minimum(x, self.hi, out=x)
        if fix:
            lo, hi = np.minimum(lower, x), np.maximum(upper, x)
            self._set_box(np.maximum(lo, self.lo, out=lo), np.minimum(hi, self.hi, out=hi))

    def _moved(self, dz: np.ndarray) -> np.ndarray:
        """``x + Z·dz``."""
        return self.x + (dz if self.Z is None else self.Z.dot(dz))

    def _normal_equations(self, rows: LevelRows, damping: float) -> _NormalEquations:
        """The level's optimum without its inequality rows:
        ``(Zᵀ Eᵀ W E Z + λ I) dz = Zᵀ Eᵀ W (b − E x) − λ Zᵀ x``.

        A joint-space level (``E`` stacks identities) has ``H = (w_total + λ)·I``; a level without equality
        rows ``H = λ·I`` (the step removes x's free component)."""
        Z, x = self.Z, self.x
        if not rows.E.shape[0]:
            return _NormalEquations(damping, None, -(x if Z is None else Z.T.dot(x)), None)
        if rows.joint_e:
            h = rows.w_total + damping
            step = rows.S.dot(rows.b)  # dz = Zᵀ (S·b / h − x)
            step /= h
            step -= x
            return _NormalEquations(h, None, step if Z is None else Z.T.dot(step), None)
        Ez = rows.E if Z is None else rows.E.dot(Z)
        WEz = Ez if rows.unit_weights else rows.e_weight[:, None] * Ez
        H = Ez.T.dot(WEz)
        H += _scaled_identity(H.shape[0], damping)
        if Z is None:  # Eᵀ W (b − E x) − λ x = Eᵀ W b − H x
            grad = WEz.T.dot(rows.b) - H.dot(x)
        else:
            grad = WEz.T.dot(rows.b - rows.E.dot(x)) - damping * Z.T.dot(x)
        _, dz, info = lapack.dposv(H, grad)
        return _NormalEquations(H, grad, dz if info == 0 else None, Ez)

    def _feasible(self, x: np.ndarray, rows: LevelRows) -> bool:
        """True when ``x`` satisfies the box, the fixed rows and the level's inequality rows (within tol)."""
        tol = self.tol
        if _outside(x, *self._widened_box()):
            return False
        if self.G is not None and _outside(self.G.dot(x), self.G_lo - tol, self.G_hi + tol):
            return False
        if rows.C.shape[0]:
            Cx = x if rows.joint_c else rows.C.dot(x)
            return not _outside(Cx, rows.lower - tol, rows.upper + tol)
        return True

    def _solve_qp(
        self, rows: LevelRows, H: np.ndarray, grad: np.ndarray, backend: Backend
    ) -> np.ndarray | None:
        """The level as a QP over ``(dz, slack)`` (its inequality rows with slack, the fixed rows and the box,
        all with ``tol`` of room); returns dz."""
        Z, x, tol = self.Z, self.x, self.tol
        r, p, g = H.shape[0], rows.C.shape[0], 0 if self.G is None else self.G.shape[0]
        box_rows = 0 if Z is None else Z.shape[0]
        H_qp = np.zeros((r + p, r + p))
        H_qp[:r, :r] = H
        np.fill_diagonal(H_qp[r:, r:], rows.c_weight)
        g_qp = np.zeros(r + p)
        g_qp[:r] = -grad
        A = np.zeros((p + g + box_rows, r + p))
        lower, upper = np.empty(A.shape[0]), np.empty(A.shape[0])
        Cx = rows.C.dot(x)
        A[:p, :r] = rows.C if Z is None else rows.C.dot(Z)
        np.fill_diagonal(A[:p, r:], 1.0)  # each inequality row's slack
        lower[:p], upper[:p] = rows.lower - Cx, rows.upper - Cx
        # dz = 0 is always feasible: the fixed rows' and the box's bounds are widened to contain x.
        if g:
            Gx = self.G.dot(x)
            A[p : p + g, :r] = self.G if Z is None else self.G.dot(Z)
            lower[p : p + g] = np.minimum(self.G_lo - Gx, 0.0) - tol
            upper[p : p + g] = np.maximum(self.G_hi - Gx, 0.0) + tol
        box_lo, box_hi = np.minimum(self.lo - x, 0.0) - tol, np.maximum(self.hi - x, 0.0) + tol
        var_lo, var_hi = np.full(r + p, -np.inf), np.full(r + p, np.inf)
        if Z is None:
            var_lo[:r], var_hi[:r] = box_lo, box_hi
        else:
            A[p + g :, :r] = Z
            lower[p + g :], upper[p + g :] = box_lo, box_hi
        # Rows that vanish in the null space are fixed by higher levels (and hold at x): drop them.
        keep = np.abs(A).max(axis=1) > 1e-12
        if not keep.all():
            A, lower, upper = A[keep], lower[keep], upper[keep]
        y, ok = backend.solve(H_qp, g_qp, A, lower, upper, var_lo, var_hi)
        if not ok or not np.isfinite(y).all():
            return None
        return y[:r]

    def _fix(self, rows: LevelRows, Ez: np.ndarray | None) -> None:
        """Keep the level's inequality rows, relaxed to contain what they reached (no row may get worse), and
        its equality rows' values (restrict ``Z`` to their null space)."""
        x = self.x
        if rows.C.shape[0]:
            Cx = x if rows.joint_c else rows.C.dot(x)
            lower, upper = np.minimum(rows.lower, Cx), np.maximum(rows.upper, Cx)
            if rows.joint_c:
                self._set_box(np.maximum(self.lo, lower), np.minimum(self.hi, upper))
            else:
                self.G = rows.C.copy() if self.G is None else np.vstack([self.G, rows.C])
                self.G_lo = np.concatenate([self.G_lo, lower])
                self.G_hi = np.concatenate([self.G_hi, upper])
        if Ez is None and rows.E.shape[0]:  # a joint-space level: identity rows fix every joint velocity
            self.Z = np.zeros((x.shape[0], 0))
        elif Ez is not None:
            null = _null_space(Ez, self.rank_tol)
            self.Z = null if self.Z is None else self.Z.dot(null)


def _null_space(M: np.ndarray, rank_tol: float) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of ``M``: singular values below ``rank_tol`` times the
    largest (or 1) count as zero."""
    _, s, Vt, info = lapack.dgesvd(M, full_matrices=1, lwork=_svd_work(*M.shape))
    if info != 0:
        _, s, Vt = np.linalg.svd(M)
    rank = np.count_nonzero(s > rank_tol * max(s[0], 1.0))
    return Vt[rank:].T


@lru_cache(maxsize=64)
def _scaled_identity(n: int, scale: float) -> np.ndarray:
    """The read-only matrix ``scale·I`` (n×n)."""
    matrix = scale * np.eye(n)
    matrix.flags.writeable = False
    return matrix


@lru_cache(maxsize=64)
def _svd_work(m: int, n: int) -> int:
    """LAPACK's optimal workspace size of ``dgesvd`` for an m×n matrix."""
    work, info = lapack.dgesvd_lwork(m, n)
    return max(int(work), 1) if info == 0 else max(3 * min(m, n) + max(m, n), 5 * min(m, n), 1)


def _outside(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """True when some value lies below ``lower`` or above ``upper``."""
    return np.count_nonzero((values < lower) | (values > upper)) > 0


def _elapsed_us(start: float) -> float:
    return (time.perf_counter() - start) * 1e6
