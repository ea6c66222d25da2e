"""Shared by the HQP tests: a task of constant rows, a level's rows stacked, and the weighted residual of a
point on them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskctl import Rows, State, Task


@dataclass(eq=False)
class FixedRows(Task):
    """A task returning constant rows (``lower is upper`` for an equality task)."""

    A: np.ndarray = None
    lower: np.ndarray = None
    upper: np.ndarray = None

    def rows(self, state: State) -> Rows:
        return Rows(self.A, self.lower, self.upper, np.ones(len(self.lower)), self.lower)


def level_rows(level, n: int) -> tuple[np.ndarray, ...]:
    """``(A, lower, upper, weight)`` of a level's tasks stacked (``n``: the number of joints)."""
    A = np.vstack([task.A for task, _ in level.tasks])
    lower = np.concatenate([task.lower for task, _ in level.tasks])
    upper = np.concatenate([task.upper for task, _ in level.tasks])
    weight = np.concatenate([np.full(len(task.lower), w) for task, w in level.tasks])
    return A, lower, upper, weight


def residual(A, lower, upper, weight, x) -> float:
    """Σ weight · (distance of A·x to [lower, upper])²."""
    Ax = A @ x
    distance = np.maximum(lower - Ax, 0.0) + np.maximum(Ax - upper, 0.0)
    return float(weight @ distance**2)
