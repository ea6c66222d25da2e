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
    assert kernels.begin(floats, ints, np.array([-1.0, 0.5, -2.0]), np.array([1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(kernels.views(floats, ints)[0], [0.0, 0.5, -1.0])  # nearest to 0
    assert not kernels.begin(floats, ints, np.array([0.0, np.nan, 0.0]), np.ones(n))
    assert not kernels.begin(floats, ints, np.array([0.0, 2.0, 0.0]), np.ones(n))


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
