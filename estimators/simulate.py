"""Synthetic IMU recordings with known truth, for tests and for checking a setup without hardware.

The motion is given by the body angular velocity ``ω(t)`` [rad/s] (sensor frame) and the world linear
acceleration ``a(t)`` [m/s²] (world z up). The simulated accelerometer reads the specific force
``f = R(t)ᵀ·(a + g·e_z)``, the gyro ``ω + bias``, each plus white noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from estimators.rotations import IDENTITY, quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix
from estimators.samples import Recording

STANDARD_GRAVITY = 9.80665
Motion = Callable[[float], np.ndarray]


def still(_: float) -> np.ndarray:
    """No rotation / no acceleration."""
    return np.zeros(3)


@dataclass(frozen=True)
class SimulatedImu:
    """A synthetic recording and its truth: ``quat`` (N, 4) sensor→world, ``position``/``velocity`` (N, 3)."""

    recording: Recording
    quat: np.ndarray
    position: np.ndarray
    velocity: np.ndarray


def simulate_imu(
    duration: float,
    rate: float = 100.0,
    body_rate: Motion = still,
    world_accel: Motion = still,
    initial_quat: np.ndarray = IDENTITY,
    gyro_bias: np.ndarray | None = None,
    gyro_noise: float = 0.0,
    accel_noise: float = 0.0,
    gravity: float = STANDARD_GRAVITY,
    seed: int = 0,
) -> SimulatedImu:
    """Simulate ``duration`` seconds at ``rate`` Hz.

    Args:
        body_rate, world_accel: functions of time [s] giving (3,) arrays (see the module docstring).
        initial_quat: orientation at t = 0.
        gyro_bias: constant gyro bias [rad/s]; gyro_noise, accel_noise: white noise σ per sample.
        seed: random seed of the noise.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate
    dt = 1.0 / rate
    quats = np.empty((n, 4))
    quats[0] = quat_normalize(initial_quat)
    rates = np.array([body_rate(float(x)) for x in t])
    accels = np.array([world_accel(float(x)) for x in t])
    for k in range(1, n):
        # midpoint rate over the step: exact for rates linear in time about a fixed axis
        step = 0.5 * (rates[k - 1] + rates[k]) * dt
        quats[k] = quat_normalize(quat_multiply(quats[k - 1], quat_from_rotvec(step)))
    velocity = np.vstack([np.zeros(3), np.cumsum(0.5 * (accels[1:] + accels[:-1]) * dt, axis=0)])
    position = np.vstack([np.zeros(3), np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) * dt, axis=0)])
    up = accels + np.array([0.0, 0.0, gravity])
    specific_force = np.einsum("nji,nj->ni", quat_to_matrix(quats), up)  # Rᵀ·(a + g e_z)
    bias = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias, dtype=float)
    gyro = rates + bias + gyro_noise * rng.standard_normal((n, 3))
    accel = specific_force + accel_noise * rng.standard_normal((n, 3))
    recording = Recording.from_arrays("simulated", t, gyro, accel, quat=quats)
    return SimulatedImu(recording, quats, position, velocity)
