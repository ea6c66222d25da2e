"""The HQP cascade's numerics, compiled (numba): one level's closed-form step and what it fixes.

The cascade's state lives in the HQP's ``_CascadeBuffers`` (one float and one int array, laid out once per
row layout, so that a tick allocates nothing): the current solution ``x`` [rad/s], the box ``[lo, hi]``
(narrowed by fixed joint-space rows), the null-space basis ``Z`` (its first ``r`` columns; the identity
while ``identity`` is set) of every fixed equality row, the fixed inequality rows ``G_lo ≤ G·x ≤ G_hi``
(the first ``g`` rows), and the last level's normal equations ``H·dz = grad`` for the QP path.

A level's rows are read from the row layout's buffer (``E | b | C | lower | upper``, see
:mod:`taskctl.hqp_rows`) through its row ranges in ``table`` (``e0, e1, c0, c1`` per level).
The matrices are small (n ≤ a few dozen), so everything is plain loops: no BLAS or LAPACK call overhead.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit, types

from taskctl import hqp_active_set

SOLVED = 0
"""The level's closed-form step was taken (or there was nothing left to move) and fixed."""
NEEDS_QP = 1
"""The level needs its QP: ``H``, ``grad`` hold its normal equations in the null-space coordinates."""

# The int array: the sizes (fixed per layout: joints, equality rows, inequality rows, most equality and most
# inequality rows of one level), then the cascade's counters (free directions r, fixed inequality rows g, Z is
# the identity).
N_JOINTS, N_EQUALITY, N_INEQUALITY, LEVEL_EQUALITY, LEVEL_INEQUALITY, FREE, FIXED, IDENTITY = range(8)
CLOCK = 8  # two slots: the clock's timespec (seconds, nanoseconds)
# Where :func:`run` finds the rest of its state (offsets: of the level table in the int array, of the
# active-set method's scratch in the float array and in the int array).
TABLE, QP_FLOATS, QP_INTS = 10, 11, 12
INT_SIZE = 13

# A solver's counters (``counts``, kept across solves): levels solved, of which through their QP, of which by
# a QP backend (the last counted by the caller, which calls the backends).
SOLVED_LEVELS, QP_LEVELS, BACKEND_LEVELS = range(3)

# The levels' array, one row each: the settings (damping λ², singular damping λ_s², singular threshold ε),
# the level's time [µs] and its report (three columns from REPORT, see :func:`level_report`).
DAMPING, SINGULAR_DAMPING, SINGULAR_THRESHOLD, TIME, REPORT = range(5)
LEVEL_SIZE = REPORT + 3

DONE = -1
"""What :func:`run` returns when every level was solved and ``qdot`` written."""
BAD_BOX = -2
"""What :func:`run` returns when the box has a NaN bound or a lower bound above its upper bound."""
BAD_ROWS = -3
"""What :func:`run` returns when the rows are not :func:`finite_and_ordered`."""


_CLOCK_ID = getattr(time, "CLOCK_MONOTONIC", None)
HAS_CLOCK = _CLOCK_ID is not None
"""Whether level times are measured inside the cascade: with the C library's ``clock_gettime`` and the
monotonic clock (the one ``time.perf_counter`` reads on Linux); without (Windows), they are NaN."""
_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.voidptr))


def workspace_size(n: int, n_in: int, m_eq: int) -> int:
    """Length of the float array for n joints, n_in inequality rows, at most m_eq equality rows a level."""
    return 6 * n + 5 * n * n + n_in * (n + 2) + 2 * n * m_eq


def qp_size(n: int, n_in: int, p: int) -> int:
    """Length of the QP buffer for n joints, n_in inequality rows, at most p inequality rows a level."""
    nv, nc = n + p, p + n_in + n
    return 3 * nv + 2 * nc + nv * nv + nc * nv


@njit(cache=True)
def views(ws: np.ndarray, wi: np.ndarray) -> tuple:
    """``(x, lo, hi, grad, dz, candidate, Z, Z_next, H, L, Q, G, G_lo, G_hi, Ez, A)`` on the float array.

    ``L`` is the Cholesky factor's scratch, ``Q`` and ``A`` the QR's, ``Ez`` a level's equality rows in
    the null-space coordinates, ``candidate`` a closed-form step's result."""
    n, n_in, m = wi[N_JOINTS], wi[N_INEQUALITY], wi[LEVEL_EQUALITY]
    vectors = ws[: 6 * n].reshape(6, n)
    at = 6 * n
    squares = ws[at : at + 5 * n * n].reshape(5, n, n)
    at += 5 * n * n
    G = ws[at : at + n_in * n].reshape(n_in, n)
    at += n_in * n
    G_lo, G_hi = ws[at : at + n_in], ws[at + n_in : at + 2 * n_in]
    at += 2 * n_in
    Ez = ws[at : at + m * n].reshape(m, n)
    at += m * n
    A = ws[at : at + n * m].reshape(n, m)
    return (
        vectors[0], vectors[1], vectors[2], vectors[3], vectors[4], vectors[5],
        squares[0], squares[1], squares[2], squares[3], squares[4],
        G, G_lo, G_hi, Ez, A,
    )  # fmt: skip


@njit(cache=True)
def level_rows(rows: np.ndarray, weights: np.ndarray, table: np.ndarray, k: int, wi: np.ndarray) -> tuple:
    """``(E, b, e_weight, C, lower, upper, c_weight)`` of level ``k`` (views on the layout's buffers)."""
    n, n_eq, n_in = wi[N_JOINTS], wi[N_EQUALITY], wi[N_INEQUALITY]
    e0, e1, c0, c1 = table[k, 0], table[k, 1], table[k, 2], table[k, 3]
    E = rows[: n_eq * n].reshape(n_eq, n)[e0:e1]
    b = rows[n_eq * n : n_eq * (n + 1)][e0:e1]
    at = n_eq * (n + 1)
    C = rows[at : at + n_in * n].reshape(n_in, n)[c0:c1]
    at += n_in * n
    lower, upper = rows[at : at + n_in][c0:c1], rows[at + n_in : at + 2 * n_in][c0:c1]
    return E, b, weights[:n_eq][e0:e1], C, lower, upper, weights[n_eq:][c0:c1]


if HAS_CLOCK:

    @njit(cache=True)
    def _now_us(wi: np.ndarray) -> float:
        """The monotonic clock [µs] (through the int array's timespec slots)."""
        _clock_gettime(_CLOCK_ID, wi[CLOCK:].ctypes)
        return wi[CLOCK] * 1e6 + wi[CLOCK + 1] * 1e-3

else:

    @njit(cache=True)
    def _now_us(wi: np.ndarray) -> float:
        """No clock here: level times are NaN."""
        return np.nan


@njit(cache=True)
def run(
    rows: np.ndarray,
    weights: np.ndarray,
    levels: np.ndarray,
    first: int,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    closed_form: bool,
    active_set: bool,
    tol: float,
    rank_tol: float,
    ws: np.ndarray,
    wi: np.ndarray,
    qps: np.ndarray,
    qdot: np.ndarray,
    counts: np.ndarray,
) -> tuple:
    """Run the cascade from level ``first`` (from the box when 0): each level by its closed-form step, and
    fixed; a level whose step is not optimal by its QP (in ``qps[k]``, see :func:`qp_problem`) solved by the
    compiled active-set method (:mod:`taskctl.hqp_active_set`) if ``active_set``, until one that method
    declines. Returns ``(k, 0.0)`` for that level k (its normal equations left in the workspace, see
    :func:`solve_level`); once every level is solved, ``(DONE, clamp)`` with ``qdot`` = x clamped into the
    box and the largest clamp [rad/s] (inf when x is not finite), and every level's :func:`level_report` at
    ``qdot`` in ``levels``; ``(BAD_BOX, 0.0)`` for a box with a NaN bound or crossed bounds,
    ``(BAD_ROWS, 0.0)`` for rows that are not :func:`finite_and_ordered` (both checked when ``first`` is 0).
    ``levels`` holds each level's settings and gets its time [µs] (NaN without a clock) and report (see
    :data:`LEVEL_SIZE`); ``wi`` also holds the level table and, like ``ws``, the active-set method's scratch
    (``hqp_active_set.workspace_size`` of the most QP variables, and as many floats more for its solution),
    at the offsets of :data:`TABLE`, :data:`QP_FLOATS`, :data:`QP_INTS` (one array each instead of five
    arguments: a call's cost grows with its arguments); ``counts`` gets the levels solved and those that
    needed their QP (see :data:`SOLVED_LEVELS`)."""
    v = views(ws, wi)  # (once: the views of the workspace cost about as much as a level's closed form)
    count = levels.shape[0]
    table = wi[wi[TABLE] : wi[TABLE] + 4 * count].reshape(count, 4)
    if first == 0:
        if not _begin(v, wi, box_lo, box_hi):
            return BAD_BOX, 0.0
        n, n_eq, n_in = wi[N_JOINTS], wi[N_EQUALITY], wi[N_INEQUALITY]
        at = n_eq * (n + 1) + n_in * n  # (E, b and C before it; the inequality bounds from it)
        if not finite_and_ordered(rows[:at], rows[at : at + n_in], rows[at + n_in :]):
            return BAD_ROWS, 0.0
        counts[SOLVED_LEVELS] += count
    qp_ws, qp_wi = ws[wi[QP_FLOATS] :], wi[wi[QP_INTS] :]
    for k in range(first, count):
        start = _now_us(wi)
        level = levels[k]
        singular = (level[SINGULAR_DAMPING], level[SINGULAR_THRESHOLD])
        fix = k < count - 1
        status = solve_level(
            rows, weights, table, k, level[DAMPING], singular, closed_form, fix, tol, rank_tol, v, wi
        )
        if status == NEEDS_QP:
            counts[QP_LEVELS] += 1
            if not (active_set and _active_set_level(rows, weights, table, k, fix, tol, rank_tol, v, wi,
                                                     qps[k], qp_ws, qp_wi)):  # fmt: skip
                level[TIME] = _now_us(wi) - start
                return k, 0.0
        level[TIME] = _now_us(wi) - start
    clamp = _clamp(v[0], box_lo, box_hi, qdot)
    level_report(rows, weights, table, qdot, tol, wi, levels[:, REPORT:])
    return DONE, clamp


@njit(cache=True)
def _active_set_level(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    k: int,
    fix: bool,
    tol: float,
    rank_tol: float,
    v: tuple,
    wi: np.ndarray,
    qp: np.ndarray,
    qp_ws: np.ndarray,
    qp_wi: np.ndarray,
) -> bool:
    """Solve level ``k``'s QP by the compiled active-set method, move x to its optimum and fix the level
    (if ``fix``); False (nothing changed) when the method declines."""
    nv, nc = _qp_problem(rows, weights, table, k, tol, v, wi, qp)
    H, g, A, lower, upper, var_lo, var_hi = qp_views(qp, nv, nc, wi)
    y = qp_ws[qp_ws.shape[0] - nv :]
    if not hqp_active_set.solve(H, g, A, lower, upper, var_lo, var_hi, y, qp_ws, qp_wi):
        return False
    _qp_step(v, wi, y)
    if fix:
        _fix_level(rows, weights, table, k, rank_tol, v, wi)
    return True


@njit(cache=True)
def finite_and_ordered(numbers: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Every number finite and ``lower < upper`` row by row (the rows of a layout: its matrices' entries
    and equality values, its inequality bounds; NaN fails, and so do a +inf lower and a −inf upper)."""
    for value in numbers:
        if not np.isfinite(value):
            return False
    for i in range(lower.shape[0]):  # noqa: SIM110 - a loop compiles; all() of a generator does not
        if not lower[i] < upper[i]:
            return False
    return True


@njit(cache=True)
def _begin(v: tuple, wi: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> bool:
    """Start a cascade in the box (``v``: the workspace's :func:`views`): ``x`` = the point of the box
    nearest to 0 (the QPs' bounds, widened to contain x, keep it then), nothing fixed yet. False when a
    bound is NaN or ``box_lo > box_hi``."""
    x, lo, hi = v[0], v[1], v[2]
    for i in range(x.shape[0]):
        if not box_lo[i] <= box_hi[i]:
            return False
        lo[i], hi[i] = box_lo[i], box_hi[i]
        x[i] = min(max(box_lo[i], 0.0), box_hi[i])
    wi[FREE], wi[FIXED], wi[IDENTITY] = wi[N_JOINTS], 0, 1
    return True


@njit(cache=True)
def finish(ws: np.ndarray, wi: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, out: np.ndarray) -> float:
    """``out`` = ``x`` clamped into the box; returns the largest clamp [rad/s] (inf when x is not finite)."""
    return _clamp(views(ws, wi)[0], box_lo, box_hi, out)


#: The least distance [row units] to a bound within which :func:`level_report` counts an inequality row as
#: active (the cascade's own tolerance when larger).
ACTIVE_TOLERANCE = 1e-7


@njit(cache=True)
def level_report(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    qdot: np.ndarray,
    tol: float,
    wi: np.ndarray,
    out: np.ndarray,
) -> None:
    """Every level's report at ``qdot`` into ``out`` (a row per level): the weighted squared slack of its
    rows (each row's distance to its value or bounds), the largest slack (0 when every row holds) and the
    number of inequality rows within ``max(tol, ACTIVE_TOLERANCE)`` of a bound (``tol``: the cascade's)."""
    tol = max(tol, ACTIVE_TOLERANCE)
    for k in range(table.shape[0]):
        E, b, ew, C, lower, upper, cw = level_rows(rows, weights, table, k, wi)
        residual, slack, active = 0.0, 0.0, 0
        for i in range(E.shape[0]):
            error = _row_dot(E, i, qdot) - b[i]
            residual += ew[i] * error * error
            slack = max(slack, abs(error))
        for i in range(C.shape[0]):
            value = _row_dot(C, i, qdot)
            outside = max(lower[i] - value, value - upper[i])  # ≤ 0 where the row holds
            if outside >= -tol:
                active += 1
            if outside > 0.0:
                residual += cw[i] * outside * outside
                slack = max(slack, outside)
        out[k, 0], out[k, 1], out[k, 2] = residual, slack, active


@njit(cache=True)
def _clamp(x: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, out: np.ndarray) -> float:
    """``out`` = ``x`` clamped into the box; the largest clamp (inf when x is not finite)."""
    worst = 0.0
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            out[i] = 0.0
            worst = np.inf
            continue
        out[i] = min(max(x[i], box_lo[i]), box_hi[i])
        worst = max(worst, abs(out[i] - x[i]))
    return worst


@njit(cache=True)
def solve_level(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    k: int,
    damping: float,
    singular: tuple[float, float],
    closed_form: bool,
    fix: bool,
    tol: float,
    rank_tol: float,
    v: tuple,
    wi: np.ndarray,
) -> int:
    """Take level ``k``'s closed-form step when it is optimal, and fix the level (if ``fix``): ``SOLVED``;
    else leave its normal equations in ``H``, ``grad`` and return ``NEEDS_QP`` (``v``: the :func:`views`).

    The closed-form step minimises ``½ Σ w‖E·x − b‖² + ½ λ‖x‖²`` over ``x + Z·dz`` (Cholesky), ignoring
    the level's inequality rows; it is optimal when the result satisfies them, the box and the fixed rows
    (within ``tol``). ``singular`` is ``(λ_s², ε)`` of :func:`_damp_singular_directions` (λ_s² = 0: off);
    when the box would cut that step short (Z the identity), the damping is derived again with each joint
    weighted by the share of its step the box leaves. A level whose inequality rows are the joint
    velocities (``C = I``) while only the box is fixed is solved joint by joint instead (see
    :func:`_joint_level`)."""
    x, lo, hi, grad, dz, candidate, Z, Z_next, H, L, Q, G, G_lo, G_hi, Ez, A = v
    r, identity = wi[FREE], wi[IDENTITY] == 1
    if r == 0:
        return SOLVED
    E, b, ew, C, lower, upper, cw = level_rows(rows, weights, table, k, wi)
    joint_c = _is_identity(C)
    if closed_form and identity and wi[FIXED] == 0 and E.shape[0] == 0 and joint_c:
        _joint_level(x, lo, hi, lower, upper, cw, damping, fix)
        return SOLVED
    _project(E, Z, r, identity, Ez)
    ok = _normal_equations(E, b, ew, Ez, x, Z, r, identity, damping, H, grad)
    stepped = False  # (dz holds the closed-form step of H, grad)
    if ok and singular[0] > 0.0 and E.shape[0]:
        level = (Ez[: E.shape[0]], ew, x, Z, r, identity, damping, singular, H, grad, L, Q, candidate)
        _damp_singular_directions(*level, False, dz)
        stepped = identity and _cholesky_solve(H[:r, :r], L[:r, :r], grad[:r], dz[:r])
        if stepped and _cut_short(x, lo, hi, dz):  # (its joints count as much as the box leaves them)
            _room_scales(x, lo, hi, dz)
            _normal_equations(E, b, ew, Ez, x, Z, r, identity, damping, H, grad)
            _damp_singular_directions(*level, True, dz)
            stepped = False
    if ok and closed_form and not stepped:
        ok = _cholesky_solve(H[:r, :r], L[:r, :r], grad[:r], dz[:r])
    if not (ok and closed_form):
        return NEEDS_QP
    _moved(x, Z, dz, r, identity, candidate)
    if not _feasible(candidate, lo, hi, G[: wi[FIXED]], G_lo, G_hi, C, lower, upper, tol):
        return NEEDS_QP
    x[:] = candidate
    if fix:
        _fix(E, Ez, C, lower, upper, joint_c, rank_tol, x, lo, hi, Z, Z_next, Q, G, G_lo, G_hi, A, wi)
    return SOLVED


@njit(cache=True)
def _is_identity(C: np.ndarray) -> bool:
    """True when the rows ``C`` are exactly the identity (the joint velocities themselves)."""
    m, n = C.shape
    if m != n:
        return False
    for i in range(m):
        for j in range(n):
            if C[i, j] != (1.0 if i == j else 0.0):
                return False
    return True


@njit(cache=True)
def fix_level(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    k: int,
    rank_tol: float,
    ws: np.ndarray,
    wi: np.ndarray,
) -> None:
    """Fix level ``k`` at the current ``x`` after its QP (see :func:`_fix`)."""
    _fix_level(rows, weights, table, k, rank_tol, views(ws, wi), wi)


@njit(cache=True)
def _fix_level(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    k: int,
    rank_tol: float,
    v: tuple,
    wi: np.ndarray,
) -> None:
    x, lo, hi, _, _, _, Z, Z_next, _, _, Q, G, G_lo, G_hi, Ez, A = v
    E, _, _, C, lower, upper, _ = level_rows(rows, weights, table, k, wi)
    _project(E, Z, wi[FREE], wi[IDENTITY] == 1, Ez)
    _fix(E, Ez, C, lower, upper, _is_identity(C), rank_tol, x, lo, hi, Z, Z_next, Q, G, G_lo, G_hi, A, wi)


@njit(cache=True)
def _fix(
    E: np.ndarray,
    Ez: np.ndarray,
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    joint_c: bool,
    rank_tol: float,
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    Z: np.ndarray,
    Z_next: np.ndarray,
    Q: np.ndarray,
    G: np.ndarray,
    G_lo: np.ndarray,
    G_hi: np.ndarray,
    A: np.ndarray,
    wi: np.ndarray,
) -> None:
    """Keep a level's inequality rows, relaxed to contain what they reached at ``x`` (no row may get
    worse; joint-space rows narrow the box, also among other rows), and its equality rows' values: restrict
    ``Z`` to the null space of ``Ez = E·Z`` (directions whose QR pivot is below ``rank_tol`` times the
    largest, or 1, are free)."""
    n = x.shape[0]
    if joint_c:
        _narrow_box(lo, hi, lower, upper, x)
    else:
        g = wi[FIXED]
        for i in range(C.shape[0]):
            j = _unit_column(C, i)
            if j >= 0:  # (the row is joint j's velocity: it narrows the box)
                _narrow_joint(lo, hi, j, lower[i], upper[i], x[j])
                continue
            value = 0.0
            for j in range(n):
                G[g, j] = C[i, j]
                value += C[i, j] * x[j]
            G_lo[g], G_hi[g] = min(lower[i], value), max(upper[i], value)
            g += 1
        wi[FIXED] = g
    if E.shape[0] and wi[FREE]:
        _restrict_null_space(Ez[: E.shape[0]], Z, Z_next, Q, A, rank_tol, wi)


@njit(cache=True)
def _unit_column(C: np.ndarray, i: int) -> int:
    """The joint j of a row ``C[i] = e_jᵀ`` (one entry 1, the others 0), else -1."""
    j = -1
    for c in range(C.shape[1]):
        if C[i, c] == 0.0:
            continue
        if C[i, c] != 1.0 or j >= 0:
            return -1
        j = c
    return j


@njit(cache=True)
def _joint_level(
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    weights: np.ndarray,
    damping: float,
    fix: bool,
) -> None:
    """``x = argmin Σ w_i·dist(x_i, [lower_i, upper_i])² + λ·‖x‖²`` joint by joint: ``w_i/(w_i + λ)`` of the
    point of ``[lower_i, upper_i]`` nearest to 0, clamped into the box (the objective is convex in each
    joint); the box then narrows to ``[lower, upper]`` widened to contain x (if ``fix``)."""
    for i in range(x.shape[0]):
        value = min(max(lower[i], 0.0), upper[i]) * weights[i] / (weights[i] + damping)
        x[i] = min(max(value, lo[i]), hi[i])
    if fix:
        _narrow_box(lo, hi, lower, upper, x)


@njit(cache=True)
def _narrow_box(lo: np.ndarray, hi: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray) -> None:
    """Narrow the box to joint-space rows ``[lower, upper]``, widened to contain ``x``."""
    for i in range(x.shape[0]):
        _narrow_joint(lo, hi, i, lower[i], upper[i], x[i])


@njit(cache=True)
def _narrow_joint(lo: np.ndarray, hi: np.ndarray, j: int, lower: float, upper: float, x: float) -> None:
    """Narrow joint j's box to ``[lower, upper]``, widened to contain ``x``."""
    lo[j] = max(lo[j], min(lower, x))
    hi[j] = min(hi[j], max(upper, x))


@njit(cache=True)
def _normal_equations(
    E: np.ndarray,
    b: np.ndarray,
    ew: np.ndarray,
    Ez: np.ndarray,
    x: np.ndarray,
    Z: np.ndarray,
    r: int,
    identity: bool,
    damping: float,
    H: np.ndarray,
    grad: np.ndarray,
) -> bool:
    """``H = Ezᵀ W Ez + λI`` and ``grad = Ezᵀ W (b − E·x) − λ Zᵀx`` in the null-space coordinates
    (``Ez = E·Z``, already projected); False when a value is not finite."""
    n, m = x.shape[0], E.shape[0]
    for i in range(r):  # −λ Zᵀx
        grad[i] = -damping * (x[i] if identity else _column_dot(Z, i, x))
    for row in range(m):
        residual = b[row]
        for j in range(n):
            residual -= E[row, j] * x[j]
        residual *= ew[row]
        for i in range(r):
            grad[i] += Ez[row, i] * residual
    for i in range(r):
        for j in range(i + 1):
            value = 0.0
            for row in range(m):
                value += ew[row] * Ez[row, i] * Ez[row, j]
            H[i, j] = H[j, i] = value
        H[i, i] += damping
    total = 0.0
    for i in range(r):
        total += grad[i] + H[i, i]
    return np.isfinite(total)


@njit(cache=True)
def _damp_singular_directions(
    Ez: np.ndarray,
    ew: np.ndarray,
    x: np.ndarray,
    Z: np.ndarray,
    r: int,
    identity: bool,
    damping: float,
    singular: tuple[float, float],
    H: np.ndarray,
    grad: np.ndarray,
    M: np.ndarray,
    V: np.ndarray,
    Zx: np.ndarray,
    scaled: bool,
    scale: np.ndarray,
) -> None:
    """Add ``λ_s²·(1 − σ²/ε²)²·(v·(Zᵀx + dz))²/2`` to the level's objective for every right singular
    direction ``v`` of ``J = W^½·Ez`` whose singular value σ is below ε (``singular = (λ_s², ε)``): damping
    where the rows are nearly singular, and only there (the full λ_s² at σ = 0, nothing from σ = ε on).

    With ``scaled`` (Z the identity), the columns of J are first weighted by ``scale`` (the share of its step
    that the box leaves each joint, see :func:`_room_scales`), and each damped direction is ``S·v``
    normalised: a joint that the box stops (a joint-limit band's edge) counts as little as it can move, so a
    direction that is singular for the joints left is damped too (otherwise only λ damps it, and the command
    swings between its velocity limits tick after tick, e.g. an arm stretched while w1 sits at its band).

    A bound checks first, cheaply, that no σ is below ε (``σ_min² ≥ 1/trace((J·Jᵀ)⁻¹)``, Cholesky); only
    otherwise are the singular directions computed (Jacobi eigen-decomposition of ``JᵀJ``). Uses ``M``,
    ``V`` (r×r or larger) and ``Zx`` (r or longer) as scratch."""
    strength, threshold = singular
    m = Ez.shape[0]
    k = min(m, r)  # the singular values of the row space
    if _smallest_eigenvalue_bound(Ez, ew, r, damping, H, M, V, scaled, scale) >= threshold * threshold:
        return
    for i in range(r):
        for j in range(r):
            M[i, j] = H[i, j] - (damping if i == j else 0.0)
            if scaled:
                M[i, j] *= scale[i] * scale[j]
    _symmetric_eigen(M[:r, :r], V[:r, :r])
    order = np.argsort(np.diag(M[:r, :r]))[::-1]
    for i in range(r):
        Zx[i] = x[i] if identity else _column_dot(Z, i, x)
    for index in order[:k]:
        s2 = max(M[index, index], 0.0)
        if s2 >= threshold * threshold or (scaled and not _scaled_direction(V, index, scale, r)):
            continue
        weight = strength * (1.0 - s2 / (threshold * threshold)) ** 2
        along = 0.0
        for i in range(r):
            along += V[i, index] * Zx[i]
        for i in range(r):
            grad[i] -= weight * V[i, index] * along
            for j in range(r):
                H[i, j] += weight * V[i, index] * V[j, index]


#: The speed [rad/s] below which a step counts as no step in :func:`_room_scales` (so that its weights are
#: continuous at a zero step).
SMALL_STEP = 1e-3


@njit(cache=True)
def _room(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, dz: np.ndarray, i: int) -> float:
    """How far [rad/s] the box lets joint i move from ``x`` on the side of the step ``dz``."""
    return max(hi[i] - x[i] if dz[i] > 0.0 else x[i] - lo[i], 0.0)


@njit(cache=True)
def _cut_short(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, dz: np.ndarray) -> bool:
    """True when the box cuts the step ``dz`` (Z the identity) from ``x`` short for some joint."""
    for i in range(x.shape[0]):  # noqa: SIM110 - a loop compiles; any() of a generator does not
        if _room(x, lo, hi, dz, i) < abs(dz[i]):
            return True
    return False


@njit(cache=True)
def _room_scales(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, dz: np.ndarray) -> None:
    """Replace the step ``dz`` (Z the identity) by each joint's weight in the singularity analysis: 1 when
    the box leaves the joint room for its step from ``x``, else the share it leaves,
    ``(room + δ)/(|dz| + δ)`` (δ = :data:`SMALL_STEP`)."""
    for i in range(x.shape[0]):
        room, step = _room(x, lo, hi, dz, i), abs(dz[i])
        dz[i] = 1.0 if room >= step else (room + SMALL_STEP) / (step + SMALL_STEP)


@njit(cache=True)
def _scaled_direction(V: np.ndarray, index: int, scale: np.ndarray, r: int) -> bool:
    """Column ``index`` of V ← ``S·v`` normalised (the joint-space direction of a singular direction of the
    weighted rows ``J·S``); False (V unchanged) when ``S·v`` vanishes (excluded joints only)."""
    norm2 = 0.0
    for i in range(r):
        norm2 += (scale[i] * V[i, index]) ** 2
    if not norm2 > 1e-12:
        return False
    norm = np.sqrt(norm2)
    for i in range(r):
        V[i, index] = scale[i] * V[i, index] / norm
    return True


@njit(cache=True)
def _smallest_eigenvalue_bound(
    Ez: np.ndarray,
    ew: np.ndarray,
    r: int,
    damping: float,
    H: np.ndarray,
    M: np.ndarray,
    L: np.ndarray,
    scaled: bool,
    scale: np.ndarray,
) -> float:
    """A lower bound on the smallest squared singular value of the row space of ``J = W^½·Ez`` (its columns
    weighted by ``scale`` if ``scaled``): ``1/trace(G⁻¹)`` of its Gram matrix G (``J·Jᵀ`` when it has at
    most r rows, else ``JᵀJ = H − λI``); 0 when G is singular."""
    m = Ez.shape[0]
    k = min(m, r)
    for i in range(k):
        for j in range(i + 1):
            if m <= r:
                value = 0.0
                for c in range(r):
                    value += Ez[i, c] * Ez[j, c] * (scale[c] * scale[c] if scaled else 1.0)
                value *= np.sqrt(ew[i] * ew[j])
            else:
                value = H[i, j] - (damping if i == j else 0.0)
                if scaled:
                    value *= scale[i] * scale[j]
            M[i, j] = M[j, i] = value
    G, F = M[:k, :k], L[:k, :k]
    if not hqp_active_set.cholesky(G, F) > 0.0:  # G = F·Fᵀ
        return 0.0
    trace = 0.0  # trace(G⁻¹) = ‖F⁻¹‖²_F, column by column of F⁻¹ (forward substitution)
    for column in range(k):
        for i in range(column, k):
            value = 1.0 if i == column else 0.0
            for p in range(column, i):
                value -= F[i, p] * G[p, column]  # (G's lower part holds F⁻¹'s column, above: G)
            G[i, column] = value / F[i, i]
            trace += G[i, column] * G[i, column]
    return 1.0 / trace


@njit(cache=True)
def _symmetric_eigen(A: np.ndarray, V: np.ndarray) -> None:
    """Cyclic Jacobi eigen-decomposition of a symmetric A (overwritten: its diagonal ends holding the
    eigenvalues) with the eigenvectors in the columns of V."""
    r = A.shape[0]
    V[:, :] = 0.0
    for i in range(r):
        V[i, i] = 1.0
    scale = 0.0
    for i in range(r):
        for j in range(r):
            scale += A[i, j] * A[i, j]
    for _ in range(50):
        off = 0.0
        for p in range(r):
            for q in range(p + 1, r):
                off += A[p, q] * A[p, q]
        if off <= 1e-30 * scale:
            return
        for p in range(r - 1):
            for q in range(p + 1, r):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for i in range(r):  # A ← A·R, then Rᵀ·A, V ← V·R
                    aip, aiq = A[i, p], A[i, q]
                    A[i, p], A[i, q] = c * aip - s * aiq, s * aip + c * aiq
                for i in range(r):
                    api, aqi = A[p, i], A[q, i]
                    A[p, i], A[q, i] = c * api - s * aqi, s * api + c * aqi
                for i in range(r):
                    vip, viq = V[i, p], V[i, q]
                    V[i, p], V[i, q] = c * vip - s * viq, s * vip + c * viq


@njit(cache=True)
def _project(E: np.ndarray, Z: np.ndarray, r: int, identity: bool, out: np.ndarray) -> None:
    """``out[:m, :r] = E·Z[:, :r]`` (``E`` itself when Z is the identity)."""
    m, n = E.shape
    for row in range(m):
        for i in range(r):
            if identity:
                out[row, i] = E[row, i]
                continue
            value = 0.0
            for j in range(n):
                value += E[row, j] * Z[j, i]
            out[row, i] = value


@njit(cache=True)
def _column_dot(Z: np.ndarray, column: int, v: np.ndarray) -> float:
    value = 0.0
    for j in range(v.shape[0]):
        value += Z[j, column] * v[j]
    return value


@njit(cache=True)
def _cholesky_solve(H: np.ndarray, L: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """``out = H⁻¹·rhs`` for a symmetric positive definite ``H`` (lower factor in ``L``); False when H is
    not positive definite (or has NaN entries)."""
    r = H.shape[0]
    if not hqp_active_set.cholesky(H, L) > 0.0:
        return False
    for i in range(r):  # L·y = rhs
        value = rhs[i]
        for p in range(i):
            value -= L[i, p] * out[p]
        out[i] = value / L[i, i]
    for i in range(r - 1, -1, -1):  # Lᵀ·out = y
        value = out[i]
        for p in range(i + 1, r):
            value -= L[p, i] * out[p]
        out[i] = value / L[i, i]
    return True


@njit(cache=True)
def _moved(x: np.ndarray, Z: np.ndarray, dz: np.ndarray, r: int, identity: bool, out: np.ndarray) -> None:
    """``out = x + Z·dz``."""
    for j in range(x.shape[0]):
        if identity:
            out[j] = x[j] + dz[j]
            continue
        value = x[j]
        for i in range(r):
            value += Z[j, i] * dz[i]
        out[j] = value


@njit(cache=True)
def _feasible(
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    G: np.ndarray,
    G_lo: np.ndarray,
    G_hi: np.ndarray,
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    tol: float,
) -> bool:
    """True when ``x`` lies in the box and satisfies the fixed rows ``G`` and the level rows ``C`` (± tol)."""
    for i in range(x.shape[0]):
        if not (lo[i] - tol <= x[i] <= hi[i] + tol):
            return False
    return _rows_hold(G, G_lo, G_hi, x, tol) and _rows_hold(C, lower, upper, x, tol)


@njit(cache=True)
def _rows_hold(M: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray, tol: float) -> bool:
    """``lower − tol ≤ M·x ≤ upper + tol`` row by row."""
    for i in range(M.shape[0]):  # noqa: SIM110 - a loop compiles; all() of a generator does not
        if not (lower[i] - tol <= _row_dot(M, i, x) <= upper[i] + tol):
            return False
    return True


@njit(cache=True)
def _restrict_null_space(
    Ez: np.ndarray,
    Z: np.ndarray,
    Z_next: np.ndarray,
    Q: np.ndarray,
    A: np.ndarray,
    rank_tol: float,
    wi: np.ndarray,
) -> None:
    """``Z ← Z·N`` with ``N`` an orthonormal basis of the null space of ``Ez`` (m×r): QR with column
    pivoting of ``Ezᵀ`` (``Ezᵀ·P = Q·R``), whose columns of Q beyond the rank span the null space."""
    m, r, identity = Ez.shape[0], wi[FREE], wi[IDENTITY] == 1
    for i in range(r):
        for row in range(m):
            A[i, row] = Ez[row, i]
    rank = _householder_rank(A[:r, :m], Q[:r, :r], rank_tol)
    free = r - rank
    for j in range(Z.shape[0]):
        for c in range(free):
            if identity:
                Z_next[j, c] = Q[j, rank + c]
                continue
            value = 0.0
            for i in range(r):
                value += Z[j, i] * Q[i, rank + c]
            Z_next[j, c] = value
    Z[:, :free] = Z_next[:, :free]
    wi[FREE], wi[IDENTITY] = free, 0


@njit(cache=True)
def _householder_rank(A: np.ndarray, Q: np.ndarray, rank_tol: float) -> int:
    """Householder QR with column pivoting of ``A`` (r×m, overwritten): returns the rank and leaves the
    orthogonal factor in ``Q`` (r×r). A pivot ``|R_kk|`` at or below ``rank_tol·max(|R_00|, 1)`` ends it."""
    r, m = A.shape
    Q[:, :] = 0.0
    for i in range(r):
        Q[i, i] = 1.0
    threshold = 0.0
    rank = 0
    for k in range(min(r, m)):
        best, pivot = -1.0, k
        for j in range(k, m):
            norm2 = 0.0
            for i in range(k, r):
                norm2 += A[i, j] * A[i, j]
            if norm2 > best:
                best, pivot = norm2, j
        norm = np.sqrt(best)
        if k == 0:
            threshold = rank_tol * max(norm, 1.0)
        if not norm > threshold:
            break
        if pivot != k:
            for i in range(r):
                A[i, k], A[i, pivot] = A[i, pivot], A[i, k]
        alpha = -norm if A[k, k] >= 0.0 else norm
        head = A[k, k] - alpha  # v = (head, A[k+1:, k]), ‖v‖² = 2·norm·(norm + |A[k, k]|)
        beta = 1.0 / (norm * (norm + abs(A[k, k])))
        for j in range(k + 1, m):  # A ← (I − β v vᵀ) A
            s = head * A[k, j]
            for i in range(k + 1, r):
                s += A[i, k] * A[i, j]
            s *= beta
            A[k, j] -= s * head
            for i in range(k + 1, r):
                A[i, j] -= s * A[i, k]
        for i in range(r):  # Q ← Q (I − β v vᵀ)
            s = Q[i, k] * head
            for p in range(k + 1, r):
                s += Q[i, p] * A[p, k]
            s *= beta
            Q[i, k] -= s * head
            for p in range(k + 1, r):
                Q[i, p] -= s * A[p, k]
        A[k, k] = alpha
        rank += 1
    return rank


@njit(cache=True)
def qp_views(qp: np.ndarray, nv: int, nc: int, wi: np.ndarray) -> tuple:
    """``(H, g, A, lower, upper, var_lo, var_hi)`` of a QP with nv variables and nc rows in the QP buffer
    (laid out for the current nv; the row vectors have room for the most rows)."""
    most = wi[LEVEL_INEQUALITY] + wi[N_INEQUALITY] + wi[N_JOINTS]
    g, var_lo, var_hi = qp[:nv], qp[nv : 2 * nv], qp[2 * nv : 3 * nv]
    at = 3 * nv
    lower, upper = qp[at : at + nc], qp[at + most : at + most + nc]
    at += 2 * most
    H = qp[at : at + nv * nv].reshape(nv, nv)
    at += nv * nv
    return H, g, qp[at : at + nc * nv].reshape(nc, nv), lower, upper, var_lo, var_hi


@njit(cache=True)
def qp_problem(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    k: int,
    tol: float,
    ws: np.ndarray,
    wi: np.ndarray,
    qp: np.ndarray,
) -> tuple:
    """Write level ``k`` (its normal equations in ``H``, ``grad``) as a QP over ``(dz, slack)`` into the QP
    buffer; returns ``(nv, nc)`` (see :func:`qp_views`).

    Rows: the level's inequality rows with one slack each, the fixed rows and, unless Z is the identity (then
    the box bounds the variables), the box on ``x + Z·dz``. The fixed rows' and the box's bounds are widened
    by ``tol`` and to contain x, so that ``dz = 0`` is feasible. Rows that vanish in the null space (fixed
    by higher levels, they hold at x) are left out."""
    return _qp_problem(rows, weights, table, k, tol, views(ws, wi), wi, qp)


@njit(cache=True)
def _qp_problem(
    rows: np.ndarray,
    weights: np.ndarray,
    table: np.ndarray,
    k: int,
    tol: float,
    v: tuple,
    wi: np.ndarray,
    qp: np.ndarray,
) -> tuple:
    x, lo, hi, grad, _, _, Z, _, H, _, _, G, G_lo, G_hi, _, _ = v
    _, _, _, C, lower, upper, cw = level_rows(rows, weights, table, k, wi)
    r, g, identity, n = wi[FREE], wi[FIXED], wi[IDENTITY] == 1, x.shape[0]
    p = C.shape[0]
    nv = r + p
    Hq, gq, A, row_lo, row_hi, var_lo, var_hi = qp_views(qp, nv, p + g + n, wi)
    Hq[:, :] = 0.0
    Hq[:r, :r] = H[:r, :r]
    gq[:] = 0.0
    var_lo[:] = -np.inf
    var_hi[:] = np.inf
    for i in range(r):
        gq[i] = -grad[i]
        if identity:
            var_lo[i], var_hi[i] = min(lo[i] - x[i], 0.0) - tol, max(hi[i] - x[i], 0.0) + tol
    for i in range(p):
        Hq[r + i, r + i] = cw[i]
    nc = 0
    for i in range(p):  # the level's rows, each with its slack (so never vanishing)
        _put_row(C, i, Z, r, identity, A[nc])
        A[nc, r + i] = 1.0
        value = _row_dot(C, i, x)
        row_lo[nc], row_hi[nc] = lower[i] - value, upper[i] - value
        nc += 1
    for i in range(g):  # the fixed rows
        if _put_row(G, i, Z, r, identity, A[nc]):
            value = _row_dot(G, i, x)
            row_lo[nc], row_hi[nc] = min(G_lo[i] - value, 0.0) - tol, max(G_hi[i] - value, 0.0) + tol
            nc += 1
    if not identity:  # the box on x + Z·dz: row j of Z
        for j in range(n):
            if _put_row(Z, j, Z, r, True, A[nc]):
                row_lo[nc], row_hi[nc] = min(lo[j] - x[j], 0.0) - tol, max(hi[j] - x[j], 0.0) + tol
                nc += 1
    return nv, nc


@njit(cache=True)
def qp_step(ws: np.ndarray, wi: np.ndarray, y: np.ndarray) -> None:
    """Move x by the QP's solution: ``x += Z·dz`` with ``dz = y[:r]`` (the rest of y are the slacks)."""
    _qp_step(views(ws, wi), wi, y)


@njit(cache=True)
def _qp_step(v: tuple, wi: np.ndarray, y: np.ndarray) -> None:
    _moved(v[0], v[6], y, wi[FREE], wi[IDENTITY] == 1, v[0])


@njit(cache=True)
def _put_row(M: np.ndarray, i: int, Z: np.ndarray, r: int, identity: bool, out: np.ndarray) -> bool:
    """``out[:r] = M[i]·Z`` (``M[i, :r]`` when Z is the identity), ``out[r:] = 0``; True when some entry of
    the row exceeds 1e-12 in magnitude."""
    largest = 0.0
    for c in range(r):
        value = M[i, c]
        if not identity:
            value = 0.0
            for j in range(M.shape[1]):
                value += M[i, j] * Z[j, c]
        out[c] = value
        largest = max(largest, abs(value))
    out[r:] = 0.0
    return largest > 1e-12


@njit(cache=True)
def _row_dot(M: np.ndarray, i: int, x: np.ndarray) -> float:
    value = 0.0
    for j in range(x.shape[0]):
        value += M[i, j] * x[j]
    return value
