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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import lapack

from taskctl.backends import Backend, make_backend
from taskctl.solution import LevelReport, Solution, Solver, Status
from taskctl.stack import Level, Stack
from taskctl.task import Rows, State

_MIN_DAMPING = 1e-12


@dataclass
class LevelRows:
    """One level's rows, validated and split by kind, each row with its task's weight.

    Attributes:
        E, b, e_weight: equality rows ``E·qdot = b``.
        C, lower, upper, c_weight: inequality rows ``lower ≤ C·qdot ≤ upper`` (±inf for a free side).
        joint_c: the inequality rows are one joint-space task (``C = I``), so they can be folded into the box.
    """

    E: np.ndarray
    b: np.ndarray
    e_weight: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    c_weight: np.ndarray
    joint_c: bool

    @classmethod
    def gather(cls, level: Level, state: State, n: int) -> LevelRows:
        """Collect every task's rows; ``ValueError`` naming the task(s) on wrong shapes or non-finite rows."""
        eq: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        ineq: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for task, weight in level.tasks:
            rows = task.rows(state)
            _check(task.name, rows, n)
            if rows.lower is rows.upper:
                eq.append((rows.A, rows.lower, _weights(weight, rows.m)))
                continue
            is_eq = rows.lower == rows.upper
            if is_eq.any():
                keep = ~is_eq
                eq.append((rows.A[is_eq], rows.lower[is_eq], _weights(weight, int(is_eq.sum()))))
                ineq.append(
                    (rows.A[keep], rows.lower[keep], rows.upper[keep], _weights(weight, int(keep.sum())))
                )
            else:
                ineq.append((rows.A, rows.lower, rows.upper, _weights(weight, rows.m)))
        E, b, e_weight = _concat(eq, n, 2)
        C, lower, upper, c_weight = _concat(ineq, n, 3)
        joint_c = len(ineq) == 1 and C.shape == (n, n) and bool((_identity(n) == C).all())
        levels = cls(E, b, e_weight, C, lower, upper, c_weight, joint_c)
        if not levels.finite():
            raise ValueError(f"non-finite rows in level {[t.name for t, _ in level.tasks]}")
        return levels

    def finite(self) -> bool:
        """True when every matrix entry and equality value is finite and every inequality has lower ≤ upper
        (NaN fails), with no +inf lower or −inf upper."""
        # A sum is non-finite when any term is NaN or ±inf (or the sum overflows: junk rows anyway).
        ok = math.isfinite(self.E.sum() + self.b.sum())
        if ok and self.C.shape[0]:
            ok = math.isfinite(self.C.sum()) and self.lower.max() < np.inf and self.upper.min() > -np.inf
            ok = ok and bool((self.lower <= self.upper).all())
        return ok

    def report(self, x: np.ndarray, tol: float, time_us: float) -> LevelReport:
        """Residual, largest slack and active inequality rows at ``x``."""
        residual, slack, active = 0.0, 0.0, 0
        if self.E.shape[0]:
            eq = self.E @ x - self.b
            residual = float(self.e_weight @ (eq * eq))
            slack = float(np.abs(eq).max())
        if self.C.shape[0]:
            Cx = x if self.joint_c else self.C @ x
            outside = np.maximum(self.lower - Cx, Cx - self.upper)  # ≤ 0 where the row holds
            ineq = np.maximum(outside, 0.0)
            residual += float(self.c_weight @ (ineq * ineq))
            slack = max(slack, float(ineq.max()))
            active = int((outside >= -tol).sum())
        return LevelReport(residual, slack, active, Status.OK, time_us)


def _check(name: str, rows: Rows, n: int) -> None:
    m = rows.lower.shape[0] if rows.lower.ndim == 1 else -1
    if rows.A.shape != (m, n) or rows.upper.shape != (m,):
        shapes = f"A{rows.A.shape}, lower{rows.lower.shape}, upper{rows.upper.shape}"
        raise ValueError(f"task {name}: rows of shapes {shapes} for {n} joints")


@lru_cache(maxsize=8)
def _identity(n: int) -> np.ndarray:
    return np.eye(n)


@lru_cache(maxsize=8)
def _empty_rows(n: int) -> np.ndarray:
    return np.zeros((0, n))


_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False


@lru_cache(maxsize=256)
def _weights(weight: float, m: int) -> np.ndarray:
    """A read-only vector of m copies of a task weight."""
    values = np.full(m, weight)
    values.flags.writeable = False
    return values


def _concat(parts: list[tuple[np.ndarray, ...]], n: int, vectors: int) -> tuple[np.ndarray, ...]:
    """Concatenate ``(A, v1, …)`` row blocks; empty ``(0×n, …)`` arrays when there are none."""
    if not parts:
        return (_empty_rows(n), *(_EMPTY,) * vectors)
    if len(parts) == 1:
        return parts[0]
    return tuple(np.concatenate(items) for items in zip(*parts, strict=True))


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
            if box_lo.shape != (n,) or not (box_lo <= box_hi).all():  # (NaN fails the comparison)
                raise ValueError("the hard limits gave NaN or wrongly shaped bounds")
            levels = [LevelRows.gather(level, state, n) for level in self.stack.levels]
        except ValueError as exc:
            return Solution.failed(n, self.name, str(exc), _elapsed_us(start))
        cascade = _Cascade(box_lo, box_hi, self.tolerance, self.rank_tolerance)
        times, notes = [], []
        last = len(levels) - 1
        for k, rows in enumerate(levels):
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
            times.append(_elapsed_us(tick))
        x = cascade.x
        qdot = np.minimum(np.maximum(x, box_lo), box_hi)  # within the backends' tolerance already
        if not np.isfinite(qdot).all() or np.abs(qdot - x).max() > 1e-6:
            message = "no finite solution within the hard limits"
            return Solution.failed(n, self.name, message, _elapsed_us(start))
        tol = max(self.tolerance, 1e-7)
        reports = [rows.report(qdot, tol, t) for rows, t in zip(levels, times, strict=True)]
        return Solution(qdot, Status.OK, self.name, reports, _elapsed_us(start), "; ".join(notes))


class _Cascade:
    """One cascade: the current solution ``x``, the null-space basis ``Z`` of the fixed equality rows (None =
    identity), the box (narrowed by fixed joint-space rows) and the fixed rows ``G_lo ≤ G·x ≤ G_hi``."""

    def __init__(self, box_lo: np.ndarray, box_hi: np.ndarray, tol: float, rank_tol: float) -> None:
        n = box_lo.shape[0]
        self.x = np.zeros(n)
        self.Z: np.ndarray | None = None
        self.lo, self.hi = box_lo, box_hi
        self.lo_tol, self.hi_tol = box_lo - tol, box_hi + tol
        self.G = _empty_rows(n)
        self.G_lo = self.G_hi = _EMPTY
        self.tol, self.rank_tol = tol, rank_tol

    def solve_level(
        self, rows: LevelRows, damping: float, backends: list[Backend], closed_form: bool, fix: bool
    ) -> int | None:
        """Solve one level, move ``x`` to its optimum, and fix what it determined (if ``fix``). Returns the
        index of the backend that solved it (0 also for the closed form), None when every backend failed."""
        Z, x = self.Z, self.x
        r = x.shape[0] if Z is None else Z.shape[1]
        used = 0
        if r == 0:
            return used
        Ez = rows.E if Z is None else rows.E @ Z
        if Ez.shape[0]:  # normal equations (Zᵀ Eᵀ W E Z + λ I) dz = Zᵀ Eᵀ W (b − E x) − λ Zᵀ x
            H = Ez.T @ (rows.e_weight[:, None] * Ez)
            H.flat[:: r + 1] += damping
            grad = Ez.T @ (rows.e_weight * (rows.b - rows.E @ x)) - damping * (x if Z is None else Z.T @ x)
            _, dz, info = lapack.dposv(H, grad)
        else:  # damping only: the step removes x's free component
            dz, info = -(x if Z is None else Z.T @ x), 0
            H = grad = None
        candidate = x + (dz if Z is None else Z @ dz)
        if info != 0 or not closed_form or not self._feasible(candidate, rows):
            if H is None:
                H, grad = damping * np.eye(r), damping * dz
            for used, backend in enumerate(backends):  # noqa: B007 - the index is returned
                dz = self._solve_qp(rows, H, grad, backend)
                if dz is not None:
                    break
            else:
                return None
            candidate = x + (dz if Z is None else Z @ dz)
        self.x = candidate
        if fix:
            self._fix(rows, Ez)
        return used

    def _feasible(self, x: np.ndarray, rows: LevelRows) -> bool:
        tol = self.tol
        if (x < self.lo_tol).any() or (x > self.hi_tol).any():
            return False
        if self.G.shape[0]:
            Gx = self.G @ x
            if (Gx < self.G_lo - tol).any() or (Gx > self.G_hi + tol).any():
                return False
        if rows.C.shape[0]:
            Cx = x if rows.joint_c else rows.C @ x
            return not ((Cx < rows.lower - tol).any() or (Cx > rows.upper + tol).any())
        return True

    def _solve_qp(
        self, rows: LevelRows, H: np.ndarray, grad: np.ndarray, backend: Backend
    ) -> np.ndarray | None:
        """The level as a QP over ``(dz, slack)`` (its inequality rows with slack, the fixed rows and the box,
        all with ``tol`` of room); returns dz."""
        Z, x = self.Z, self.x
        r, p = H.shape[0], rows.C.shape[0]
        Cz = rows.C if Z is None else rows.C @ Z
        H_qp = np.zeros((r + p, r + p))
        H_qp[:r, :r] = H
        H_qp.flat[r * (r + p + 1) :: r + p + 1] = rows.c_weight
        g_qp = np.concatenate([-grad, np.zeros(p)])
        blocks = [np.hstack([Cz, np.eye(p)])]
        lower, upper = [rows.lower - rows.C @ x], [rows.upper - rows.C @ x]
        if self.G.shape[0]:
            Gx = self.G @ x
            blocks.append(np.hstack([self.G if Z is None else self.G @ Z, np.zeros((self.G.shape[0], p))]))
            lower.append(np.minimum(self.G_lo - Gx, 0.0) - self.tol)
            upper.append(np.maximum(self.G_hi - Gx, 0.0) + self.tol)
        free = np.full(p, np.inf)
        # dz = 0 is always feasible: the bounds are widened to contain x (within the backends' tolerance).
        box_lo, box_hi = np.minimum(self.lo - x, 0.0) - self.tol, np.maximum(self.hi - x, 0.0) + self.tol
        if Z is None:
            var_lo, var_hi = np.concatenate([box_lo, -free]), np.concatenate([box_hi, free])
        else:
            blocks.append(np.hstack([Z, np.zeros((Z.shape[0], p))]))
            lower.append(box_lo)
            upper.append(box_hi)
            var_lo, var_hi = np.full(r + p, -np.inf), np.full(r + p, np.inf)
        A, lower, upper = np.vstack(blocks), np.concatenate(lower), np.concatenate(upper)
        # Rows that vanish in the null space are fixed by higher levels (and hold at x): drop them.
        keep = np.abs(A).max(axis=1) > 1e-12
        if not keep.all():
            A, lower, upper = A[keep], lower[keep], upper[keep]
        y, ok = backend.solve(H_qp, g_qp, A, lower, upper, var_lo, var_hi)
        if not ok or not np.isfinite(y).all():
            return None
        return y[:r]

    def _fix(self, rows: LevelRows, Ez: np.ndarray) -> None:
        """Keep the level's inequality rows, relaxed to contain what they reached (no row may get worse), and
        its equality rows' values (restrict ``Z`` to their null space)."""
        if rows.C.shape[0]:
            Cx = self.x if rows.joint_c else rows.C @ self.x
            lower, upper = np.minimum(rows.lower, Cx), np.maximum(rows.upper, Cx)
            if rows.joint_c:
                self.lo, self.hi = np.maximum(self.lo, lower), np.minimum(self.hi, upper)
                self.lo_tol, self.hi_tol = self.lo - self.tol, self.hi + self.tol
            else:
                self.G = np.vstack([self.G, rows.C])
                self.G_lo = np.concatenate([self.G_lo, lower])
                self.G_hi = np.concatenate([self.G_hi, upper])
        if Ez.shape[0]:
            _, s, Vt, info = lapack.dgesvd(Ez, full_matrices=1)
            if info != 0:
                _, s, Vt = np.linalg.svd(Ez)
            rank = int((s > self.rank_tol * max(s[0], 1.0)).sum())
            null = Vt[rank:].T
            self.Z = null if self.Z is None else self.Z @ null


def _elapsed_us(start: float) -> float:
    return (time.perf_counter() - start) * 1e6
