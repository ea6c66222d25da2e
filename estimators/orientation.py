"""Orientation filters behind one interface, chosen by name with :func:`make_orientation_filter`.

* ``vqf``: VQF (Laidig & Seel 2023), 6D or 9D (with magnetometer); the default.
* ``mekf``: our multiplicative (error-state) Kalman filter with gyro-bias states on filterpy's KalmanFilter.
* ``phone``: the device's own quaternion, re-based to zero initial heading.
* ``gyro``: plain gyro integration from the initial tilt (the accuracy floor of the benchmark).

Every filter takes calibrated, validated samples and the measured time step, and returns an
:class:`OrientationEstimate`: orientation sensor→world ``(w, x, y, z)`` with world z up (ENU for VQF 9D),
gyro bias [rad/s], a rest flag and a 3×3 orientation-error covariance [rad²] in the world frame.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from vqf import VQF

from estimators.gravity import RestDetector
from estimators.rotations import (
    quat_about_z,
    quat_from_gravity,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_matrix,
    quat_yaw,
)
from estimators.samples import ImuSample

MAX_STEP = 0.1  # s; a longer gap is integrated as this long (the gyro says nothing about the gap)


@dataclass(frozen=True)
class OrientationEstimate:
    """One filter output.

    Attributes:
        quat: (4,) sensor→world ``(w, x, y, z)``.
        gyro_bias: (3,) estimated gyro bias [rad/s], sensor frame.
        rest: whether the filter considers the sensor still.
        covariance: (3, 3) covariance of the orientation error as a world-frame rotation vector [rad²].
    """

    quat: np.ndarray
    gyro_bias: np.ndarray
    rest: bool
    covariance: np.ndarray


class OrientationFilter(ABC):
    """The common interface. ``update(sample, dt)`` with the measured time step ``dt`` [s] since the previous
    accepted sample (0 for the first one)."""

    name: str = ""
    requires_quat: bool = False  # True when samples must carry the device's quaternion

    @abstractmethod
    def update(self, sample: ImuSample, dt: float) -> OrientationEstimate: ...


def _step(dt: float) -> float:
    return min(max(dt, 0.0), MAX_STEP)


class VqfFilter(OrientationFilter):
    """VQF, 6D (gyro + accel) or 9D (+ magnetometer, when ``magnetometer`` is set and samples carry one).

    VQF runs at a fixed ``sample_period``; to honour measured time steps the gyro reading is scaled by
    ``dt / sample_period`` so that each update integrates the true angle ``ω·dt`` (VQF's bias estimate is then
    exact for steady streams and approximate under heavy jitter).

    The covariance is nominal (VQF does not expose one): inclination σ = 1° (its BROAD accuracy with margin);
    heading σ = 3° in 9D, and in 6D the bias uncertainty integrated since start (heading is unobservable).
    """

    name = "vqf"

    def __init__(self, sample_period: float, magnetometer: bool = False, **params: float | bool) -> None:
        self.sample_period = sample_period
        self.magnetometer = magnetometer
        self._vqf = VQF(sample_period, sample_period, sample_period, **params)
        self._elapsed = 0.0

    def update(self, sample: ImuSample, dt: float) -> OrientationEstimate:
        step = _step(dt)
        self._elapsed += step
        scale = step / self.sample_period if dt > 0 else 1.0
        gyro = np.ascontiguousarray(sample.gyro, dtype=float) * scale
        accel = np.ascontiguousarray(sample.accel, dtype=float)
        use_mag = self.magnetometer and sample.mag is not None
        if use_mag:
            self._vqf.update(gyro, accel, np.ascontiguousarray(sample.mag, dtype=float))
        else:
            self._vqf.update(gyro, accel)
        quat = self._vqf.getQuat9D() if use_mag else self._vqf.getQuat6D()
        bias, bias_sigma = self._vqf.getBiasEstimate()
        heading_sigma = (
            np.radians(3.0) if use_mag else min(np.pi, np.radians(1.0) + bias_sigma * self._elapsed)
        )
        covariance = np.diag([np.radians(1.0) ** 2, np.radians(1.0) ** 2, heading_sigma**2])
        return OrientationEstimate(quat_normalize(quat), bias, bool(self._vqf.getRestDetected()), covariance)


@dataclass(frozen=True)
class MekfNoise:
    """Noise model of the MEKF (physical units; one set for every recording, no per-trial tuning).

    Attributes:
        gyro: angle random walk density [rad/s/√Hz] (consumer MEMS ≈ 1e-4…5e-4; phones at the high end).
        bias_walk: gyro bias random walk [rad/s²/√Hz] (bias instability of a few °/h…°/min).
        accel: accelerometer white noise density [m/s²/√Hz] driving the velocity state.
        accel_direction: σ [m/s²] of the direct gravity-direction update ``f ≈ R̂ᵀ·g·e_z`` (sensor noise plus
            the hand's linear acceleration, which this update treats as noise).
        hand_speed: σ [m/s] of the hand's velocity for the bounded-velocity pseudo-measurement ``v ≈ 0``
            (a hand-held device never travels far at constant speed).
        rest_gyro: gyro σ used for the zero-rate bias update at rest [rad/s].
        rest_speed: velocity σ of the zero-velocity update at rest [m/s].
        initial_tilt, initial_bias: initial σ of tilt [rad] and gyro bias [rad/s].
        initial_heading: initial σ of heading [rad]: small, because the 6D heading is *defined* by the start
            (zero); a large unobservable variance would leak into the bias through the linearisation.
    """

    gyro: float = 5e-4
    bias_walk: float = 2e-5
    accel: float = 0.01
    accel_direction: float = 3.0
    hand_speed: float = 1.0
    rest_gyro: float = 0.01
    rest_speed: float = 0.01
    initial_tilt: float = np.radians(5.0)
    initial_heading: float = np.radians(0.1)
    initial_bias: float = np.radians(0.5)


class MekfFilter(OrientationFilter):
    """Multiplicative extended Kalman filter with gyro-bias and world-velocity states.

    Nominal state: quaternion ``q̂``, bias ``b̂``, world velocity ``v̂``. Error state ``[δθ, δb, δv]`` (9) with
    ``q = q̂ ⊗ exp(δθ)`` (body-frame error), propagated and updated with filterpy's
    :class:`~filterpy.kalman.KalmanFilter` and reset to zero after each injection.

    * Predict: ``q̂ ← q̂ ⊗ exp((ω − b̂)·dt)``, ``v̂ ← v̂ + (R̂·f − g·e_z)·dt``;
      ``F = [[I − [ω̂×]dt, −I·dt, 0], [0, I, 0], [−R̂[f×]dt, 0, I]]``.
    * Gravity-direction update ``f ≈ R̂ᵀ·g·e_z`` (``H = [[ĥ×], 0, 0]``) and the bounded-velocity
      pseudo-measurement ``v ≈ 0`` (σ = hand speed) at every sample: a tilt error leaves ``g·δθ`` in the world
      acceleration, which the velocity integrates and exposes, while the hand's own accelerations average out
      (the inertial-frame averaging idea behind VQF, as a Kalman measurement).
    * At rest: ``ω ≈ b`` (``H = [0, I, 0]``) and ``v = 0``.

    6D only (gyro + accel): heading is not observed and its covariance grows.
    """

    name = "mekf"

    def __init__(
        self, noise: MekfNoise | None = None, gravity: float = 9.80665, rest: RestDetector | None = None
    ) -> None:
        self.noise = n = noise or MekfNoise()
        self.gravity = gravity
        self.rest = rest or RestDetector()
        self.quat: np.ndarray | None = None
        self.bias = np.zeros(3)
        self.velocity = np.zeros(3)
        self._kf = KalmanFilter(dim_x=9, dim_z=3)
        self._kf.x = np.zeros(9)  # 1-D state: filterpy then keeps z and y 1-D too
        self._kf.P = np.diag(
            [n.initial_tilt**2] * 2 + [n.initial_heading**2] + [n.initial_bias**2] * 3 + [n.rest_speed**2] * 3
        )
        self._F = np.eye(9)
        self._H_accel = np.zeros((3, 9))
        self._H_bias = np.zeros((3, 9))
        self._H_bias[:, 3:6] = np.eye(3)
        self._H_velocity = np.zeros((3, 9))
        self._H_velocity[:, 6:] = np.eye(3)
        self._R_direction = np.eye(3) * n.accel_direction**2
        self._R_hand = np.eye(3) * n.hand_speed**2
        self._R_rest_gyro = np.eye(3) * n.rest_gyro**2
        self._R_rest_speed = np.eye(3) * n.rest_speed**2

    def update(self, sample: ImuSample, dt: float) -> OrientationEstimate:
        gyro = np.asarray(sample.gyro, dtype=float)
        accel = np.asarray(sample.accel, dtype=float)
        if self.quat is None:
            self.quat = quat_from_gravity(accel)
        else:
            self._predict(gyro, accel, _step(dt))
        expected = quat_to_matrix(self.quat)[2] * self.gravity  # R̂ᵀ·g·e_z: the third row of R̂
        self._H_accel[:, :3] = _skew(expected)
        self._correct(accel - expected, self._H_accel, self._R_direction)
        at_rest = self.rest.update(sample.t, gyro, accel, self.gravity)
        if at_rest:
            self._correct(gyro - self.bias, self._H_bias, self._R_rest_gyro)
        self._correct(-self.velocity, self._H_velocity, self._R_rest_speed if at_rest else self._R_hand)
        R = quat_to_matrix(self.quat)
        covariance = R @ self._kf.P[:3, :3] @ R.T
        return OrientationEstimate(self.quat.copy(), self.bias.copy(), at_rest, covariance)

    def _predict(self, gyro: np.ndarray, accel: np.ndarray, dt: float) -> None:
        R = quat_to_matrix(self.quat)
        world = R @ accel
        world[2] -= self.gravity
        self.velocity = self.velocity + world * dt
        rate = gyro - self.bias
        self.quat = quat_normalize(quat_multiply(self.quat, quat_from_rotvec(rate * dt)))
        F = self._F
        F[:3, :3] = np.eye(3) - _skew(rate) * dt
        F[:3, 3:6] = -np.eye(3) * dt
        F[6:, :3] = -R @ _skew(accel) * dt
        n = self.noise
        Q = np.diag([n.gyro**2 * dt] * 3 + [n.bias_walk**2 * dt] * 3 + [n.accel**2 * dt] * 3)
        self._kf.predict(F=F, Q=Q)

    def _correct(self, residual: np.ndarray, H: np.ndarray, R: np.ndarray) -> None:
        kf = self._kf
        kf.x = np.zeros(9)
        kf.update(residual, R=R, H=H)
        delta = kf.x
        self.quat = quat_normalize(quat_multiply(self.quat, quat_from_rotvec(delta[:3])))
        self.bias = self.bias + delta[3:6]
        self.velocity = self.velocity + delta[6:]
        kf.x = np.zeros(9)


class PhoneFilter(OrientationFilter):
    """The device's own orientation (``sample.quat``), re-based by a rotation about world z so that the
    heading starts at zero (the device's north is arbitrary for teleop). Gyro bias: the running mean of the
    gyro while at rest. Covariance nominal: 2° tilt, 5° heading (typical phone fusion accuracy)."""

    name = "phone"
    requires_quat = True
    COVARIANCE = np.diag(np.radians([2.0, 2.0, 5.0]) ** 2)

    def __init__(self, rest: RestDetector | None = None, gravity: float = 9.80665) -> None:
        self.rest = rest or RestDetector()
        self.gravity = gravity
        self._rebase: np.ndarray | None = None
        self._bias_sum = np.zeros(3)
        self._bias_count = 0

    def update(self, sample: ImuSample, dt: float) -> OrientationEstimate:
        if sample.quat is None:
            raise ValueError("the phone filter needs samples with the device's quaternion")
        device = quat_normalize(sample.quat)
        if self._rebase is None:
            self._rebase = quat_about_z(-quat_yaw(device))
        gyro = np.asarray(sample.gyro, dtype=float)
        at_rest = self.rest.update(sample.t, gyro, np.asarray(sample.accel, dtype=float), self.gravity)
        if at_rest:
            self._bias_sum += gyro
            self._bias_count += 1
        bias = self._bias_sum / max(self._bias_count, 1)
        return OrientationEstimate(quat_multiply(self._rebase, device), bias, at_rest, self.COVARIANCE)


class GyroIntegrator(OrientationFilter):
    """Plain gyro integration from the tilt of the first accelerometer sample (no corrections, no bias
    estimate): the floor any real filter must beat. Covariance: angle random walk ``σ_g²·t``."""

    name = "gyro"

    def __init__(self, gyro_noise: float = MekfNoise.gyro, rest: RestDetector | None = None) -> None:
        self.gyro_noise = gyro_noise
        self.rest = rest or RestDetector()
        self.quat: np.ndarray | None = None
        self._elapsed = 0.0

    def update(self, sample: ImuSample, dt: float) -> OrientationEstimate:
        gyro = np.asarray(sample.gyro, dtype=float)
        accel = np.asarray(sample.accel, dtype=float)
        if self.quat is None:
            self.quat = quat_from_gravity(accel)
        else:
            step = _step(dt)
            self._elapsed += step
            self.quat = quat_normalize(quat_multiply(self.quat, quat_from_rotvec(gyro * step)))
        at_rest = self.rest.update(sample.t, gyro, accel)
        covariance = np.eye(3) * (np.radians(5.0) ** 2 + self.gyro_noise**2 * self._elapsed)
        return OrientationEstimate(self.quat.copy(), np.zeros(3), at_rest, covariance)


FILTERS = ("vqf", "mekf", "phone", "gyro")


def make_orientation_filter(
    name: str = "vqf", sample_period: float = 0.01, **options: object
) -> OrientationFilter:
    """The orientation filter called ``name`` (one of :data:`FILTERS`).

    Args:
        sample_period: nominal sample period [s] (VQF needs one; the others use measured steps only).
        options: passed to the filter's constructor (e.g. ``magnetometer=True`` for VQF 9D, ``noise=`` for the
            MEKF).
    """
    if name == "vqf":
        return VqfFilter(sample_period, **options)  # type: ignore[arg-type]
    if name == "mekf":
        return MekfFilter(**options)  # type: ignore[arg-type]
    if name == "phone":
        return PhoneFilter(**options)  # type: ignore[arg-type]
    if name == "gyro":
        return GyroIntegrator(**options)  # type: ignore[arg-type]
    raise ValueError(f"unknown orientation filter {name!r}; choose one of {', '.join(FILTERS)}")


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
