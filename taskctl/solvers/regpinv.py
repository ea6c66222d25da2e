"""Bell-shaped regularized inverses: the singularity-robust building blocks of the closed-form solvers.

Both inverses damp small singular values smoothly with a bell ``p(σ) = amplitude·exp(−β σ²)`` (``amplitude``
at σ = 0, half of it at σ = √(ln 2 / β), negligible a few half-widths further out), so they are continuous in
their argument and never divide by a vanishing number. Because every direction receives its bell term, no
singular-value cut-off is needed at all — neither the 2020 code's absolute 1e−16 (sofar B11) nor a relative
one: directions in the exact null space of the matrix contribute nothing because the right-hand side has no
component along them.

- :class:`Regularization` gives the task-priority pseudo-inverse ``X^{#,A,Q}`` of Simetti & Casalino
  (J. Intell. Robot. Syst. 84, 2016, sec. 4.3), with the regularizer along the right directions ``V·P·Vᵀ``
  (the 2020 code had ``Vᵀ·P·V``, sofar B1).
- :func:`damped_pinv` is the damped SVD inverse ``V·diag(σ / (σ² + p(σ)²))·Uᵀ`` of a rectangular matrix.

The amplitude: the 2020 code used 1 (:data:`SOFAR_2020`), i.e. a damping λ² ≈ 1 added to the normal matrix's
singular values below ≈ 1e−3 — the squared singular values of Baxter's Jacobian over much of its stretched-arm
region (σ_J ≈ 0.02–0.04 from e1 = 0 to 0.3 rad). There the 2020 iCAT cannot move radially: retracting the
gripper 0.3 m from e1 = 0.3 rad it lags by 283 mm. :data:`DEFAULT` keeps the 2020 η and β with amplitude 1e−4
(λ = 0.01, the standard stack's HQP damping of the tracking level): 0.33 mm on the same path, and the same or
lower error on the half-circle and at the singularity (benchmark scenarios ``retract``, ``halfcircle``,
``singularity``, kinematic). It is worse where the target lies out of reach behind a joint limit
(``joint-limit``: 0.20 m instead of 0.13 m worst error), where the stronger damping keeps the arm calmer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True)
def bell(sigma: np.ndarray, beta: float, amplitude: float = 1.0) -> np.ndarray:
    """The bell regularization ``p(σ) = amplitude·exp(−β σ²)`` of singular values ``σ`` (elementwise)."""
    return amplitude * np.exp(-beta * np.square(sigma))


@dataclass(frozen=True)
class Regularization:
    """Constants of the iCAT regularized pseudo-inverse ``X^{#,A,Q}``.

    Attributes:
        eta: weight of the ``(I − Q)ᵀ(I − Q)`` term (keeps the result continuous when Q changes), ≥ 0.
        beta: bell constant [1/σ²], > 0; σ are singular values of the *normal* matrix (squares of X's).
        amplitude: the bell's height, the damping added at an exact singularity, > 0.
    """

    eta: float = 5.0
    beta: float = -math.log(0.5) / 1e-6
    amplitude: float = 1e-4

    def __post_init__(self) -> None:
        values = (self.eta, self.beta, self.amplitude)
        if not all(math.isfinite(v) for v in values) or self.eta < 0 or self.beta <= 0 or self.amplitude <= 0:
            raise ValueError(f"need finite eta >= 0, beta > 0 and amplitude > 0, got {self}")

    def inverse_psd(self, M: np.ndarray) -> np.ndarray:
        """``(M + V·P·Vᵀ)⁻¹`` for a symmetric positive semi-definite ``M = V·Σ·Vᵀ``, ``P = diag(p(σᵢ))``.

        One symmetric eigendecomposition (the SVD of a PSD matrix, LAPACK ``dsyevd``); ``σᵢ + p(σᵢ)`` is
        bounded away from 0, so the result is always finite.

        Raises:
            numpy.linalg.LinAlgError: when ``M`` is not finite or the eigendecomposition does not converge.
        """
        return inverse_psd(as_floats(M), self.beta, self.amplitude)

    def pinv(self, X: np.ndarray, activation: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
        """``X^{#,A,Q}`` (n×m) of an m×n matrix ``X``; ``A = diag(activation)``, ``Q = None`` for I:

        ``(Xᵀ·A·X + η·(I − Q)ᵀ(I − Q) + V·P·Vᵀ)⁻¹ · Xᵀ·A·A``, ``V·Σ·Vᵀ`` the decomposition of the bracketed
        sum without the regularizer.
        """
        X, activation = as_floats(X), as_floats(activation)
        if Q is None:
            return pinv_identity(X, activation, self.beta, self.amplitude)
        return pinv_pair(X, activation, as_floats(Q), self.eta, self.beta, self.amplitude)[0]

    def pinv_pair(
        self, X: np.ndarray, activation: np.ndarray, Q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(X^{#,A,Q}, X^{#,A,I})`` sharing one normal matrix: the two inverses of an iCAT level."""
        X, activation, Q = as_floats(X), as_floats(activation), as_floats(Q)
        return pinv_pair(X, activation, Q, self.eta, self.beta, self.amplitude)


#: The 2020 constants (``utilities.h``): η = 5, β = −ln 0.5 / 1e−6 (p = ½·amplitude at σ = 1e−3), amplitude 1.
SOFAR_2020 = Regularization(amplitude=1.0)
#: The default: the 2020 η and β with amplitude 1e−4 (module docstring).
DEFAULT = Regularization()


@njit(cache=True)
def inverse_psd(M: np.ndarray, beta: float, amplitude: float) -> np.ndarray:
    """:meth:`Regularization.inverse_psd` of a C-contiguous ``M`` with the bell constants ``beta`` and
    ``amplitude`` (compiled: the iCAT levels call it at every tick)."""
    eigenvalues, V = np.linalg.eigh(M)
    sigma = np.maximum(eigenvalues, 0.0)
    return (V / (sigma + bell(sigma, beta, amplitude))) @ V.T


@njit(cache=True)
def pinv_identity(X: np.ndarray, activation: np.ndarray, beta: float, amplitude: float) -> np.ndarray:
    """``X^{#,A,I}`` (see :meth:`Regularization.pinv`) of C-contiguous arrays (compiled)."""
    M, rhs = _normal_equations(X, activation)
    return inverse_psd(M, beta, amplitude) @ rhs


@njit(cache=True)
def pinv_pair(
    X: np.ndarray, activation: np.ndarray, Q: np.ndarray, eta: float, beta: float, amplitude: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(X^{#,A,Q}, X^{#,A,I})`` (see :meth:`Regularization.pinv_pair`) of C-contiguous arrays (compiled)."""
    M, rhs = _normal_equations(X, activation)
    IQ = np.eye(Q.shape[0]) - Q
    return inverse_psd(M + eta * (IQ.T @ IQ), beta, amplitude) @ rhs, inverse_psd(M, beta, amplitude) @ rhs


@njit(cache=True)
def _normal_equations(X: np.ndarray, activation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Xᵀ·A·X, Xᵀ·A·A)`` with ``A = diag(activation)``."""
    XtA = X.T * activation
    return XtA @ X, XtA * activation


def as_floats(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float array (what the compiled functions take)."""
    return np.ascontiguousarray(a, dtype=float)


@njit(cache=True)
def damped_pinv(J: np.ndarray, beta: float) -> np.ndarray:
    """Damped SVD inverse ``V·diag(σ / (σ² + p(σ)²))·Uᵀ`` (n×m) of an m×n matrix, ``p(σ) = exp(−β σ²)``.

    Here σ are the singular values of ``J`` itself (not of a normal matrix): the damping ``p(σ)²`` is 1 at a
    singularity and vanishes for well-conditioned directions, where the result equals the pseudo-inverse.
    (Compiled; J a float array.)
    """
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    p = bell(sigma, beta)
    return (Vt.T * (sigma / (np.square(sigma) + np.square(p)))) @ U.T
