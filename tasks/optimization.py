"""Optimization: low-priority objectives on the joint velocity (minimum velocity, preferred posture)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from taskctl.model import RobotModel
from taskctl.task import Objective, Rows, State
from tasks._arrays import identity, ones, zeros


@dataclass(eq=False)
class MinJointVelocity(Objective):
    """Minimum joint velocity ``qdot = 0`` (A = I) [rad/s]; last, it picks the least-norm motion."""

    def rows(self, state: State) -> Rows:
        """Equality rows ``I·qdot = 0``."""
        n = state.model.nq
        target = zeros(n)
        return Rows(identity(n), target, target, ones(n), target)

    def write_rows(self, state: State, out: Rows) -> bool:
        """Fast path (see :meth:`Task.write_rows`): the rows never change for a model."""
        return out.lower.shape == (state.model.nq,)


@dataclass(eq=False)
class Posture(Objective):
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

    def check(self, model: RobotModel) -> None:
        """``ValueError`` naming the task when ``q_pref`` does not have one entry per joint of ``model``."""
        if self.q_pref.shape != (model.nq,):
            raise ValueError(
                f"{self.name}: q_pref has {self.q_pref.shape[0]} entries, the model {model.nq} joints"
            )

    def error(self, model: RobotModel) -> np.ndarray:
        """``q_pref − q`` at the model's last update [rad]."""
        self.check(model)
        return self.q_pref - model.q

    def rows(self, state: State) -> Rows:
        """Equality rows ``I·qdot = gain·(q_pref − q)``, with error ``q_pref − q`` [rad]."""
        n = state.model.nq
        self.check(state.model)
        eye = identity(n)
        desired = np.empty(n)
        _rate_into(self.q_pref, state.q, self.gain, desired)
        return Rows(eye, desired, desired, ones(n), desired, self.q_pref - state.q, eye, zeros(n))

    def write_rows(self, state: State, out: Rows) -> bool:
        """Fast path (see :meth:`Task.write_rows`): the rate into ``out.lower`` (A stays I)."""
        if self.q_pref.shape != out.lower.shape or out.lower.shape != (state.model.nq,):
            return False  # (rows raises the error)
        _rate_into(self.q_pref, state.q, self.gain, out.lower)
        return True


@njit(cache=True)
def _rate_into(target: np.ndarray, q: np.ndarray, gain: float, out: np.ndarray) -> None:
    """``out = gain·(target − q)`` (compiled: one call at every tick)."""
    for i in range(out.shape[0]):
        out[i] = (target[i] - q[i]) * gain
