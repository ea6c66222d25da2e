"""A small dense QP solver, compiled (numba): the dual active-set method of Goldfarb and Idnani (1983).

It solves the HQP's level QPs in place (see :func:`taskctl.hqp_kernels.run`), so that a level whose
closed-form step is not optimal costs a few microseconds instead of a call into a backend:

    minimise ½ yᵀH·y + gᵀy   subject to   lower ≤ A·y ≤ upper,   var_lo ≤ y ≤ var_hi

with H symmetric positive definite. Each two-sided row (and each variable's bounds) gives up to two one-sided
constraints ``nᵀy ≥ β``. The method starts at the unconstrained minimum and adds the most violated
constraint at each step, dropping an active one whenever its multiplier would turn negative; every iterate
is dual feasible, so it stops at the optimum as soon as it is primal feasible. It keeps ``J = L⁻ᵀ·Q`` (H =
L·Lᵀ, and ``Q·[R; 0]`` the QR factors of ``L⁻¹·N`` for the active normals N), updated by Givens rotations.

:func:`solve` refuses (returns False) what it cannot do well, and the HQP then calls the level's backend:
an H whose Cholesky pivots span more than :data:`CONDITION` (squared), a problem it finds infeasible
(which the HQP's levels are not, up to rounding), or more than :data:`MAX_STEPS` steps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

CONDITION = 1e-10
"""The smallest ratio of H's smallest to largest squared Cholesky pivot that the method takes."""
FEASIBILITY = 1e-10
"""How far [the row's units] a constraint may be violated at the optimum (relative to ``max(1, |β|)``)."""
MAX_STEPS = 200
"""Active-set steps (additions and drops) before the method gives up."""


def workspace_size(nv: int) -> tuple[int, int]:
    """Lengths of the float and int scratch arrays of :func:`solve` for up to ``nv`` variables."""
    return 3 * nv * nv + 4 * nv, nv


@njit(cache=True)
def solve(
    H: np.ndarray,
    g: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    var_lo: np.ndarray,
    var_hi: np.ndarray,
    y: np.ndarray,
    scratch: np.ndarray,
    active: np.ndarray,
) -> bool:
    """The QP's optimum into ``y`` (nv,); False when the method declines or fails (see the module).

    ``scratch`` and ``active`` are float and int arrays of at least :func:`workspace_size` (nv)."""
    nv = H.shape[0]
    L = scratch[: nv * nv].reshape(nv, nv)
    J = scratch[nv * nv : 2 * nv * nv].reshape(nv, nv)
    R = scratch[2 * nv * nv : 3 * nv * nv].reshape(nv, nv)
    at = 3 * nv * nv
    d, z = scratch[at : at + nv], scratch[at + nv : at + 2 * nv]
    r, u = scratch[at + 2 * nv : at + 3 * nv], scratch[at + 3 * nv : at + 4 * nv]
    if not _factor(H, L, J):
        return False
    for i in range(nv):  # the unconstrained minimum y = −H⁻¹g = −J·Jᵀ·g
        d[i] = 0.0
        for k in range(i + 1):
            d[i] += J[k, i] * g[k]
    for i in range(nv):
        y[i] = 0.0
        for k in range(i, nv):
            y[i] -= J[i, k] * d[k]
    q = 0  # active constraints, their multipliers u[:q] and the factor R[:q, :q]
    m = A.shape[0]
    for _ in range(MAX_STEPS):
        p = _most_violated(A, lower, upper, var_lo, var_hi, y)
        if p < 0:
            return True
        u_p = 0.0  # the multiplier of p as it enters
        while True:
            _normal_times(J, A, m, p, d)  # d = Jᵀ·n_p
            for i in range(nv):  # z = J[:, q:]·d[q:], the primal direction
                z[i] = 0.0
                for k in range(q, nv):
                    z[i] += J[i, k] * d[k]
            for i in range(q - 1, -1, -1):  # r = R⁻¹·d[:q], the multipliers' direction
                value = d[i]
                for k in range(i + 1, q):
                    value -= R[i, k] * r[k]
                r[i] = value / R[i, i]
            partial, drop = np.inf, -1
            for i in range(q):
                if r[i] > 0.0 and u[i] / r[i] < partial:
                    partial, drop = u[i] / r[i], i
            curvature = _normal_dot(A, m, p, z)
            full = np.inf
            if curvature > 1e-14 * (1.0 + _normal_norm2(A, m, p)):
                full = -_slack(A, lower, upper, var_lo, var_hi, m, p, y) / curvature
            step = min(partial, full)
            if not step < np.inf:
                return False  # (infeasible: no HQP level is, so rounding went wrong)
            if full < np.inf:
                for i in range(nv):
                    y[i] += step * z[i]
            for i in range(q):
                u[i] -= step * r[i]
            u_p += step
            if step == full:
                _add(J, R, d, q)
                active[q], u[q] = p, u_p
                q += 1
                break
            q = _drop(J, R, u, active, drop, q)
    return False


@njit(cache=True)
def cholesky(H: np.ndarray, L: np.ndarray) -> float:
    """The lower Cholesky factor ``H = L·Lᵀ`` of a symmetric H into L (its lower triangle); returns the
    ratio of the smallest to the largest squared pivot, 0 when H is not positive definite (or has NaN)."""
    n = H.shape[0]
    smallest, largest = np.inf, 0.0
    for j in range(n):
        pivot = H[j, j]
        for k in range(j):
            pivot -= L[j, k] * L[j, k]
        if not pivot > 0.0:
            return 0.0
        smallest, largest = min(smallest, pivot), max(largest, pivot)
        L[j, j] = np.sqrt(pivot)
        for i in range(j + 1, n):
            value = H[i, j]
            for k in range(j):
                value -= L[i, k] * L[j, k]
            L[i, j] = value / L[j, j]
    return smallest / largest if n else 1.0


@njit(cache=True)
def _factor(H: np.ndarray, L: np.ndarray, J: np.ndarray) -> bool:
    """Cholesky ``H = L·Lᵀ`` and ``J = L⁻ᵀ`` (upper triangular); False when H is not positive definite or
    worse conditioned than :data:`CONDITION`."""
    nv = H.shape[0]
    if not cholesky(H, L) >= CONDITION:
        return False
    J[:, :] = 0.0
    for c in range(nv):  # column c of L⁻¹ (forward substitution) is row c of J = L⁻ᵀ
        for i in range(c, nv):
            value = 1.0 if i == c else 0.0
            for k in range(c, i):
                value -= L[i, k] * J[c, k]
            J[c, i] = value / L[i, i]
    return True


@njit(cache=True)
def _slack(
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    var_lo: np.ndarray,
    var_hi: np.ndarray,
    m: int,
    c: int,
    y: np.ndarray,
) -> float:
    """``n_cᵀy − β_c`` of constraint c: ``2i`` is ``A_i·y ≥ lower_i``, ``2i + 1`` is ``−A_i·y ≥ −upper_i``
    (rows i < m), then the same for each variable's bounds."""
    i, side = c // 2, c % 2
    if i < m:
        value = 0.0
        for j in range(y.shape[0]):
            value += A[i, j] * y[j]
        return value - lower[i] if side == 0 else upper[i] - value
    j = i - m
    return y[j] - var_lo[j] if side == 0 else var_hi[j] - y[j]


@njit(cache=True)
def _most_violated(
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    var_lo: np.ndarray,
    var_hi: np.ndarray,
    y: np.ndarray,
) -> int:
    """The constraint violated most (by its slack over its normal's norm) beyond :data:`FEASIBILITY`
    (relative to ``max(1, |β|)``), or -1 when none is."""
    m, nv = A.shape[0], y.shape[0]
    best, worst = -1, 0.0
    for i in range(m):
        value, norm2 = 0.0, 0.0
        for j in range(nv):
            value += A[i, j] * y[j]
            norm2 += A[i, j] * A[i, j]
        if norm2 > 0.0:
            scale = 1.0 / np.sqrt(norm2)
            best, worst = _worse(lower[i] - value, lower[i], scale, 2 * i, best, worst)
            best, worst = _worse(value - upper[i], upper[i], scale, 2 * i + 1, best, worst)
    for j in range(nv):
        best, worst = _worse(var_lo[j] - y[j], var_lo[j], 1.0, 2 * (m + j), best, worst)
        best, worst = _worse(y[j] - var_hi[j], var_hi[j], 1.0, 2 * (m + j) + 1, best, worst)
    return best


@njit(cache=True)
def _worse(excess: float, bound: float, scale: float, c: int, best: int, worst: float) -> tuple[int, float]:
    """``(c, scaled excess)`` when constraint c is violated beyond the tolerance and more than ``worst``,
    else ``(best, worst)``."""
    if excess > FEASIBILITY * max(1.0, abs(bound)) and excess * scale > worst:
        return c, excess * scale
    return best, worst


@njit(cache=True)
def _normal_times(J: np.ndarray, A: np.ndarray, m: int, c: int, out: np.ndarray) -> None:
    """``out = Jᵀ·n_c`` for constraint c's normal (see :func:`_slack`)."""
    i, sign = c // 2, 1.0 if c % 2 == 0 else -1.0
    nv = J.shape[0]
    for k in range(nv):
        if i < m:
            value = 0.0
            for j in range(nv):
                value += J[j, k] * A[i, j]
        else:
            value = J[i - m, k]
        out[k] = sign * value


@njit(cache=True)
def _normal_dot(A: np.ndarray, m: int, c: int, v: np.ndarray) -> float:
    """``n_cᵀ·v``."""
    i, sign = c // 2, 1.0 if c % 2 == 0 else -1.0
    if i >= m:
        return sign * v[i - m]
    value = 0.0
    for j in range(v.shape[0]):
        value += A[i, j] * v[j]
    return sign * value


@njit(cache=True)
def _normal_norm2(A: np.ndarray, m: int, c: int) -> float:
    i = c // 2
    if i >= m:
        return 1.0
    value = 0.0
    for j in range(A.shape[1]):
        value += A[i, j] * A[i, j]
    return value


@njit(cache=True)
def _rotate_columns(J: np.ndarray, a: int, b: int, c: float, s: float) -> None:
    """``J[:, a], J[:, b] ← c·J[:, a] + s·J[:, b], −s·J[:, a] + c·J[:, b]``."""
    for i in range(J.shape[0]):
        ja, jb = J[i, a], J[i, b]
        J[i, a], J[i, b] = c * ja + s * jb, c * jb - s * ja


@njit(cache=True)
def _add(J: np.ndarray, R: np.ndarray, d: np.ndarray, q: int) -> None:
    """Make the constraint whose ``d = Jᵀ·n`` is given the (q+1)-th active one: rotate ``d[q:]`` onto its
    first entry (and J's columns alike), then ``d[:q+1]`` is R's new column."""
    for k in range(J.shape[0] - 1, q, -1):
        h = np.hypot(d[k - 1], d[k])
        if h == 0.0:
            continue
        c, s = d[k - 1] / h, d[k] / h
        d[k - 1], d[k] = h, 0.0
        _rotate_columns(J, k - 1, k, c, s)
    for i in range(q + 1):
        R[i, q] = d[i]


@njit(cache=True)
def _drop(J: np.ndarray, R: np.ndarray, u: np.ndarray, active: np.ndarray, drop: int, q: int) -> int:
    """Remove the active constraint at position ``drop``: R loses its column, rotations (on J's columns
    too) make it triangular again. Returns the new count q − 1."""
    for k in range(drop, q - 1):
        active[k], u[k] = active[k + 1], u[k + 1]
        for i in range(k + 2):
            R[i, k] = R[i, k + 1]
    for k in range(drop, q - 1):  # R[k+1, k] is the subdiagonal entry left by the shift
        h = np.hypot(R[k, k], R[k + 1, k])
        if h == 0.0:
            continue
        c, s = R[k, k] / h, R[k + 1, k] / h
        for col in range(k, q - 1):
            rk, rk1 = R[k, col], R[k + 1, col]
            R[k, col], R[k + 1, col] = c * rk + s * rk1, c * rk1 - s * rk
        R[k + 1, k] = 0.0
        _rotate_columns(J, k, k + 1, c, s)
    return q - 1
