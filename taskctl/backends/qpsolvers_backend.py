"""Any solver of ``qpsolvers`` by name (convenient, but it converts and sets up at every call: slow)."""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
from qpsolvers.warnings import SparseConversionWarning

from taskctl.backends.base import Backend


class QpsolversBackend(Backend):
    """``qpsolvers.solve_qp`` with a named solver; two-sided rows become ``G x ≤ h`` rows (free sides dropped)

    Args:
        solver: a name from ``qpsolvers.available_solvers``.
        options: solver settings passed through (e.g. tolerances).
    """

    def __init__(self, solver: str, **options: float) -> None:
        if solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"qpsolvers solver {solver!r} is not installed; available: {qpsolvers.available_solvers}"
            )
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self.options = options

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
        has_upper, has_lower = np.isfinite(upper), np.isfinite(lower)
        G = np.vstack([A[has_upper], -A[has_lower]])
        h = np.concatenate([upper[has_upper], -lower[has_lower]])
        with warnings.catch_warnings():  # sparse-API solvers convert the dense matrices (a known cost)
            warnings.simplefilter("ignore", SparseConversionWarning)
            x = qpsolvers.solve_qp(
                H,
                g,
                G if G.shape[0] else None,
                h if G.shape[0] else None,
                lb=box_lo,
                ub=box_hi,
                solver=self.solver,
                **self.options,
            )
        if x is None:
            return np.zeros(H.shape[0]), False
        return np.asarray(x), True
