"""Orientation filters: synthetic truth for every filter, MEKF bias and tilt under linear acceleration, VQF
with measured dt, the phone re-base, and BROAD accuracy on slices (skipped without ../shared/data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.estimate import broad_errors, run_filter
from estimators.orientation import FILTERS, MekfFilter, PhoneFilter, make_orientation_filter
from estimators.readers import read_broad
from estimators.rotations import quat_about_z, quat_conjugate, quat_from_rotvec, quat_multiply, quat_yaw
from estimators.samples import ImuSample
from estimators.simulate import simulate_imu

BROAD_SLICE = 20000  # samples (70 s: the initial rest and 30–45 s of movement)
UNDISTURBED = (
    "02_undisturbed_slow_rotation_B",
    "07_undisturbed_fast_rotation_B",
    "10_undisturbed_slow_translation_A",
)


def angle_error(q: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Total angle [deg] of ``q ⊗ truth⁻¹`` row-wise."""
    error = quat_multiply(q, quat_conjugate(truth))
    return np.degrees(2 * np.arccos(np.clip(np.abs(error[:, 0]), 0, 1)))


def inclination_error(q: np.ndarray, truth: np.ndarray) -> np.ndarray:
    e = quat_multiply(q, quat_conjugate(truth))
    return np.degrees(2 * np.arccos(np.clip(np.sqrt(e[:, 0] ** 2 + e[:, 3] ** 2), 0, 1)))


def wobble(t: float) -> np.ndarray:
    return np.array([0.8 * np.sin(1.3 * t), 0.6 * np.cos(0.7 * t), 0.5])


@pytest.fixture(scope="module")
def wobbling():
    return simulate_imu(
        20.0,
        rate=100.0,
        body_rate=wobble,
        initial_quat=quat_from_rotvec(np.array([0.2, -0.1, 0.0])),
        gyro_noise=0.002,
        accel_noise=0.02,
    )


@pytest.mark.parametrize("name", ["vqf", "mekf", "gyro"])
def test_filters_track_a_synthetic_rotation(name: str, wobbling) -> None:
    quats = run_filter(name, {}, wobbling.recording)
    incl = inclination_error(quats, wobbling.quat)
    assert incl[100:].max() < 1.5, name
    # heading is unobservable without a magnetometer; every filter starts at zero heading, like the truth
    assert angle_error(quats, wobbling.quat)[100:].max() < 3.0, name


def test_mekf_estimates_gyro_bias_and_reports_covariance() -> None:
    bias = np.array([0.02, -0.015, 0.01])
    sim = simulate_imu(30.0, rate=100.0, gyro_bias=bias, gyro_noise=0.002, accel_noise=0.02, seed=2)
    mekf = MekfFilter()
    previous = None
    for sample in sim.recording.samples():
        estimate = mekf.update(sample, 0.0 if previous is None else sample.t - previous)
        previous = sample.t
    np.testing.assert_allclose(estimate.gyro_bias, bias, atol=1e-3)
    assert estimate.rest
    eigen = np.linalg.eigvalsh(estimate.covariance)
    assert eigen.min() > 0 and np.sqrt(eigen.max()) < np.pi


def test_mekf_tilt_survives_a_linear_acceleration_stroke() -> None:
    def stroke(t: float) -> np.ndarray:  # 1 s push along x, 3 m/s² peak, back to rest
        return np.array([3.0 * np.sin(2 * np.pi * (t - 5.0)) if 5.0 <= t <= 6.0 else 0.0, 0.0, 0.0])

    sim = simulate_imu(10.0, rate=100.0, world_accel=stroke, gyro_noise=0.002, accel_noise=0.02)
    quats = run_filter("mekf", {}, sim.recording)
    assert inclination_error(quats, sim.quat).max() < 1.0


def test_vqf_integrates_measured_time_steps() -> None:
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.005, 0.015, 400))  # jittered 100 Hz
    vqf = make_orientation_filter("vqf", sample_period=0.01)
    rate = np.array([0.0, 0.0, 1.0])
    previous = None
    for ti in t:
        estimate = vqf.update(
            ImuSample(ti, rate, np.array([0, 0, 9.81])), 0.0 if previous is None else ti - previous
        )
        previous = ti
    wrapped = np.angle(np.exp(1j * (quat_yaw(estimate.quat) - (t[-1] - t[0]))))
    assert abs(wrapped) < 0.02  # rad: the true yaw angle after ≈ 4 s


def test_phone_rebases_heading_and_keeps_tilt() -> None:
    tilt = quat_from_rotvec(np.array([0.3, 0.0, 0.0]))
    device = quat_multiply(quat_about_z(1.2), tilt)
    phone = PhoneFilter()
    estimate = phone.update(ImuSample(0.0, np.zeros(3), np.array([0, 0, 9.81]), quat=device), 0.0)
    assert abs(quat_yaw(estimate.quat)) < 1e-12
    np.testing.assert_allclose(inclination_error(estimate.quat[None], tilt[None]), 0.0, atol=1e-6)
    with pytest.raises(ValueError, match="device's quaternion"):
        phone.update(ImuSample(0.01, np.zeros(3), np.array([0, 0, 9.81])), 0.01)


def test_factory() -> None:
    for name in FILTERS:
        assert make_orientation_filter(name, 0.01).name == name
    with pytest.raises(ValueError, match="unknown orientation filter 'madgwick'"):
        make_orientation_filter("madgwick")


def test_broad_accuracy_on_slices(shared_data: Path) -> None:
    results: dict[str, list[dict[str, float]]] = {"vqf9": [], "vqf6": [], "mekf": []}
    for name in UNDISTURBED:
        trial = read_broad(shared_data / "broad" / f"{name}.hdf5", stop=BROAD_SLICE)
        for label, filter_name, options in (
            ("vqf9", "vqf", {"magnetometer": True}),
            ("vqf6", "vqf", {}),
            ("mekf", "mekf", {}),
        ):
            quats = run_filter(filter_name, options, trial.recording)
            results[label].append(broad_errors(quats, trial.opt_quat, trial.movement))
    mean = {k: {m: np.mean([r[m] for r in v]) for m in v[0]} for k, v in results.items()}
    assert mean["vqf9"]["total"] < 4.0
    assert mean["vqf6"]["inclination"] < 2.0
    assert mean["mekf"]["inclination"] <= 1.25 * mean["vqf6"]["inclination"], mean
