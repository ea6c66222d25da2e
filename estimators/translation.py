"""Clutched translation Kalman filter: world-frame position and velocity from gravity-free acceleration.

State ``[p, v]`` (6) in the world frame [m, m/s], on filterpy's :class:`~filterpy.kalman.KalmanFilter`. Double
integration drifts within seconds (BROAD: ≈ 2 cm after 2 s, 27 cm after 5 s from rest), so the filter is

* **clutched**: it integrates only while engaged and restarts from zero velocity at each engage; the position
  (the accumulated displacement of all strokes) is held while disengaged;
* **rest-anchored**: at rest the acceleration input is zero (a still hand does not accelerate) and a
  zero-velocity update pulls ``v`` to 0. Position is a *consider* state of that update (Schmidt–Kalman:
  gain zeroed on ``p``, covariance kept consistent by the Joseph form): a ZUPT never drags the reference back
  along the drift it has already produced, so the reference does not move while the hand rests;
* **leaky**: the velocity decays with time constant ``leak_time`` (a hand stroke always ends at rest).

``dt`` is always the measured time step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter


@dataclass(frozen=True)
class TranslationState:
    """Position (3,) [m], velocity (3,) [m/s] in the world frame, and their 6×6 covariance."""

    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray


class TranslationFilter:
    """Position/velocity Kalman filter with ZUPT, leak and clutch.

    Args:
        accel_noise: white-noise density of the gravity-free acceleration [m/s²/√Hz] (sensor noise plus
            tilt-error leakage of gravity).
        zupt_sigma: velocity σ of the zero-velocity update at rest [m/s].
        leak_time: velocity decay time constant [s] (``inf`` disables the leak). It bounds the velocity
            runaway of a constant acceleration error to ``error·leak_time``; shorter leaks also shrink true
            strokes (see ``taskctl bench estimate``).
        max_step: a longer time step [s] is a gap: the velocity is reset instead of integrated.
    """

    def __init__(
        self,
        accel_noise: float = 0.05,
        zupt_sigma: float = 1e-3,
        leak_time: float = 10.0,
        max_step: float = 0.1,
    ) -> None:
        self.accel_noise = accel_noise
        self.leak_time = leak_time
        self.max_step = max_step
        self.engaged = False
        self._kf = KalmanFilter(dim_x=6, dim_z=3)
        self._kf.x = np.zeros(6)
        self._kf.P = np.zeros((6, 6))
        self._H = np.hstack([np.zeros((3, 3)), np.eye(3)])
        self._R = np.eye(3) * zupt_sigma**2
        self._F = np.eye(6)
        self._B = np.zeros((6, 3))
        self._Q = np.zeros((6, 6))
        self._zupt_variance = zupt_sigma**2

    @property
    def state(self) -> TranslationState:
        x = self._kf.x
        return TranslationState(x[:3].copy(), x[3:].copy(), self._kf.P.copy())

    def clutch(self, engaged: bool) -> None:
        """Engage or release. Engaging restarts from zero velocity; the position is kept."""
        if engaged and not self.engaged:
            self.reset_velocity()
        self.engaged = engaged

    def reset_velocity(self) -> None:
        """Zero the velocity and its correlation with position (after a gap or at engage)."""
        self._kf.x[3:] = 0.0
        self._kf.P[3:, :] = 0.0
        self._kf.P[:, 3:] = 0.0
        self._kf.P[3:, 3:] = np.eye(3) * self._zupt_variance

    def reset(self) -> None:
        """Back to the origin at rest (position, velocity and covariance zero)."""
        self._kf.x = np.zeros(6)
        self._kf.P = np.zeros((6, 6))

    def update(self, dt: float, accel: np.ndarray, rest: bool) -> TranslationState:
        """Advance by the measured ``dt`` [s] with the world-frame gravity-free acceleration (3,) [m/s²].

        While disengaged nothing moves. A step longer than ``max_step`` is a gap: the velocity is reset.
        """
        if not self.engaged or dt <= 0.0:
            return self.state
        if dt > self.max_step:
            self.reset_velocity()
            return self.state
        self._predict(dt, np.zeros(3) if rest else np.asarray(accel, dtype=float))
        if rest:
            self._zero_velocity_update()
        return self.state

    def _zero_velocity_update(self) -> None:
        kf, H = self._kf, self._H
        P = kf.P
        S = P[3:, 3:] + self._R
        K = np.linalg.solve(S, H @ P).T  # (6, 3) = P Hᵀ S⁻¹ (S symmetric)
        K[:3] = 0.0  # Schmidt: position is considered, not corrected
        kf.x = kf.x - K @ kf.x[3:]
        A = np.eye(6) - K @ H
        kf.P = A @ P @ A.T + K @ self._R @ K.T

    def _predict(self, dt: float, accel: np.ndarray) -> None:
        leak = np.exp(-dt / self.leak_time)
        F, B = self._F, self._B
        for i in range(3):
            F[i, 3 + i] = dt
            F[3 + i, 3 + i] = leak
            B[i, i] = 0.5 * dt * dt
            B[3 + i, i] = dt
        q = self.accel_noise**2 * dt
        Q = self._Q
        for i in range(3):
            Q[i, i] = q * dt * dt / 3.0
            Q[i, 3 + i] = Q[3 + i, i] = q * dt / 2.0
            Q[3 + i, 3 + i] = q
        self._kf.predict(u=accel, B=B, F=F, Q=Q)
