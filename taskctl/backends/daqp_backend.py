"""DAQP (dual active set, MIT) through its native ``daqp.Model`` workspace."""

from __future__ import annotations

from functools import lru_cache

import daqp
import numpy as np

from taskctl.backends.base import Backend


class DaqpBackend(Backend):
    """DAQP with a workspace set up once per problem size and updated afterwards (the active set of the
    previous solve is the warm start). A failed (or non-finite) warm solve is redone from scratch, a failed
    cold solve once more with proximal-point regularisation, which copes with nearly singular Hessians and
    degenerate (dependent) active rows.

    Args:
        primal_tol: primal feasibility tolerance.
        retry_eps_prox: proximal regularisation of the retry.
        eta_prox: stopping tolerance of the retry's proximal iterations. daqp's default left levels with
            (near) zero damping ≈1e-5 off in x; on random hierarchies, a higher level that far off moved a
            lower one's optimum by up to 1e-5 (relative): 1e-9 halved those cases.
    """

    name = "daqp"

    def __init__(
        self, primal_tol: float = 1e-9, retry_eps_prox: float = 1e-5, eta_prox: float = 1e-9
    ) -> None:
        self.primal_tol = primal_tol
        self.retry_eps_prox = retry_eps_prox
        self.eta_prox = eta_prox
        self._model: daqp.Model | None = None
        self._shape: tuple[int, int] | None = None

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
        if not A.shape[0]:  # a box-only problem gets one free row: an update needs rows (a setup costs 2×)
            A, lower, upper = _free_row(A.shape[1])
        bupper = np.concatenate([box_hi, upper])
        blower = np.concatenate([box_lo, lower])
        if self._model is not None and self._shape == A.shape:
            self._model.update(H=H, f=g, A=A, bupper=bupper, blower=blower)
            x, _, exitflag, _ = self._model.solve()
            if exitflag >= 1 and np.isfinite(x).all():  # a warm update can return NaN: then start afresh
                return np.asarray(x), True
        self._model, self._shape = None, None
        for eps_prox in (0.0, self.retry_eps_prox):
            model = daqp.Model()
            model.settings = {"primal_tol": self.primal_tol, "eps_prox": eps_prox, "eta_prox": self.eta_prox}
            if model.setup(H, g, A, bupper, blower)[0] >= 0:
                x, _, exitflag, _ = model.solve()
                if exitflag >= 1 and np.isfinite(x).all():
                    self._model, self._shape = model, A.shape
                    return np.asarray(x), True
        return np.zeros(H.shape[0]), False

    def reset(self) -> None:
        self._model = None
        self._shape = None


@lru_cache(maxsize=8)
def _free_row(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One row ``-inf ≤ 0·x ≤ inf`` on n variables (shared: daqp takes writeable buffers but only reads)."""
    return np.zeros((1, n)), np.array([-np.inf]), np.array([np.inf])
