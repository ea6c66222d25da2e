"""iCAT: the closed-form task-priority solver of Simetti & Casalino (J. Intell. Robot. Syst. 84, 2016).

Every row of every task is treated as the request ``A·qdot ≈ reference`` weighted by its ``activation``
(the task's iCAT activation: 1 for equality rows, the raised cosine for the joint-limit band, …). Levels are
resolved in order by the recursion (sofar §3.11), starting from ``ρ₀ = 0``, ``Q₀ = I``::

    X   = J_k·Q_{k−1}                       J_k: the level's stacked rows (√weight · A), ẋ_k likewise
    W_k = X·X^{#,A_k,Q_{k−1}}
    ρ_k = ρ_{k−1} + Q_{k−1}·X^{#,A_k,I}·W_k·(ẋ_k − J_k·ρ_{k−1})
    Q_k = Q_{k−1}·(I − X^{#,A_k,I}·X)

with the regularized pseudo-inverse ``X^{#,A,Q}`` of :mod:`taskctl.solvers.regpinv`. The command is the last
ρ, scaled uniformly into the speed limits (the paper's Sat[], applied once at the end) and then clamped joint
by joint into the stack's hard bounds (see :class:`~taskctl.solvers.base.ClosedFormSolver`). Keeping the
direction matters for targets out of reach: on the benchmark's ``phone`` and ``joint-limit`` scenarios a
per-joint clamp alone let the arm wander (1.3 m and 0.26 m worst error, kinematic, default regularization)
where the scaled command stays within 0.15 m and 0.20 m, like the HQP. The top-level joint-limit task keeps
the joints out of their limit band, so the clamp rarely binds.

Inequality tasks enter through their ``reference`` (the rate back toward their valid region) and their
activation (0 in the valid region), as in the paper; no QP is solved.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from taskctl.solution import LevelReport, Status
from taskctl.solvers.base import ClosedFormSolver, elapsed_us
from taskctl.solvers.regpinv import DEFAULT, Regularization
from taskctl.stack import Stack
from taskctl.task import State, Task

LevelTasks = Sequence[tuple[Task, float]]


def icat_level(
    rho: np.ndarray,
    Q: np.ndarray | None,
    J: np.ndarray,
    activation: np.ndarray,
    xdot: np.ndarray,
    regularization: Regularization = DEFAULT,
) -> tuple[np.ndarray, np.ndarray]:
    """One level of the iCAT recursion: ``(ρ_k, Q_k)`` from ``(ρ_{k−1}, Q_{k−1})``.

    Args:
        rho: joint velocity of the higher levels ρ_{k−1} (n,) [rad/s].
        Q: their null-space projector Q_{k−1} (n×n), None for the identity (first level).
        J: the level's task matrix (m×n).
        activation: the level's row activations (m,) in [0, 1].
        xdot: the level's desired task rates (m,).
        regularization: constants of the regularized pseudo-inverses.
    """
    if Q is None:
        X_pinv = regularization.pinv(J, activation)
        W = J @ X_pinv
        return rho + X_pinv @ (W @ (xdot - J @ rho)), np.eye(J.shape[1]) - X_pinv @ J
    X = J @ Q
    X_pinv_Q, X_pinv = regularization.pinv_pair(X, activation, Q)
    W = X @ X_pinv_Q
    QX_pinv = Q @ X_pinv
    return rho + QX_pinv @ (W @ (xdot - J @ rho)), Q - QX_pinv @ X


@dataclass
class LevelRows:
    """A level's task rows stacked: ``lower ≤ A·qdot ≤ upper`` with per-row weights, activations and
    closed-form references."""

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    activation: np.ndarray
    reference: np.ndarray
    weight: np.ndarray

    @classmethod
    def of(cls, level: LevelTasks, state: State) -> LevelRows:
        """Evaluate and stack the rows of a level's tasks.

        Raises:
            ValueError: when a task's rows are not finite or their shapes disagree with the model.
        """
        n = state.model.nq
        rows = []
        for task, weight in level:
            r = task.rows(state)
            if r.A.shape != (r.m, n) or r.activation.shape != (r.m,) or r.reference.shape != (r.m,):
                raise ValueError(f"{task.name}: rows of inconsistent shapes (A {r.A.shape}, {n} joints)")
            if not (np.isfinite(r.A).all() and np.isfinite(r.reference).all()):
                raise ValueError(f"{task.name}: non-finite rows")
            rows.append((r, weight))
        if len(rows) == 1:
            r, weight = rows[0]
            return cls(r.A, r.lower, r.upper, np.clip(r.activation, 0, 1), r.reference, np.full(r.m, weight))
        return cls(
            np.vstack([r.A for r, _ in rows]),
            np.concatenate([r.lower for r, _ in rows]),
            np.concatenate([r.upper for r, _ in rows]),
            np.clip(np.concatenate([r.activation for r, _ in rows]), 0, 1),
            np.concatenate([r.reference for r, _ in rows]),
            np.concatenate([np.full(r.m, weight) for r, weight in rows]),
        )

    def resolve(
        self, rho: np.ndarray, Q: np.ndarray | None, regularization: Regularization
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """:func:`icat_level` on these rows scaled by √weight; an inactive level changes nothing."""
        if not self.activation.any():
            return rho, Q
        scale = np.sqrt(self.weight)
        return icat_level(
            rho, Q, scale[:, None] * self.A, self.activation, scale * self.reference, regularization
        )

    def report(self, qdot: np.ndarray, time_us: float) -> LevelReport:
        """How far ``qdot`` is from ``[lower, upper]``: weighted squared excess, worst excess, and the number
        of inequality rows at a bound."""
        value = self.A @ qdot
        below, above = self.lower - value, value - self.upper
        excess = np.maximum(np.maximum(below, above), 0.0)
        at_bound = np.minimum(np.abs(below), np.abs(above)) <= 1e-9
        active = int(np.count_nonzero(at_bound & (self.lower < self.upper)))
        return LevelReport(float(self.weight @ excess**2), float(excess.max()), active, Status.OK, time_us)


class ICAT(ClosedFormSolver):
    """The iCAT task-priority regularized pseudo-inverse solver (module docstring), one level per stack level.

    Args:
        stack: hard limits and the levels to solve.
        levels: ``(task, weight)`` levels to resolve instead of the stack's own (the 2020 variants swap the
            tracking law or keep one optimization task, see :mod:`taskctl.solvers.variants`); the hard limits
            are always the stack's.
        regularization: η, β and amplitude of the regularized pseudo-inverses (default
            :data:`~taskctl.solvers.regpinv.DEFAULT`; the 2020 ones are
            :data:`~taskctl.solvers.regpinv.SOFAR_2020`).
        name: the name reported in each Solution.
    """

    def __init__(
        self,
        stack: Stack,
        *,
        levels: Sequence[LevelTasks] | None = None,
        regularization: Regularization = DEFAULT,
        name: str = "icat",
    ) -> None:
        super().__init__(stack)
        source = [lvl.tasks for lvl in stack.levels] if levels is None else levels
        self.levels = [list(level) for level in source]
        if any(not level for level in self.levels):
            raise ValueError("iCAT needs a task in every level")
        self.regularization, self.name = regularization, name
        self._last: list[tuple[LevelRows, float]] = []

    def command(self, state: State) -> np.ndarray:
        """ρ of the last level [rad/s]."""
        rho, Q = np.zeros(state.model.nq), None
        self._last = []
        for level in self.levels:
            start = time.perf_counter()
            rows = LevelRows.of(level, state)
            rho, Q = rows.resolve(rho, Q, self.regularization)
            self._last.append((rows, elapsed_us(start)))
        return rho

    def reset(self) -> None:
        """Reset every task this solver resolves (also the variant twins that are not in the stack)."""
        for level in self.levels:
            for task, _ in level:
                task.reset()

    def reports(self, qdot: np.ndarray) -> list[LevelReport]:
        """One report per level of the last solve, at the returned (clamped) ``qdot``."""
        return [rows.report(qdot, time_us) for rows, time_us in self._last]
