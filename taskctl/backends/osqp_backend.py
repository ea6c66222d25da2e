"""OSQP (ADMM, Apache-2.0), native interface: set up once per size, then ``update`` + warm start."""

from __future__ import annotations

import io
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import osqp
import scipy.sparse as sp

from taskctl.backends.base import Backend


class _Discard(io.TextIOBase):
    """A text stream that drops whatever is written to it."""

    def write(self, text: str) -> int:
        return len(text)


_DISCARD = _Discard()
_INFINITY = osqp.constant("OSQP_INFTY")


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence OSQP 1.1's "Polishing not needed" message, which a solve prints through Python's
    ``sys.stdout`` even when not verbose: swapping ``sys.stdout`` costs no system call (redirecting file
    descriptor 1 cost six a solve). Other threads' prints during the solve are dropped too."""
    saved, sys.stdout = sys.stdout, _DISCARD
    try:
        yield
    finally:
        sys.stdout = saved


class OsqpBackend(Backend):
    """OSQP on a fixed dense sparsity pattern (so that an update can replace all values), box bounds as
    identity rows, warm-started from the previous solution, with polishing.

    After the set-up, updates and solves go straight to the compiled solver (``OSQP._solver``, osqp ≥ 1.0):
    the Python wrapper's ``update`` and ``solve`` (bound clipping, a derivative cache, a namespace of the
    solver's info) cost ≈ 20 µs a call, more than the solve of an HQP level itself.

    Args:
        eps_abs: absolute tolerance; ``eps_rel`` is 0. At 1e-6, a polished solution now and then left a
            level's residual 1.5e-6 (relative) above its optimum on random hierarchies; 1e-7 did not.
        max_iter: iteration limit. On ``random-reach``, 98.8 % of the solves take at most 1,000 iterations,
            and 22 of the other 246 converge within 10,000 (a cap that made each of them cost milliseconds
            before the HQP fell back).
    """

    name = "osqp"

    def __init__(self, eps_abs: float = 1e-7, max_iter: int = 1000) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self._solver: osqp.ext_builtin.OSQPSolver | None = None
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
        new = self._solver is None or self._shape != A.shape
        if new:
            self._buffers(*A.shape)
        self._fill(A, lower, upper, box_lo, box_hi)
        with _quiet_stdout():
            if new:
                self._setup(H, g)
                self._shape = A.shape
            else:
                self._solver.update_data_vec(q=g, l=self._lo, u=self._hi)
                self._solver.update_data_mat(P_x=H[self._triu], P_i=None, A_x=self._values(), A_i=None)
            self._solver.solve()
        solved = self._solver.info.status_val == osqp.SolverStatus.OSQP_SOLVED
        return np.asarray(self._solver.solution.x), solved

    def _buffers(self, m: int, n: int) -> None:
        """The constraint rows ``[A; I]`` (column-major, so that their CSC values are a view) and bounds for
        A's shape, and the upper triangle's indices in CSC order."""
        self._rows = np.asfortranarray(np.vstack([np.zeros((m, n)), np.eye(n)]))
        self._lo, self._hi = np.empty(m + n), np.empty(m + n)
        columns, rows = np.tril_indices(n)
        self._triu = (rows, columns)

    def _fill(self, A: np.ndarray, *bounds: np.ndarray) -> None:
        """A and the bounds into the buffers (infinite bounds as OSQP's ±1e30)."""
        m = A.shape[0]
        lower, upper, box_lo, box_hi = bounds
        self._rows[:m] = A
        for out, values in ((self._lo[:m], lower), (self._lo[m:], box_lo)):
            np.maximum(values, -_INFINITY, out=out)
        for out, values in ((self._hi[:m], upper), (self._hi[m:], box_hi)):
            np.minimum(values, _INFINITY, out=out)

    def _values(self) -> np.ndarray:
        """The CSC values of ``[A; I]`` (every entry, column by column)."""
        return self._rows.ravel(order="F")

    def _setup(self, H: np.ndarray, g: np.ndarray) -> None:
        """New workspace on dense CSC patterns (every entry stored, so that updates can replace any value)."""
        (m, n), triu = self._rows.shape, self._triu
        P = sp.csc_matrix((H[triu], triu[0], np.r_[0, np.cumsum(np.arange(1, n + 1))]), shape=(n, n))
        A = sp.csc_matrix((self._values(), np.tile(np.arange(m), n), np.arange(n + 1) * m), shape=(m, n))
        wrapper = osqp.OSQP()
        wrapper.setup(
            P,
            g,
            A,
            self._lo,
            self._hi,
            eps_abs=self.eps_abs,
            eps_rel=0.0,
            polishing=True,
            verbose=False,
            warm_starting=True,
            max_iter=self.max_iter,
        )
        self._solver = wrapper._solver

    def reset(self) -> None:
        self._solver = None
        self._shape = None
