"""Bell-shaped regularized inverses: the singularity-robust building blocks of the closed-form solvers.

Both inverses damp small singular values smoothly with the bell ``p(σ) = exp(−β σ²)`` (1 at σ = 0, ½ at
σ = √(ln 2 / β), negligible a few half-widths further out), so they are continuous in their argument and never
divide by a vanishing number. Because every direction receives its bell term, no singular-value cut-off is
needed at all — neither the 2020 code's absolute 1e−16 (sofar B11) nor a relative one: directions in the exact
null space of the matrix contribute nothing because the right-hand side has no component along them.

- :func:`regularized_pinv` is the task-priority pseudo-inverse ``X^{#,A,Q}`` of Simetti & Casalino (J. Intell.
  Robot. Syst. 84, 2016, sec. 4.3), with the regularizer along the right directions ``V·P·Vᵀ`` (the 2020 code
  had ``Vᵀ·P·V``, sofar B1).
- :func:`damped_pinv` is the damped SVD inverse ``V·diag(σ / (σ² + p(σ)²))·Uᵀ`` of a rectangular matrix.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

#: β of the 2020 iCAT code (``bellConstantGX``): p = ½ at σ = 1e−3, σ a singular value of the *normal* matrix.
BETA_ICAT = -math.log(0.5) / 1e-6
#: η of the 2020 iCAT code: weight of ``(I − Q)ᵀ(I − Q)`` in ``X^{#,A,Q}``.
ETA_ICAT = 5.0


def bell(sigma: np.ndarray, beta: float) -> np.ndarray:
    """The bell regularization ``p(σ) = exp(−β σ²)`` of singular values ``σ`` (elementwise)."""
    return np.exp(-beta * np.square(sigma))


def inverse_regularized_psd(M: np.ndarray, beta: float) -> np.ndarray:
    """``(M + V·P·Vᵀ)⁻¹`` for a symmetric positive semi-definite ``M = V·Σ·Vᵀ``, ``P = diag(p(σᵢ))``.

    One symmetric eigendecomposition (the SVD of a PSD matrix, LAPACK ``dsyevd``); ``σᵢ + p(σᵢ)`` is bounded
    away from 0 for any β > 0, so the result is always finite.

    Raises:
        numpy.linalg.LinAlgError: when the eigendecomposition does not converge.
    """
    eigenvalues, V, info = lapack.dsyevd(M)
    if info != 0:
        raise np.linalg.LinAlgError(f"symmetric eigendecomposition failed (dsyevd info = {info})")
    sigma = np.maximum(eigenvalues, 0.0)
    return (V / (sigma + bell(sigma, beta))) @ V.T


def _normal_equations(X: np.ndarray, activation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Xᵀ·A·X, Xᵀ·A·A)`` with ``A = diag(activation)``."""
    XtA = X.T * activation
    return XtA @ X, XtA * activation


def _complement_gram(Q: np.ndarray, eta: float) -> np.ndarray:
    """``η·(I − Q)ᵀ(I − Q)``."""
    IQ = np.eye(Q.shape[0]) - Q
    return eta * (IQ.T @ IQ)


def regularized_pinv(
    X: np.ndarray,
    activation: np.ndarray,
    Q: np.ndarray | None = None,
    *,
    eta: float = ETA_ICAT,
    beta: float = BETA_ICAT,
) -> np.ndarray:
    """The task-priority regularized pseudo-inverse ``X^{#,A,Q}`` (n×m) of an m×n matrix ``X``.

    ``X^{#,A,Q} = (Xᵀ·A·X + η·(I − Q)ᵀ(I − Q) + V·P·Vᵀ)⁻¹ · Xᵀ·A·A`` with ``A = diag(activation)`` and
    ``V·Σ·Vᵀ`` the decomposition of the bracketed sum without the regularizer. ``Q = None`` means ``Q = I``
    (the η term vanishes).

    Args:
        X: m×n matrix (a task Jacobian projected on the null space of higher levels).
        activation: m activation values in [0, 1].
        Q: n×n projector of the higher levels, or None for the identity.
        eta: weight of the ``(I − Q)ᵀ(I − Q)`` term.
        beta: bell constant of the regularization (> 0), in units of the normal matrix's singular values⁻².
    """
    M, rhs = _normal_equations(X, activation)
    if Q is not None:
        M = M + _complement_gram(Q, eta)
    return inverse_regularized_psd(M, beta) @ rhs


def regularized_pinv_pair(
    X: np.ndarray, activation: np.ndarray, Q: np.ndarray, *, eta: float = ETA_ICAT, beta: float = BETA_ICAT
) -> tuple[np.ndarray, np.ndarray]:
    """``(X^{#,A,Q}, X^{#,A,I})`` sharing one normal matrix: the two inverses of an iCAT level."""
    M, rhs = _normal_equations(X, activation)
    return inverse_regularized_psd(M + _complement_gram(Q, eta), beta) @ rhs, inverse_regularized_psd(
        M, beta
    ) @ rhs


def damped_pinv(J: np.ndarray, beta: float) -> np.ndarray:
    """Damped SVD inverse ``V·diag(σ / (σ² + p(σ)²))·Uᵀ`` of an m×n matrix (n×m result), p the bell above.

    Here σ are the singular values of ``J`` itself (not of a normal matrix): the damping ``p(σ)²`` is 1 at a
    singularity and vanishes for well-conditioned directions, where the result equals the pseudo-inverse.
    """
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    p = bell(sigma, beta)
    return (Vt.T * (sigma / (np.square(sigma) + np.square(p)))) @ U.T
