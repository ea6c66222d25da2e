"""Bell-regularized inverses against closed forms and the Moore–Penrose pseudo-inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from taskctl.solvers.regpinv import DEFAULT, SOFAR_2020, Regularization, bell, damped_pinv

BETA_ICAT = SOFAR_2020.beta

RNG = np.random.default_rng(7)


def test_bell_matches_the_2020_constants() -> None:
    # p = 0.5^((s/1e-3)^2): 1 at 0, 1/2 at 1e-3, 0.5^9 at 3e-3, underflow beyond ≈ 0.033 (sofar §3.9).
    values = bell(np.array([0.0, 1e-3, 3e-3, 0.04]), BETA_ICAT)
    np.testing.assert_allclose(values[:3], [1.0, 0.5, 0.5**9], rtol=1e-12)
    assert values[3] == 0.0


def test_well_conditioned_matrix_gives_the_pseudo_inverse() -> None:
    # Singular values ≥ 0.5 put the normal matrix's bell terms far below double precision.
    U, _ = np.linalg.qr(RNG.normal(size=(6, 6)))
    V, _ = np.linalg.qr(RNG.normal(size=(7, 7)))
    X = U @ np.diag([2.0, 1.5, 1.2, 0.9, 0.7, 0.5]) @ V[:6]
    np.testing.assert_allclose(SOFAR_2020.pinv(X, np.ones(6)), np.linalg.pinv(X), atol=1e-12)
    np.testing.assert_allclose(damped_pinv(X, 1e4), np.linalg.pinv(X), atol=1e-12)


def test_inactive_rows_are_ignored() -> None:
    X = RNG.normal(size=(4, 7))
    activation = np.array([1.0, 0.0, 1.0, 0.0])
    expected = np.zeros((7, 4))
    expected[:, [0, 2]] = np.linalg.pinv(X[[0, 2]])
    np.testing.assert_allclose(SOFAR_2020.pinv(X, activation), expected, atol=1e-12)


def test_joint_limit_activation_values() -> None:
    # X = I, A = diag(a), Q = I: X# = diag(a² / (a + p(a))) (sofar §3.10); p(0.77188) underflows to 0.
    a = np.array([0.77188, 0.000987, 0.000484, 0.0])
    expected = a**2 / (a + bell(a, BETA_ICAT))
    np.testing.assert_allclose(np.diag(SOFAR_2020.pinv(np.eye(4), a)), expected, rtol=1e-12)
    assert expected[0] == pytest.approx(0.77188, rel=1e-12)
    assert expected[1] < 0.01 * a[1]  # a tiny activation fades out (unregularized: a²/a = a)


def test_eta_term_against_its_closed_form() -> None:
    X = RNG.normal(size=(3, 5))
    activation = np.array([1.0, 0.6, 0.2])
    Q = np.diag([1.0, 1.0, 0.5, 0.0, 0.0])
    A = np.diag(activation)
    M = X.T @ A @ X + 5.0 * (np.eye(5) - Q).T @ (np.eye(5) - Q)
    eigenvalues, V = np.linalg.eigh(M)
    regularizer = V @ np.diag(bell(np.maximum(eigenvalues, 0), BETA_ICAT)) @ V.T
    expected = np.linalg.inv(M + regularizer) @ X.T @ A @ A
    np.testing.assert_allclose(SOFAR_2020.pinv(X, activation, Q), expected, atol=1e-10)


def test_regularizer_acts_along_the_right_singular_directions() -> None:
    # B1: the regularizer must be V·P·Vᵀ. For M = V·diag(σ)·Vᵀ the inverse is V·diag(1/(σ + p(σ)))·Vᵀ.
    V, _ = np.linalg.qr(RNG.normal(size=(4, 4)))
    sigma = np.array([2.0, 0.3, 1e-3, 0.0])
    M = V @ np.diag(sigma) @ V.T
    expected = V @ np.diag(1 / (sigma + bell(sigma, BETA_ICAT))) @ V.T
    np.testing.assert_allclose(SOFAR_2020.inverse_psd(M), expected, atol=1e-9)


def test_damped_pinv_fades_singular_directions() -> None:
    beta = -math.log(0.5) / 1e-5
    J = np.diag([1.0, 1e-3, 0.0])
    p = bell(1e-3, beta)
    np.testing.assert_allclose(np.diag(damped_pinv(J, beta)), [1.0, 1e-3 / (1e-6 + p**2), 0.0], rtol=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    X=arrays(np.float64, (6, 7), elements=st.floats(-2, 2)),
    activation=arrays(np.float64, 6, elements=st.floats(0, 1)),
    rank=st.integers(0, 6),
)
def test_always_finite_and_bounded(X: np.ndarray, activation: np.ndarray, rank: int) -> None:
    X = X.copy()
    X[rank:] = X[:1] * 0.5 if rank else 0.0  # rank-deficient rows (duplicates or zeros)
    Q = np.diag([1.0] * 4 + [0.0] * 3)
    rhs_norm = np.linalg.norm(X.T * activation**2, 2)
    # 1/(σ + p(σ)) is at most 1/0.0036 with the 2020 constants and 1/amplitude = 1e4 with the default ones,
    # so the inverse cannot blow up near a singularity.
    for regularization, floor in ((SOFAR_2020, 0.0036), (DEFAULT, DEFAULT.amplitude)):
        result = regularization.pinv(X, activation, Q)
        assert np.all(np.isfinite(result))
        assert np.linalg.norm(result, 2) <= rhs_norm / floor * (1 + 1e-9) + 1e-12
    assert np.all(np.isfinite(damped_pinv(X, 1e4)))


def test_pair_equals_the_two_single_inverses() -> None:
    X = RNG.normal(size=(6, 7))
    activation = RNG.uniform(0, 1, size=6)
    Q = np.eye(7) - np.outer(np.ones(7), np.ones(7)) / 7
    with_q, plain = SOFAR_2020.pinv_pair(X, activation, Q)
    np.testing.assert_allclose(with_q, SOFAR_2020.pinv(X, activation, Q), atol=1e-14)
    np.testing.assert_allclose(plain, SOFAR_2020.pinv(X, activation), atol=1e-14)


def test_amplitude_scales_the_bell_and_constants_are_checked() -> None:
    sigma = np.array([0.0, 1e-3, 0.5])
    weak = Regularization(amplitude=1e-4)
    np.testing.assert_allclose(
        np.diag(weak.inverse_psd(np.diag(sigma))), 1 / (sigma + 1e-4 * bell(sigma, weak.beta)), rtol=1e-12
    )
    assert (DEFAULT.eta, DEFAULT.beta) == (SOFAR_2020.eta, SOFAR_2020.beta) and SOFAR_2020.amplitude == 1.0
    for bad in ({"beta": 0.0}, {"amplitude": 0.0}, {"eta": -1.0}, {"beta": float("nan")}):
        with pytest.raises(ValueError, match="need finite"):
            Regularization(**bad)
