"""6-position accelerometer calibration and gyro bias: recovery of known parameters, refusals, JSON."""

from __future__ import annotations

import numpy as np
import pytest

from estimators.calibration import POSITIONS, ImuCalibration, fit_accel_six_position, fit_gyro_bias
from estimators.samples import ImuSample, Recording

G = 9.80665
SM = np.array([[1.02, 0.01, -0.015], [0.005, 0.98, 0.02], [-0.01, 0.012, 1.01]])
BIAS = np.array([0.12, -0.08, 0.2])


def raw_windows(n: int = 50, noise: float = 0.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Raw readings of a sensor whose correct reading is ``SM·a_raw − b`` (so ``a_raw = SM⁻¹(y + b)``), with
    ``y = ±g`` on the up axis, plus white noise."""
    rng = np.random.default_rng(seed)
    windows = {}
    for position in POSITIONS:
        up = np.zeros(3)
        up["xyz".index(position[0])] = G if position[1] == "+" else -G
        raw = np.linalg.solve(SM, up + BIAS)
        windows[position] = raw + noise * rng.standard_normal((n, 3))
    return windows


def test_recovers_scale_misalignment_and_bias_noise_free() -> None:
    calibration = fit_accel_six_position(raw_windows())
    np.testing.assert_allclose(calibration.scale_misalignment, SM, atol=1e-6)
    np.testing.assert_allclose(calibration.accel_bias, BIAS, atol=1e-6)
    assert calibration.quality.residual_rms < 1e-9
    assert 1.0 <= calibration.quality.condition_number < 100.0


def test_noisy_data_within_noise() -> None:
    noise = 0.02
    calibration = fit_accel_six_position(raw_windows(n=500, noise=noise, seed=1))
    # 3000 samples per unknown group: the estimate error is ≈ noise/√500 per entry, far below the noise
    np.testing.assert_allclose(calibration.scale_misalignment, SM, atol=3e-3)
    np.testing.assert_allclose(calibration.accel_bias, BIAS, atol=0.01)
    assert 0.5 * noise < calibration.quality.residual_rms < 1.5 * noise + 0.05


def test_refuses_missing_position_moving_data_and_wrong_orientation() -> None:
    windows = raw_windows()
    del windows["y-"]
    with pytest.raises(ValueError, match=r"missing \['y-'\]"):
        fit_accel_six_position(windows)
    moving = raw_windows()
    moving["z+"] = moving["z+"] + np.random.default_rng(2).normal(0, 1.0, moving["z+"].shape)
    with pytest.raises(ValueError, match="z\\+: the sensor was not still"):
        fit_accel_six_position(moving)
    flipped = raw_windows()
    flipped["x+"], flipped["x-"] = flipped["x-"], flipped["x+"]
    with pytest.raises(ValueError, match="x\\+: the reading points along x-"):
        fit_accel_six_position(flipped)


def test_gyro_bias_from_rest_and_refusals() -> None:
    rng = np.random.default_rng(4)
    bias = np.array([0.01, -0.02, 0.005])
    np.testing.assert_allclose(fit_gyro_bias(bias + 0.001 * rng.standard_normal((400, 3))), bias, atol=3e-4)
    with pytest.raises(ValueError, match="not still"):
        fit_gyro_bias(bias + 0.5 * rng.standard_normal((400, 3)))
    with pytest.raises(ValueError, match="at least 20"):
        fit_gyro_bias(np.zeros((3, 3)))


def test_apply_save_load_round_trip(tmp_path) -> None:
    calibration = fit_accel_six_position(raw_windows()).with_gyro_bias(np.array([0.01, 0.0, -0.01]))
    path = tmp_path / "calib.json"
    calibration.save(path)
    loaded = ImuCalibration.load(path)
    np.testing.assert_array_equal(loaded.scale_misalignment, calibration.scale_misalignment)
    assert loaded.quality == calibration.quality
    raw = np.linalg.solve(SM, np.array([0.0, 0.0, G]) + BIAS)
    corrected = loaded.apply(ImuSample(0.0, np.array([0.01, 0.0, -0.01]), raw))
    np.testing.assert_allclose(corrected.accel, [0, 0, G], atol=1e-9)
    np.testing.assert_allclose(corrected.gyro, 0.0, atol=1e-15)
    recording = Recording.from_arrays("r", np.arange(2.0), np.zeros((2, 3)), np.tile(raw, (2, 1)))
    np.testing.assert_allclose(loaded.apply_recording(recording).accel[0], corrected.accel)
    path.write_text('{"scale_misalignment": [[1, 0], [0, 1]], "accel_bias": [0, 0, 0]}')
    with pytest.raises(ValueError, match="3x3"):
        ImuCalibration.load(path)
