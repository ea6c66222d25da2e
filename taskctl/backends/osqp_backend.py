"""OSQP (ADMM, Apache-2.0), native interface: set up once per size, then ``update`` + warm start."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import osqp
import scipy.sparse as sp

from taskctl.backends.base import Backend


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level writes to stdout (OSQP 1.1 prints "Polishing not needed" even when not verbose)."""
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class OsqpBackend(Backend):
    """OSQP on a fixed dense sparsity pattern (so ``update`` can replace all values), box bounds as identity
    rows, warm-started from the previous solution, with polishing.

    Args:
        eps_abs: absolute tolerance; ``eps_rel`` is 0.
        max_iter: iteration limit.
    """

    name = "osqp"

    def __init__(self, eps_abs: float = 1e-6, max_iter: int = 10000) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self._solver: osqp.OSQP | None = None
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
        rows = np.vstack([A, np.eye(H.shape[0])])
        lo = np.concatenate([lower, box_lo])
        hi = np.concatenate([upper, box_hi])
        with _quiet_stdout():
            if self._solver is None or self._shape != A.shape:
                self._setup(H, g, rows, lo, hi)
                self._shape = A.shape
            else:
                self._solver.update(Px=H[self._triu], q=g, Ax=rows.ravel(order="F"), l=lo, u=hi)
            result = self._solver.solve(raise_error=False)
        return np.asarray(result.x), result.info.status_val == osqp.SolverStatus.OSQP_SOLVED

    def _setup(self, H: np.ndarray, g: np.ndarray, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """New workspace on dense CSC patterns (every entry stored, so ``update`` can replace all values)."""
        n, m = H.shape[0], rows.shape[0]
        triu_rows = np.concatenate([np.arange(j + 1) for j in range(n)])
        triu_cols = np.repeat(np.arange(n), np.arange(1, n + 1))
        self._triu = (triu_rows, triu_cols)
        P = sp.csc_matrix((H[self._triu], triu_rows, np.r_[0, np.cumsum(np.arange(1, n + 1))]), shape=(n, n))
        A = sp.csc_matrix(
            (rows.ravel(order="F"), np.tile(np.arange(m), n), np.arange(n + 1) * m), shape=(m, n)
        )
        self._solver = osqp.OSQP()
        self._solver.setup(
            P,
            g,
            A,
            lo,
            hi,
            eps_abs=self.eps_abs,
            eps_rel=0.0,
            polishing=True,
            verbose=False,
            warm_starting=True,
            max_iter=self.max_iter,
        )

    def reset(self) -> None:
        self._solver = None
        self._shape = None
