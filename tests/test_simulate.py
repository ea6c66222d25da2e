"""The synthetic IMU: specific force and gyro consistent with the prescribed motion."""

from __future__ import annotations

import numpy as np

from estimators.rotations import quat_about_z, quat_rotate
from estimators.simulate import simulate_imu


def test_still_sensor_reads_gravity_up() -> None:
    sim = simulate_imu(1.0, rate=50.0)
    np.testing.assert_allclose(sim.recording.accel, np.tile([0.0, 0.0, 9.80665], (51, 1)))
    np.testing.assert_allclose(sim.recording.gyro, 0.0)
    assert len(sim.recording) == 51 and np.isclose(sim.recording.sample_period, 0.02)


def test_constant_yaw_rate_and_acceleration() -> None:
    sim = simulate_imu(
        2.0, rate=100.0, body_rate=lambda t: np.array([0, 0, 0.5]), world_accel=lambda t: np.ones(3)
    )
    np.testing.assert_allclose(sim.quat[-1], quat_about_z(1.0), atol=1e-12)
    np.testing.assert_allclose(sim.position[-1], 0.5 * 2.0**2 * np.ones(3), rtol=1e-9)
    world = np.array([quat_rotate(q, f) for q, f in zip(sim.quat, sim.recording.accel, strict=True)])
    np.testing.assert_allclose(world, np.tile([1.0, 1.0, 1.0 + 9.80665], (201, 1)), atol=1e-12)


def test_bias_and_noise_are_applied() -> None:
    sim = simulate_imu(10.0, rate=100.0, gyro_bias=np.array([0.01, 0, 0]), gyro_noise=0.002, seed=3)
    np.testing.assert_allclose(sim.recording.gyro.mean(axis=0), [0.01, 0, 0], atol=5e-4)
    assert 0.0015 < sim.recording.gyro.std(axis=0).mean() < 0.0025
