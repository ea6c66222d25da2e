"""The QP backend interface used by the HQP: one small dense problem per call, a workspace kept across calls.

Problem: minimise ``½ xᵀHx + gᵀx`` subject to ``lower ≤ A x ≤ upper`` and ``box_lo ≤ x ≤ box_hi``
(±inf for a free side; ``A`` may have zero rows). H must be symmetric positive definite.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Backend(ABC):
    """A dense QP solver with a persistent, warm-started workspace (one instance per HQP level)."""

    name: str = "backend"

    @abstractmethod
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
        """``(x, ok)``: the minimiser and whether the solver reported success (x is meaningless otherwise)."""

    def reset(self) -> None:  # noqa: B027 - stateless backends need nothing
        """Drop the workspace and warm start (the next call sets the problem up from scratch)."""
