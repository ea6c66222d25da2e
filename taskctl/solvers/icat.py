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
activation (0 in the valid region), as in the paper, where the task gives them: such a task states its iCAT
law (the joint-limit band's raised cosine), which is followed as it is. The rows of a task that leaves
them to the solver (``Rows.inequality``, a user's task) are inactive until the command would cross one: it
is then enforced, activated fully at the crossed bound, and the levels from its own one are resolved again
(:meth:`ICAT.command`), so such a row holds (before the final scaling and clamp into the hard bounds); no QP
is solved.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from taskctl.solution import LazyLevelReports
from taskctl.solvers.base import ClosedFormSolver, elapsed_us
from taskctl.solvers.regpinv import DEFAULT, Regularization, as_floats, pinv_identity, pinv_pair
from taskctl.stack import Stack
from taskctl.task import Rows, State, Task, check_rows, task_rows

LevelTasks = Sequence[tuple[Task, float]]


def icat_level(
    rho: np.ndarray,
    Q: np.ndarray | None,
    J: np.ndarray,
    activation: np.ndarray,
    xdot: np.ndarray,
    regularization: Regularization = DEFAULT,
    weight: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One level of the iCAT recursion: ``(ρ_k, Q_k)`` from ``(ρ_{k−1}, Q_{k−1})``.

    Args:
        rho: joint velocity of the higher levels ρ_{k−1} (n,) [rad/s].
        Q: their null-space projector Q_{k−1} (n×n), None for the identity (first level).
        J: the level's task matrix (m×n).
        activation: the level's row activations (m,) in [0, 1].
        xdot: the level's desired task rates (m,).
        regularization: constants of the regularized pseudo-inverses.
        weight: row weights (m,) ≥ 0: the rows of J and xdot are scaled by √weight (default 1).

    Raises:
        numpy.linalg.LinAlgError: when the level's matrices are not finite (or an eigendecomposition fails).
    """
    r = regularization
    scale = np.ones(len(xdot)) if weight is None else np.sqrt(weight)
    rho, J, activation, xdot = as_floats(rho), as_floats(J), as_floats(activation), as_floats(xdot)
    if Q is None:
        return _first_level(rho, J, scale, activation, xdot, r.beta, r.amplitude)
    return _next_level(rho, as_floats(Q), J, scale, activation, xdot, r.eta, r.beta, r.amplitude)


@njit(cache=True)
def _first_level(
    rho: np.ndarray,
    J: np.ndarray,
    scale: np.ndarray,
    activation: np.ndarray,
    xdot: np.ndarray,
    beta: float,
    amplitude: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`icat_level` with ``Q = I``, rows scaled by ``scale`` (compiled)."""
    J = J * scale.reshape((-1, 1))
    X_pinv = pinv_identity(J, activation, beta, amplitude)
    W = J @ X_pinv
    return rho + X_pinv @ (W @ (scale * xdot - J @ rho)), np.eye(J.shape[1]) - X_pinv @ J


@njit(cache=True)
def _next_level(
    rho: np.ndarray,
    Q: np.ndarray,
    J: np.ndarray,
    scale: np.ndarray,
    activation: np.ndarray,
    xdot: np.ndarray,
    eta: float,
    beta: float,
    amplitude: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`icat_level` below the first level, rows scaled by ``scale`` (compiled)."""
    J = J * scale.reshape((-1, 1))
    X = J @ Q
    X_pinv_Q, X_pinv = pinv_pair(X, activation, Q, eta, beta, amplitude)
    W = X @ X_pinv_Q
    QX_pinv = Q @ X_pinv
    return rho + QX_pinv @ (W @ (scale * xdot - J @ rho)), Q - QX_pinv @ X


#: How far [units of the row, e.g. m/s] a row's value may be outside its bounds before iCAT enforces it.
ENFORCE_TOLERANCE = 1e-9


@dataclass
class IcatLevel:
    """A level's task rows stacked for iCAT: ``lower ≤ A·qdot ≤ upper`` with per-row weights, activations
    (clipped to [0, 1]) and references (see :class:`~taskctl.task.Rows` for those a task leaves to the
    solver).

    ``settled`` marks the rows that :meth:`enforce` leaves as they are: those whose task gave its own
    activation (its iCAT law, e.g. the joint-limit band's raised cosine: the task states how it is blended
    in) and those already enforced; None when no row is settled, :data:`ALL_SETTLED` when every one is.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    activation: np.ndarray
    reference: np.ndarray
    weight: np.ndarray
    settled: np.ndarray | None = None
    _copied: bool = False

    @classmethod
    def of(cls, level: LevelTasks, state: State) -> IcatLevel:
        """Evaluate and stack the rows of a level's tasks.

        Raises:
            TaskError: naming the task, when it raises or its rows are invalid (see
                :func:`~taskctl.task.check_rows`).
        """
        n = state.model.nq
        rows = [(_checked_rows(task, state, n), weight) for task, weight in level]
        given = [r.activation is not None for r, _ in rows]
        if all(given):
            settled = ALL_SETTLED
        elif any(given):
            settled = np.concatenate([np.full(r.m, own) for (r, _), own in zip(rows, given, strict=True)])
        else:
            settled = None
        if len(rows) == 1:
            ((r, weight),) = rows
            activation, reference = _activation_reference(r)
            return cls(r.A, r.lower, r.upper, _unit(activation), reference, _weights(r.m, weight), settled)
        pairs = [_activation_reference(r) for r, _ in rows]
        return cls(
            np.vstack([r.A for r, _ in rows]),
            np.concatenate([r.lower for r, _ in rows]),
            np.concatenate([r.upper for r, _ in rows]),
            _unit(np.concatenate([activation for activation, _ in pairs])),
            np.concatenate([reference for _, reference in pairs]),
            np.concatenate([_weights(r.m, weight) for r, weight in rows]),
            settled,
        )

    def resolve(
        self, rho: np.ndarray, Q: np.ndarray | None, regularization: Regularization
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """:func:`icat_level` on these rows; an inactive level changes nothing."""
        if not self.activation.any():
            return rho, Q
        return icat_level(rho, Q, self.A, self.activation, self.reference, regularization, self.weight)

    def enforce(self, qdot: np.ndarray) -> bool:
        """Activate fully, with the crossed bound as reference, every inequality row that ``qdot`` takes
        more than :data:`ENFORCE_TOLERANCE` outside its bounds and that is not ``settled``. True when a row
        was (the level must be resolved again)."""
        settled = self.settled
        if settled is ALL_SETTLED:
            return False
        skip = _NONE_SETTLED if settled is None else settled
        found, crossed = _crossed(self.A, qdot, self.lower, self.upper, skip, ENFORCE_TOLERANCE)
        if not found:
            return False
        if not self._copied:  # (the arrays may be a task's own, read-only)
            self.settled = np.zeros(len(self.lower), dtype=bool) if settled is None else settled.copy()
            self.activation, self.reference = self.activation.copy(), self.reference.copy()
            self._copied = True
        below = self.A @ qdot < self.lower
        self.activation[crossed] = 1.0
        self.reference[crossed] = np.where(below, self.lower, self.upper)[crossed]
        self.settled |= crossed
        return True

    def evaluate(self, qdot: np.ndarray) -> tuple[float, float, int]:
        """How far ``qdot`` is from ``[lower, upper]``: ``(residual, slack, active)``, the weighted squared
        excess, the worst excess, and the number of inequality rows at a bound (see ``LevelReport``)."""
        value = self.A @ qdot
        below, above = self.lower - value, value - self.upper
        excess = np.maximum(np.maximum(below, above), 0.0)
        at_bound = np.minimum(np.abs(below), np.abs(above)) <= 1e-9
        active = int(np.count_nonzero(at_bound & (self.lower < self.upper)))
        return float(self.weight @ excess**2), float(excess.max()), active


_NONE_SETTLED = np.zeros(0, dtype=np.bool_)
#: ``IcatLevel.settled`` of a level whose every task gives its own activation.
ALL_SETTLED = np.ones(0, dtype=np.bool_)


@njit(cache=True)
def _crossed(
    A: np.ndarray, qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray, settled: np.ndarray, tol: float
) -> tuple[bool, np.ndarray]:
    """Whether any, and which, inequality rows (``lower < upper``) ``qdot`` takes more than ``tol`` outside
    their bounds among those not ``settled`` (empty: none is); compiled: every level is checked at every
    tick."""
    m, n = A.shape
    crossed = np.zeros(m, dtype=np.bool_)
    found = False
    for i in range(m):
        if not lower[i] < upper[i] or (settled.shape[0] > 0 and settled[i]):
            continue
        value = 0.0
        for j in range(n):
            value += A[i, j] * qdot[j]
        if value < lower[i] - tol or value > upper[i] + tol:
            crossed[i] = found = True
    return found, crossed


def _checked_rows(task: Task, state: State, n: int) -> Rows:
    """The task's rows at ``state``, checked (:func:`~taskctl.task.check_rows`)."""
    rows = task_rows(task, state)
    check_rows(task.name, rows, n, closed_form=True)
    return rows


def _activation_reference(rows: Rows) -> tuple[np.ndarray, np.ndarray]:
    """The rows' activation and reference, derived where the task left them to the solver: equality rows
    active toward their value, inequality rows inactive (until :meth:`IcatLevel.enforce`)."""
    activation, reference = rows.activation, rows.reference
    if activation is None or reference is None:
        equality = rows.lower == rows.upper
        if activation is None:
            activation = equality.astype(float)
        if reference is None:
            reference = np.where(equality, rows.lower, 0.0)
    return activation, reference


def _unit(activation: np.ndarray) -> np.ndarray:
    """Activations clipped to [0, 1]."""
    return np.minimum(np.maximum(activation, 0.0), 1.0)


@lru_cache(maxsize=64)
def _weights(m: int, weight: float) -> np.ndarray:
    """``m`` copies of a task's weight (read-only, shared)."""
    weights = np.full(m, float(weight))
    weights.flags.writeable = False
    return weights


class _Reports:
    """The level reports' numbers of one iCAT solve, each level evaluated at its first access."""

    def __init__(self, levels: Sequence[IcatLevel], qdot: np.ndarray) -> None:
        self._levels, self._qdot = levels, qdot
        self._values: dict[int, tuple[float, float, int]] = {}

    def of(self, level: int) -> tuple[float, float, int]:
        """``(residual, slack, active)`` of a level."""
        if level not in self._values:
            self._values[level] = self._levels[level].evaluate(self._qdot)
        return self._values[level]


class ICAT(ClosedFormSolver):
    """The iCAT task-priority regularized pseudo-inverse solver (module docstring), one level per stack level.

    Args:
        stack: hard limits and the levels to solve.
        levels: ``(task, weight)`` levels to resolve instead of the stack's own (the 2020 variants swap the
            tracking law or keep one optimization task, see :mod:`tasks.variants`); the hard limits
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
        self._last: list[tuple[IcatLevel, float]] = []

    def command(self, state: State) -> np.ndarray:
        """ρ of the last level [rad/s], with every inequality row that it would cross enforced.

        The levels are resolved in order; then the first level with an inequality row that the command takes
        outside its bounds gets that row fully activated at the crossed bound (:meth:`IcatLevel.enforce`), and
        the recursion is resolved again from that level (the levels above keep their ρ and Q). Each pass
        enforces at least one more row, so it ends after at most as many passes as there are inequality rows.
        """
        levels = [IcatLevel.of(level, state) for level in self.levels]
        times = [0.0] * len(levels)
        steps: list[tuple[np.ndarray, np.ndarray | None]] = [(np.zeros(state.model.nq), None)]
        first = 0
        while True:
            del steps[first + 1 :]
            rho, Q = steps[first]
            for k in range(first, len(levels)):
                start = time.perf_counter()
                rho, Q = levels[k].resolve(rho, Q, self.regularization)
                times[k] += elapsed_us(start)
                steps.append((rho, Q))
            first = next((k for k, level in enumerate(levels) if level.enforce(rho)), -1)
            if first < 0:
                break
        self._last = list(zip(levels, times, strict=True))
        return rho

    def reset(self) -> None:
        """Reset every task this solver resolves (also the variant twins that are not in the stack)."""
        for level in self.levels:
            for task, _ in level:
                task.reset()

    def reports(self, qdot: np.ndarray) -> LazyLevelReports:
        """One report per level of the last solve, at the returned (clamped) ``qdot``."""
        values = _Reports([rows for rows, _ in self._last], qdot.copy())
        return LazyLevelReports(values, [time_us for _, time_us in self._last])
