"""Gravity magnitude, gravity-free world acceleration (vector, not per-axis: bug B2), rest detection."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimators.gravity import GravityEstimator, RestDetector, gravity_magnitude, linear_acceleration

G = 9.80665


def test_gravity_magnitude_and_online_estimate() -> None:
    rng = np.random.default_rng(0)
    still = np.array([0.3, -0.2, 9.8]) / np.linalg.norm([0.3, -0.2, 9.8]) * 9.79 + rng.normal(
        0, 0.01, (500, 3)
    )
    assert abs(gravity_magnitude(still) - 9.79) < 2e-3
    estimator = GravityEstimator(prior_weight=10)
    for f in still:
        estimator.update(f)
    assert abs(estimator.value - 9.79) < 2e-3
    with pytest.raises(ValueError):
        gravity_magnitude(np.full((3, 3), np.nan))


def test_linear_acceleration_is_the_world_vector_difference() -> None:
    # Sensor tilted 30° about x, accelerating along world −y at 8 m/s²: the 2020 per-axis magnitude rule
    # (a_k ∓ |g_k| by the sign of a_k) gets the sensor-y component wrong; R·f − g·e_z does not.
    q_xyzw = Rotation.from_euler("x", 30, degrees=True).as_quat()
    quat = q_xyzw[[3, 0, 1, 2]]
    R = Rotation.from_quat(q_xyzw).as_matrix()
    true_world = np.array([0.0, -8.0, 0.0])
    specific_force = R.T @ (true_world + [0.0, 0.0, G])
    np.testing.assert_allclose(linear_acceleration(quat, specific_force, G), true_world, atol=1e-12)
    g_sensor = R.T @ [0.0, 0.0, G]
    per_axis = np.where(
        specific_force >= 0, specific_force - np.abs(g_sensor), specific_force + np.abs(g_sensor)
    )
    assert np.linalg.norm(R @ per_axis - true_world) > 1.0  # B2 is wrong by more than 1 m/s² here


def feed(detector: RestDetector, t: np.ndarray, gyro: np.ndarray, accel: np.ndarray) -> np.ndarray:
    return np.array([detector.update(ti, w, f, G) for ti, w, f in zip(t, gyro, accel, strict=True)])


def test_rest_needs_a_quiet_window_and_ends_at_once() -> None:
    t = np.arange(100) * 0.01
    gyro = np.zeros((100, 3))
    accel = np.tile([0.0, 0.0, G], (100, 1))
    gyro[60:, 2] = 1.0  # rotation starts at 0.6 s
    rest = feed(RestDetector(window=0.3), t, gyro, accel)
    assert not rest[:30].any() and rest[30:60].all()  # after 0.3 s of quiet
    assert not rest[60:].any()  # motion ends rest immediately (no missed onset)


def test_noise_spike_is_forgiven_but_motion_is_not() -> None:
    t = np.arange(300) * 0.01
    gyro = np.zeros((300, 3))
    accel = np.tile([0.0, 0.0, G], (300, 1))
    accel[80, 2] += 1.0  # one-sample spike
    accel[120:130, 0] = 4.0  # 0.1 s of real motion
    rest = feed(RestDetector(window=0.3, spike_time=0.05), t, gyro, accel)
    assert not rest[80] and rest[81:120].all()  # resumed right after the spike
    # after real motion: the running mean settles, then a new full window
    assert not rest[120:160].any() and rest[240:].all()


def test_horizontal_acceleration_is_motion() -> None:
    # 1.5 m/s² sideways changes |f| by only 0.11 m/s² (below the norm threshold), but the vector moves
    t = np.arange(100) * 0.01
    accel = np.tile([0.0, 0.0, G], (100, 1))
    accel[50:, 0] = 1.5
    rest = feed(RestDetector(window=0.3), t, np.zeros((100, 3)), accel)
    assert rest[49] and not rest[50]


def test_reset_forgets() -> None:
    detector = RestDetector(window=0.1)
    for k in range(20):
        detector.update(k * 0.01, np.zeros(3), np.array([0, 0, G]))
    assert detector.rest
    detector.reset()
    assert not detector.update(1.0, np.zeros(3), np.array([0, 0, G]))
