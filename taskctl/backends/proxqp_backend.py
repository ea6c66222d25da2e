"""ProxQP (proxsuite dense, BSD-2) with a persistent workspace and warm start from the previous result."""

from __future__ import annotations

import numpy as np
from proxsuite import proxqp

from taskctl.backends.base import Backend


class ProxqpBackend(Backend):
    """proxsuite's dense ProxQP, initialised once per problem size, then ``update`` + warm start.

    Args:
        eps_abs: absolute tolerance (the default 1e-5 of proxsuite is far too loose for IK QPs).
        max_iter: iteration cap (proxsuite's default, 10,000, lets a badly conditioned level run for tens of
            milliseconds; a capped solve reports failure and the HQP falls back).
        max_iter_in: cap on the inner iterations of each outer one (proxsuite's default, 1,500, let single
            solves of a 7-variable level take 0.3 s on ``random-reach``).
    """

    name = "proxqp"

    def __init__(self, eps_abs: float = 1e-9, max_iter: int = 200, max_iter_in: int = 100) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self.max_iter_in = max_iter_in
        self._qp: proxqp.dense.QP | None = None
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
        if self._qp is not None and self._shape == A.shape:
            self._qp.update(H, g, None, None, A, lower, upper, box_lo, box_hi)
            self._qp.solve()
            if self._solved():
                return self._qp.results.x.copy(), True
        # First call, a new size, or a failed warm start (it can wrongly report infeasibility): start afresh.
        m, n = A.shape
        qp = proxqp.dense.QP(n, 0, m, True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.verbose = False
        qp.settings.max_iter = self.max_iter
        qp.settings.max_iter_in = self.max_iter_in
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.init(H, g, None, None, A, lower, upper, box_lo, box_hi)
        qp.solve()
        self._qp, self._shape = qp, A.shape
        return qp.results.x.copy(), self._solved()

    def _solved(self) -> bool:
        return self._qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED

    def reset(self) -> None:
        self._qp = None
        self._shape = None
