"""The HQP's compiled numerics (taskctl.hqp_kernels) against numpy/LAPACK on random inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taskctl import hqp_kernels as kernels


def rank_deficient(rng: np.random.Generator, m: int, r: int, rank: int) -> np.ndarray:
    """An m×r matrix of the given rank (entries of order 1)."""
    return rng.normal(size=(m, rank)) @ rng.normal(size=(rank, r))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 12), st.integers(1, 14), st.integers(0, 14), st.integers(0, 2**31))
def test_the_qr_null_space_is_the_svd_null_space(m: int, r: int, rank: int, seed: int) -> None:
    rank = min(rank, m, r)
    Ez = rank_deficient(np.random.default_rng(seed), m, r, rank)
    A, Q = Ez.T.copy(), np.empty((r, r))
    found = kernels._householder_rank(A, Q, 1e-9)
    s = np.linalg.svd(Ez, compute_uv=False)
    assert found == np.count_nonzero(s > 1e-9 * max(s[0], 1.0))
    np.testing.assert_allclose(Q.T @ Q, np.eye(r), atol=1e-12)  # orthogonal
    null = Q[:, found:]
    np.testing.assert_allclose(Ez @ null, 0.0, atol=1e-9 * max(s[0], 1.0) * 10)
    assert null.shape[1] == r - np.linalg.matrix_rank(Ez, tol=1e-9 * max(s[0], 1.0))


def test_a_zero_matrix_has_a_full_null_space() -> None:
    A, Q = np.zeros((4, 3)), np.empty((4, 4))
    assert kernels._householder_rank(A, Q, 1e-9) == 0
    np.testing.assert_array_equal(Q, np.eye(4))


@pytest.mark.parametrize("r", [1, 3, 7, 14])
def test_cholesky_solve_matches_numpy(r: int) -> None:
    rng = np.random.default_rng(r)
    M = rng.normal(size=(r, r))
    H, rhs = M @ M.T + 1e-3 * np.eye(r), rng.normal(size=r)
    out, L = np.empty(r), np.empty((r, r))
    assert kernels._cholesky_solve(H, L, rhs, out)
    np.testing.assert_allclose(out, np.linalg.solve(H, rhs), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("bad", [np.nan, -1.0])
def test_cholesky_refuses_what_is_not_positive_definite(bad: float) -> None:
    H = np.eye(3)
    H[1, 1] = bad
    assert not kernels._cholesky_solve(H, np.empty((3, 3)), np.ones(3), np.empty(3))


def test_begin_refuses_nan_and_crossed_bounds() -> None:
    n = 3
    ints = np.zeros(kernels.INT_SIZE, dtype=np.int64)
    ints[: kernels.FREE] = n, 0, 0, 0, 0
    floats = np.zeros(kernels.workspace_size(n, 0, 0))
    assert kernels._begin(
        kernels.views(floats, ints), ints, np.array([-1.0, 0.5, -2.0]), np.array([1.0, 1.0, -1.0])
    )
    np.testing.assert_array_equal(kernels.views(floats, ints)[0], [0.0, 0.5, -1.0])  # nearest to 0
    assert not kernels._begin(kernels.views(floats, ints), ints, np.array([0.0, np.nan, 0.0]), np.ones(n))
    assert not kernels._begin(kernels.views(floats, ints), ints, np.array([0.0, 2.0, 0.0]), np.ones(n))


def test_finish_clamps_and_reports_the_excess() -> None:
    n = 2
    ints = np.zeros(kernels.INT_SIZE, dtype=np.int64)
    ints[: kernels.FREE] = n, 0, 0, 0, 0
    floats = np.zeros(kernels.workspace_size(n, 0, 0))
    kernels.views(floats, ints)[0][:] = [1.5, -0.25]
    out = np.empty(n)
    assert kernels.finish(floats, ints, -np.ones(n), np.ones(n), out) == pytest.approx(0.5)
    np.testing.assert_array_equal(out, [1.0, -0.25])
    kernels.views(floats, ints)[0][0] = np.nan
    assert kernels.finish(floats, ints, -np.ones(n), np.ones(n), out) == np.inf
    assert np.isfinite(out).all()


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 14), st.integers(0, 2**31))
def test_jacobi_eigen_matches_numpy(r: int, seed: int) -> None:
    M = np.random.default_rng(seed).normal(size=(r, r))
    A = M @ M.T
    work, V = A.copy(), np.empty((r, r))
    kernels._symmetric_eigen(work, V)
    values = np.diag(work)
    np.testing.assert_allclose(np.sort(values), np.linalg.eigvalsh(A), atol=1e-9 * max(1.0, np.abs(A).max()))
    np.testing.assert_allclose(V @ np.diag(values) @ V.T, A, atol=1e-9 * max(1.0, np.abs(A).max()))
    np.testing.assert_allclose(V.T @ V, np.eye(r), atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 8), st.integers(1, 9), st.integers(0, 2**31))
def test_the_singular_value_bound_is_a_lower_bound_within_a_factor_of_the_rank(
    m: int, r: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    Ez, ew = rng.normal(size=(m, r)), rng.uniform(0.5, 2.0, size=m)
    J = np.sqrt(ew)[:, None] * Ez
    smallest = np.linalg.svd(J, compute_uv=False)[min(m, r) - 1] ** 2
    damping = 1e-3
    H = J.T @ J + damping * np.eye(r)
    scratch = np.empty((9, 9)), np.empty((9, 9))
    bound = kernels._smallest_eigenvalue_bound(Ez, ew, r, damping, H, *scratch, False, np.ones(r))
    assert bound <= smallest * (1 + 1e-9) + 1e-15
    assert bound >= smallest / min(m, r) * (1 - 1e-9)


def damped_normal_equations(J: np.ndarray, damping: float, strength: float, eps: float) -> np.ndarray:
    """The oracle: ``JᵀJ + λI + Σ_{σ<ε} λ_s²(1 − σ²/ε²)² v vᵀ`` from numpy's SVD (row-space directions)."""
    _, s, Vt = np.linalg.svd(J)
    H = J.T @ J + damping * np.eye(J.shape[1])
    for sigma, v in zip(s, Vt, strict=False):
        if sigma < eps:
            H += strength * (1 - sigma**2 / eps**2) ** 2 * np.outer(v, v)
    return H


@pytest.mark.parametrize("sigma", [1e-6, 1e-4, 0.01, 0.019, 0.5])
def test_singular_directions_are_damped_as_the_svd_says(sigma: float) -> None:
    rng = np.random.default_rng(3)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    s = np.array([2.0, 1.7, 1.5, 0.4, 0.3, sigma])
    J = U @ np.diag(s) @ V[:, :6].T  # 6×7, its smallest row-space singular value is sigma
    H, grad = damp(J, np.zeros(7))
    np.testing.assert_allclose(H, damped_normal_equations(J, *SINGULAR), atol=1e-10)
    np.testing.assert_array_equal(grad, 0.0)  # (x = 0: nothing to damp away)


SINGULAR = (1e-6, 2e-4, 0.02)  # damping λ², singular damping λ_s², threshold ε


def damp(J: np.ndarray, x: np.ndarray, scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """H and grad of a level with rows J (unit weights, Z = I, b = 0) after the singular damping (its
    analysis with the columns weighted by ``scale``, if given)."""
    damping, strength, eps = SINGULAR
    r = J.shape[1]
    H, grad = J.T @ J + damping * np.eye(r), -J.T @ (J @ x) - damping * x
    scratch = [np.empty((r, r)), np.empty((r, r)), np.empty(r)]
    weights = (scale is not None, np.ones(r) if scale is None else scale)
    kernels._damp_singular_directions(
        J, np.ones(len(J)), x, np.eye(r), r, True, damping, (strength, eps), H, grad, *scratch, *weights
    )
    return H, grad


def test_a_joint_without_room_leaves_its_singular_direction_to_be_damped() -> None:
    """Six joints nearly singular (σ = 1e-3) and a seventh that makes the rows well conditioned: unweighted,
    nothing is damped; with the seventh's weight 0 (its box closed), the six joints' singular direction is
    damped fully, as numpy's SVD of the six columns says, and the seventh not at all."""
    rng = np.random.default_rng(5)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    six = U @ np.diag([2.0, 1.7, 1.5, 0.9, 0.6, 1e-3]) @ V.T
    J = np.insert(six, 5, 0.8 * U[:, 5] + 0.3 * rng.normal(size=6), axis=1)  # column 5: the seventh joint
    assert np.linalg.svd(J, compute_uv=False).min() > SINGULAR[2]
    bare = J.T @ J + SINGULAR[0] * np.eye(7)
    np.testing.assert_allclose(damp(J, np.zeros(7))[0], bare, atol=1e-12)
    scale = np.ones(7)
    scale[5] = 0.0
    extra = damp(J, np.zeros(7), scale)[0] - bare
    _, strength, eps = SINGULAR
    direction = np.insert(V[:, 5], 5, 0.0)
    expected = strength * (1 - (1e-3 / eps) ** 2) ** 2 * np.outer(direction, direction)
    np.testing.assert_allclose(extra, expected, atol=1e-9)


def test_an_exactly_singular_direction_gets_the_full_damping() -> None:
    rng = np.random.default_rng(4)
    J = rng.normal(size=(6, 7))
    J[5] = J[4]  # rank 5: one row-space singular value is 0, besides the structural null direction
    H, _ = damp(J, np.zeros(7))
    extra = H - (J.T @ J + SINGULAR[0] * np.eye(7))
    assert np.trace(extra) == pytest.approx(SINGULAR[1], rel=1e-9)  # one direction, fully damped
    assert np.linalg.eigvalsh(extra).min() > -1e-12
    null = np.linalg.svd(J)[2][-2:]  # the 2-D null space of J: the damped direction lies in it
    P = null.T @ null
    np.testing.assert_allclose(P @ extra @ P, extra, atol=1e-12)


def test_singular_damping_pulls_the_velocity_along_the_direction_toward_zero() -> None:
    rng = np.random.default_rng(5)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    J = U @ np.diag([2.0, 1.7, 1.5, 0.4, 0.3, 1e-6]) @ V[:, :6].T
    x = V[:, 5]  # along the singular direction
    H, grad = damp(J, x)
    assert grad @ x == pytest.approx(-(1e-12 + SINGULAR[0] + SINGULAR[1]), rel=1e-6)
