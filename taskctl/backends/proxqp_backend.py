"""ProxQP (proxsuite dense, BSD-2) with a persistent workspace and warm start from the previous result."""

from __future__ import annotations

import numpy as np
from numba import njit
from proxsuite import proxqp

from taskctl.backends.base import Backend


class ProxqpBackend(Backend):
    """proxsuite's dense ProxQP, initialised once per problem size, then ``update`` + warm start.

    ProxQP stops on its primal and dual residuals only, so a warm start's stale multipliers can make it
    report success at a point that is not optimal (a multiplier on an inactive side, or of the wrong sign;
    on ``random-reach``, 4 % of the calls, objectives up to 0.17 above the optimum). A result is therefore
    accepted only if it is complementary too (:func:`_complementary`): then it is the optimum of the problem
    with bounds moved by at most ``complementarity_tol``. A rejected warm solve is redone in a new
    workspace, without initial guess; if that fails too, so does the call (and the HQP falls back).

    The defaults were chosen on ``random-reach`` (its two QP levels, 20,801 calls; 99 of them fail).

    Args:
        eps_abs: absolute tolerance of the residuals (``eps_rel`` is 0). The HQP's levels are often pinned
            to slivers 2e-9 wide (higher levels' rows widened by its 1e-9 tolerance), where ProxQP often
            fails to reach 1e-9 (on a third of the second level's calls) but reaches 1e-8 in a few
            iterations.
        max_iter: cap on the outer iterations: a solve that needs more mostly never converges, and fails
            fast (proxsuite's default, 10,000, let a level run for tens of milliseconds).
        max_iter_in: cap on the inner iterations of each outer one (proxsuite's default is 1,500).
        mu_in: inequality penalty that each warm solve starts from (820 failures when it keeps the previous
            solve's final one, 1,100 from proxsuite's default 0.1).
        complementarity_tol: of the acceptance test [row units: of the bounds and multipliers].
    """

    name = "proxqp"

    def __init__(
        self,
        eps_abs: float = 1e-8,
        max_iter: int = 30,
        max_iter_in: int = 10,
        mu_in: float = 1e-6,
        complementarity_tol: float = 1e-8,
    ) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self.max_iter_in = max_iter_in
        self.mu_in = mu_in
        self.complementarity_tol = complementarity_tol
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
        bounds = (lower, upper, box_lo, box_hi)
        if self._qp is not None and self._shape == A.shape:
            self._qp.update(H, g, None, None, A, lower, upper, box_lo, box_hi, mu_in=self.mu_in)
            self._qp.solve()
            if self._accepted(A, *bounds):
                return self._qp.results.x.copy(), True
        # First call, a new size, or a rejected warm solve: a new workspace (a solve without initial guess
        # on the old one is not deterministic: its outcome varied from process to process).
        self._setup(H, g, A, *bounds)
        return self._qp.results.x.copy(), self._accepted(A, *bounds)

    def _setup(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, *bounds: np.ndarray) -> None:
        """A new workspace for A's shape, solved without initial guess."""
        m, n = A.shape
        qp = proxqp.dense.QP(n, 0, m, True)
        settings = qp.settings
        settings.eps_abs = self.eps_abs
        settings.eps_rel = 0.0
        settings.eps_primal_inf = 1e-15  # (its default 1e-4 declares the HQP's slivers infeasible)
        settings.verbose = False
        settings.max_iter = self.max_iter
        settings.max_iter_in = self.max_iter_in
        settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        qp.init(H, g, None, None, A, *bounds)
        qp.solve()
        # (Switched only now: switching between init and the first solve crashes proxsuite 0.8.)
        settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._qp, self._shape = qp, A.shape

    def _accepted(self, A: np.ndarray, *bounds: np.ndarray) -> bool:
        """Solved, and complementary on the rows and on the box."""
        results = self._qp.results
        if results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            return False
        return _complementary(results.z, A, results.x, *bounds, self.complementarity_tol)

    def reset(self) -> None:
        self._qp = None
        self._shape = None


@njit(cache=True)
def _complementary(
    z: np.ndarray,
    A: np.ndarray,
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    tol: float,
) -> bool:
    """Whether every multiplier beyond ``tol`` belongs to a side within ``tol`` of its row's value (ProxQP's
    signs: z > 0 for the upper side, z < 0 for the lower one; z lists A's rows, then the box's). Compiled:
    in numpy, this test cost 18 µs a call."""
    m, n = A.shape
    for i in range(m + n):
        if i < m:
            value, lo, hi = 0.0, lower[i], upper[i]
            for j in range(n):
                value += A[i, j] * x[j]
        else:
            value, lo, hi = x[i - m], box_lo[i - m], box_hi[i - m]
        if (z[i] > tol and hi - value > tol) or (z[i] < -tol and value - lo > tol):
            return False
    return True
