"""Clarabel (interior point, Apache-2.0) through its native interface, CSC matrices built directly."""

from __future__ import annotations

from functools import cache

import clarabel
import numpy as np
import scipy.sparse as sp

from taskctl.backends.base import Backend
from taskctl.hqp_rows import identity


class ClarabelBackend(Backend):
    """Clarabel on ``G x ≤ h``: the rows ``[A; -A; I; -I]`` of the finite sides only, in a nonnegative cone.

    An interior-point method has no warm start, but the solver is kept while the problem's structure (shape
    and which sides are finite) stays the same, and its data are updated in place: that skips the set-up
    (≈ 80 µs of the ≈ 150 µs of a fresh solve of an HQP level). The matrices are stored dense (every entry,
    zeros too) so that an update can replace all values.

    The HQP's level QPs omit their objective's constant, which can be large (rows scaled up to 1e2 and
    far from met): a relative duality gap of 1e-8 then left residuals 1e-3 (relative) above the optimum.
    The gap is therefore asked to 1e-10 absolute and 1e-14 relative, and a solve that stalls short of that
    but within 1e-8 absolute (1e-12 relative; ``AlmostSolved``, at the ``reduced`` tolerances) is accepted.
    Its static regularisation is 1e-12 (not 1e-8): a level whose Hessian has eigenvalues from 1e5 down to the
    1e-12 damping floor (rows scaled by 1e2, fewer rows than joints, the box active) otherwise stalled
    AlmostSolved 8 % above its optimum.

    Args:
        tol: Clarabel's absolute duality-gap tolerance (the relative one is ``1e-4·tol``).
        feasibility_tol: primal and dual feasibility tolerance.
        reduced_tol: the absolute gap and the feasibility tolerance of an ``AlmostSolved`` result (its
            relative gap: ``1e-4·reduced_tol``).
        max_iter: iteration limit (Clarabel's default).
    """

    name = "clarabel"

    def __init__(
        self,
        tol: float = 1e-10,
        feasibility_tol: float = 1e-9,
        reduced_tol: float = 1e-8,
        max_iter: int = 200,
    ) -> None:
        settings = self.settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # (required for data updates; infinite sides are dropped here)
        settings.static_regularization_constant = 1e-12
        settings.max_iter = max_iter
        settings.tol_gap_abs, settings.tol_gap_rel, settings.tol_feas = tol, 1e-4 * tol, feasibility_tol
        settings.reduced_tol_gap_abs = settings.reduced_tol_feas = reduced_tol
        settings.reduced_tol_gap_rel = 1e-4 * reduced_tol
        self._solver: clarabel.DefaultSolver | None = None
        self._structure: tuple[tuple[int, int], bytes] | None = None

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        A: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        box_lo: np.ndarray,
        box_hi: np.ndarray,
    ) -> tuple[np.ndarray, bool]:
        """See :meth:`Backend.solve`."""
        n = H.shape[0]
        eye, triu = identity(n), _upper_indices(n)
        sides = [(A, upper, 1.0), (A, lower, -1.0), (eye, box_hi, 1.0), (eye, box_lo, -1.0)]
        finite = [np.isfinite(bound) for _, bound, _ in sides]
        G = np.concatenate([sign * rows[keep] for (rows, _, sign), keep in zip(sides, finite, strict=True)])
        h = np.concatenate([sign * bound[keep] for (_, bound, sign), keep in zip(sides, finite, strict=True)])
        structure = (A.shape, np.concatenate(finite).tobytes())
        if self._solver is not None and structure == self._structure:
            self._solver.update(P=H[triu], q=g, A=G.ravel(order="F"), b=h)
            result = self._solver.solve()
            if result.status in _ACCEPTED:
                return np.asarray(result.x), True
        # First call, a new structure, or a failed update: an update keeps the scaling (equilibration) of the
        # first problem, which now and then leaves a later one AlmostSolved; a fresh solver copes.
        P, cones = _upper_csc(H, triu), [clarabel.NonnegativeConeT(h.size)] if h.size else []
        self._solver = clarabel.DefaultSolver(P, g, _dense_csc(G), h, cones, self.settings)
        self._structure = structure
        result = self._solver.solve()
        return np.asarray(result.x), result.status in _ACCEPTED

    def reset(self) -> None:
        self._solver = None
        self._structure = None


_ACCEPTED = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)


@cache
def _upper_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, columns)`` of the upper triangle of an n × n matrix, in column-major (CSC) order."""
    columns, rows = np.tril_indices(n)
    return rows, columns


def _upper_csc(H: np.ndarray, triu: tuple[np.ndarray, np.ndarray]) -> sp.csc_matrix:
    """The upper triangle of H, every entry stored (``triu``: its indices in CSC order)."""
    n = H.shape[0]
    return sp.csc_matrix((H[triu], triu[0], np.r_[0, np.cumsum(np.arange(1, n + 1))]), shape=(n, n))


def _dense_csc(M: np.ndarray) -> sp.csc_matrix:
    """M in CSC format with every entry stored (zeros too)."""
    m, n = M.shape
    return sp.csc_matrix((M.ravel(order="F"), np.tile(np.arange(m), n), np.arange(n + 1) * m), shape=(m, n))
