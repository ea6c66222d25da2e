"""Clutched translation Kalman filter: world-frame position and velocity from gravity-free acceleration.

Per world axis the state is ``[p, v, b]``: position [m], velocity [m/s] and the bias of the gravity-free
acceleration input [m/s²] (tilt error of the orientation filter leaking gravity, accelerometer bias, an error
in the gravity magnitude). The axes share one model and one set of measurements, so they share one 3×3
covariance: the filter is three identical Kalman filters run as one (state ``(3, 3)``: rows p, v, b; columns
x, y, z). Double integration drifts within seconds (BROAD: ≈ 2 cm after 2 s, 27 cm after 5 s from rest), so
the filter is

* **exact in motion**: the input is held first-order between samples (the trapezoid rule on the
  acceleration), so between rests the filter integrates exactly as plain double integration does;
* **bias-estimating** (optional, ``bias_walk``): at rest the hand does not accelerate, so the input *is* the
  bias: every rest sample, engaged or not, is a measurement of ``b``, and the motion that follows integrates
  ``a − b``. Off by default: an orientation filter that corrects its inclination from the accelerometer
  (VQF) already leaves ≈ 0 horizontal acceleration at rest, and a bias seen at rest is not the error of the
  motion that follows (the device turns), so on BROAD it costs accuracy (``taskctl bench estimate``);
* **rest-anchored**: at rest nothing is integrated and a zero-velocity update pulls ``v`` to 0. Position is
  a *consider* state of the rest updates (Schmidt–Kalman: gain zeroed on ``p``, covariance kept consistent by
  the Joseph form): an update never drags the reference back along the drift it has already produced, so the
  reference does not move while the hand rests;
* **clutched**: it integrates only while engaged and re-anchors at each engage (velocity 0, bias kept); the
  position (the accumulated displacement of all strokes) is held while disengaged;
* **bounded**: the speed never exceeds ``max_speed`` (a phone in a hand), so a bad stretch of input cannot
  run the reference away; an optional velocity leak (``leak_time``, off by default: on BROAD it shrinks true
  strokes more than it removes drift, see ``taskctl bench estimate``).

``dt`` is always the measured time step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TranslationState:
    """Position (3,) [m], velocity (3,) [m/s] and acceleration bias (3,) [m/s²] in the world frame, and the
    3×3 covariance of ``[p, v, b]`` shared by the three axes."""

    position: np.ndarray
    velocity: np.ndarray
    bias: np.ndarray
    covariance: np.ndarray


class TranslationFilter:
    """Position/velocity/bias Kalman filter with rest updates, clutch and a speed bound.

    Args:
        accel_noise: white-noise density of the gravity-free acceleration [m/s²/√Hz] (sensor noise plus
            tilt-error leakage of gravity) driving ``p, v`` in motion.
        zupt_sigma: velocity σ of the zero-velocity update at rest [m/s].
        accel_sigma: σ of one rest sample as a measurement of the bias [m/s²] (accelerometer noise at rest).
        bias_walk: random-walk density of the bias [m/s²/√s] (how fast tilt error and sensor bias change);
            0 (the default) disables bias estimation.
        bias_sigma: prior σ of the bias [m/s²], before any rest was seen (used when ``bias_walk > 0``).
        max_speed: bound of the speed [m/s] (``inf`` disables it).
        leak_time: velocity decay time constant [s] (``inf``, the default, disables the leak).
        max_step: a longer time step [s] is a gap: the velocity is reset instead of integrated.
    """

    def __init__(
        self,
        accel_noise: float = 0.05,
        zupt_sigma: float = 1e-3,
        accel_sigma: float = 0.05,
        bias_walk: float = 0.0,
        bias_sigma: float = 0.1,
        max_speed: float = 3.0,
        leak_time: float = np.inf,
        max_step: float = 0.1,
    ) -> None:
        if not all(
            np.isfinite(x) and x > 0 for x in (accel_noise, zupt_sigma, accel_sigma, bias_sigma, max_step)
        ) or not (np.isfinite(bias_walk) and bias_walk >= 0):
            raise ValueError("noise densities, sigmas and max_step must be finite and positive")
        if not (max_speed > 0 and leak_time > 0):
            raise ValueError(f"max_speed and leak_time must be positive, got {max_speed}, {leak_time}")
        self.accel_noise = accel_noise
        self.accel_sigma = accel_sigma
        self.bias_walk = bias_walk
        self.bias_sigma = bias_sigma
        self.max_speed = max_speed
        self.leak_time = leak_time
        self.max_step = max_step
        self.engaged = False
        self._zupt_variance = zupt_sigma**2
        self._x = np.zeros((3, 3))  # rows p, v, b; columns x, y, z
        self._P = np.zeros((3, 3))
        self._F = np.eye(3)
        self._Q = np.zeros((3, 3))
        self._eye = np.eye(3)
        self._R = np.diag([self._zupt_variance, accel_sigma**2])
        self._z = np.zeros((2, 3))
        self._accel_prev: np.ndarray | None = None  # the previous moving sample's input, for the trapezoid
        self.reset()

    @property
    def state(self) -> TranslationState:
        x = self._x
        return TranslationState(x[0].copy(), x[1].copy(), x[2].copy(), self._P.copy())

    def clutch(self, engaged: bool) -> None:
        """Engage or release. Engaging restarts from zero velocity; position and bias are kept."""
        if engaged and not self.engaged:
            self.reset_velocity()
        self.engaged = engaged

    def reset_velocity(self) -> None:
        """Zero the velocity and its correlations (after a gap or at engage)."""
        self._accel_prev = None
        self._x[1] = 0.0
        self._P[1, :] = 0.0
        self._P[:, 1] = 0.0
        self._P[1, 1] = self._zupt_variance

    def reset(self) -> None:
        """Back to the origin at rest with the prior bias (position, velocity and bias zero)."""
        self._accel_prev = None
        self._x[:] = 0.0
        self._P[:] = 0.0
        self._P[1, 1] = self._zupt_variance
        self._P[2, 2] = self.bias_sigma**2 if self.bias_walk > 0 else 0.0

    def update(self, dt: float, accel: np.ndarray, rest: bool) -> TranslationState:
        """Advance by the measured ``dt`` [s] with the world-frame gravity-free acceleration (3,) [m/s²].

        Integration runs from one moving sample to the next (the first moving sample after a rest, an
        engage or a gap only starts it). At rest the sample updates the bias, engaged or not. While
        disengaged nothing moves. A step longer than ``max_step`` is a gap: the velocity is reset.
        """
        if dt <= 0.0:
            return self.state
        if dt > self.max_step:
            self.reset_velocity()
            return self.state
        accel = np.asarray(accel, dtype=float)
        if rest:
            self._accel_prev = None
            self._predict(dt, None)
            self._rest_update(accel)
        elif self.engaged:
            previous, self._accel_prev = self._accel_prev, accel
            if previous is not None:
                self._predict(dt, 0.5 * (previous + accel))
                self._bound_speed()
        else:
            self._P[2, 2] += self.bias_walk**2 * dt
        return self.state

    def _predict(self, dt: float, accel: np.ndarray | None) -> None:
        """Propagate ``[p, v, b]`` over ``dt``; ``accel`` None at rest (the hand does not accelerate)."""
        x, F, Q = self._x, self._F, self._Q
        leak = np.exp(-dt / self.leak_time)
        if accel is None:
            x[1] *= leak
            F[0, 1], F[1, 1], F[0, 2], F[1, 2] = dt, leak, 0.0, 0.0
        else:
            a = accel - x[2]
            x[0] += dt * x[1] + 0.5 * dt * dt * a
            x[1] = leak * x[1] + dt * a
            F[0, 1], F[1, 1], F[0, 2], F[1, 2] = dt, leak, -0.5 * dt * dt, -dt
        q = self.accel_noise**2 * dt
        Q[0, 0] = q * dt * dt / 3.0
        Q[0, 1] = Q[1, 0] = q * dt / 2.0
        Q[1, 1] = q
        Q[2, 2] = self.bias_walk**2 * dt
        self._P = F @ self._P @ F.T + Q

    def _rest_update(self, accel: np.ndarray) -> None:
        """Zero-velocity update and bias measurement ``accel = b``, position considered (Schmidt)."""
        P = self._P
        z = self._z
        z[1] = accel
        innovation = z - self._x[1:]  # (2, 3): [0 − v; accel − b]
        S = P[1:, 1:] + self._R
        K = np.linalg.solve(S, P[1:, :]).T  # (3, 2) = P Hᵀ S⁻¹, H selects v and b
        K[0] = 0.0  # Schmidt: position is considered, not corrected
        self._x += K @ innovation
        A = self._eye.copy()
        A[:, 1:] -= K
        self._P = A @ P @ A.T + K @ self._R @ K.T

    def _bound_speed(self) -> None:
        v = self._x[1]
        speed = float(np.sqrt(v @ v))
        if speed > self.max_speed:
            v *= self.max_speed / speed
