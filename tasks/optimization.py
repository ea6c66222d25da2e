"""Optimization: low-priority objectives on the joint velocity (minimum velocity, preferred posture)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from taskctl.task import Rows, State, Task
from tasks._arrays import identity, ones, zeros


@dataclass(eq=False)
class MinJointVelocity(Task):
    """Minimum joint velocity ``qdot = 0`` (A = I) [rad/s]; last, it picks the least-norm motion."""

    def rows(self, state: State) -> Rows:
        """Equality rows ``I·qdot = 0``."""
        n = state.model.nq
        target = zeros(n)
        return Rows(identity(n), target, target, ones(n), target)


@dataclass(eq=False)
class Posture(Task):
    """Move toward a preferred configuration: ``qdot = gain·(q_pref − q)`` [rad/s].

    Attributes:
        q_pref: preferred joint positions [rad], in the model's joint order.
        gain: convergence rate [1/s], positive.
    """

    q_pref: Sequence[float]
    gain: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.set_target(self.q_pref)
        if not np.isfinite(self.gain) or self.gain <= 0:
            raise ValueError(f"gain must be positive and finite, got {self.gain}")

    def set_target(self, q_pref: Sequence[float]) -> None:
        """Set the preferred configuration [rad]; must be a finite vector."""
        q_pref = np.array(q_pref, dtype=float)
        if q_pref.ndim != 1 or not np.all(np.isfinite(q_pref)):
            raise ValueError(f"q_pref must be a finite vector, got {q_pref!r}")
        self.q_pref = q_pref

    def rows(self, state: State) -> Rows:
        """Equality rows ``I·qdot = gain·(q_pref − q)``, with error ``q_pref − q`` [rad]."""
        n = state.model.nq
        if self.q_pref.shape != (n,):
            raise ValueError(f"{self.name}: q_pref has {self.q_pref.shape[0]} entries, the model {n} joints")
        eye = identity(n)
        error = self.q_pref - state.q
        desired = self.gain * error
        return Rows(eye, desired, desired, ones(n), desired, error, eye, zeros(n))
