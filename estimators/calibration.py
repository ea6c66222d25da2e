"""IMU calibration: 6-position accelerometer scale/misalignment/bias and gyro bias from a rest window.

Accelerometer model (imu_calib, as the 2020 system): ``a_corr = SM·a_raw − b`` with a full 3×3 ``SM`` (scale,
misalignment, cross-axis) and ``b`` (3,) [m/s²], fitted by least squares so that the corrected specific force
reads ``+g`` on the axis that points **up** and 0 on the other two, in each of the six positions. Gyro model:
``ω_corr = ω_raw − bias`` [rad/s].
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from estimators.samples import ImuSample, Recording

STANDARD_GRAVITY = 9.80665  # m/s²
POSITIONS = ("x+", "x-", "y+", "y-", "z+", "z-")


@dataclass(frozen=True)
class CalibrationQuality:
    """How well a 6-position fit explains its data.

    Attributes:
        residual_rms: RMS of ``SM·a_raw − b − target`` over all samples and axes [m/s²].
        condition_number: of the least-squares design matrix (large: positions too similar).
        samples: number of raw samples used.
    """

    residual_rms: float
    condition_number: float
    samples: int


@dataclass(frozen=True)
class ImuCalibration:
    """Accelerometer ``SM``/``b`` and gyro bias; identity by default. Apply with :meth:`apply`."""

    scale_misalignment: np.ndarray = field(default_factory=lambda: np.eye(3))
    accel_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quality: CalibrationQuality | None = None

    def apply(self, sample: ImuSample) -> ImuSample:
        """The corrected sample (accel ``SM·a − b``, gyro ``ω − bias``; time, quaternion, mag unchanged)."""
        return ImuSample(
            t=sample.t,
            gyro=np.asarray(sample.gyro, dtype=float) - self.gyro_bias,
            accel=self.scale_misalignment @ np.asarray(sample.accel, dtype=float) - self.accel_bias,
            quat=sample.quat,
            mag=sample.mag,
        )

    def apply_recording(self, recording: Recording) -> Recording:
        """The corrected recording (vectorised :meth:`apply`)."""
        return Recording(
            t=recording.t,
            gyro=recording.gyro - self.gyro_bias,
            accel=recording.accel @ self.scale_misalignment.T - self.accel_bias,
            mag=recording.mag,
            quat=recording.quat,
            report=recording.report,
            index=recording.index,
        )

    def with_gyro_bias(self, gyro_bias: np.ndarray) -> ImuCalibration:
        """A copy with another gyro bias [rad/s]."""
        return ImuCalibration(
            self.scale_misalignment, self.accel_bias, np.asarray(gyro_bias, float), self.quality
        )

    def save(self, path: str | Path) -> None:
        """Write the calibration as a small JSON file."""
        document = {
            "scale_misalignment": self.scale_misalignment.tolist(),
            "accel_bias": self.accel_bias.tolist(),
            "gyro_bias": self.gyro_bias.tolist(),
            "quality": None if self.quality is None else vars(self.quality),
        }
        Path(path).write_text(json.dumps(document, indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> ImuCalibration:
        """Read a calibration written by :meth:`save`; ``ValueError`` on missing or malformed entries."""
        document = json.loads(Path(path).read_text())
        try:
            sm = np.array(document["scale_misalignment"], dtype=float)
            bias = np.array(document["accel_bias"], dtype=float)
            gyro = np.array(document.get("gyro_bias", [0.0, 0.0, 0.0]), dtype=float)
        except (KeyError, TypeError) as error:
            raise ValueError(f"{path}: not a calibration file ({error})") from error
        if sm.shape != (3, 3) or bias.shape != (3,) or gyro.shape != (3,):
            raise ValueError(f"{path}: expected a 3x3 scale_misalignment and 3-vectors for the biases")
        if not (np.isfinite(sm).all() and np.isfinite(bias).all() and np.isfinite(gyro).all()):
            raise ValueError(f"{path}: non-finite calibration values")
        quality = document.get("quality")
        return cls(sm, bias, gyro, None if quality is None else CalibrationQuality(**quality))


def fit_accel_six_position(
    windows: Mapping[str, np.ndarray], gravity: float = STANDARD_GRAVITY, max_std: float = 0.25
) -> ImuCalibration:
    """Fit ``SM`` and ``b`` from still accelerometer windows, one per position.

    Args:
        windows: ``"x+" … "z-"`` → (n, 3) raw specific-force samples [m/s²] taken with that sensor axis
            pointing up (so a perfect sensor reads ``+g`` on it).
        gravity: local gravity magnitude [m/s²].
        max_std: the largest per-axis standard deviation [m/s²] a still window may have.

    Raises:
        ValueError: a position is missing or empty, a window was not still, or a window's reading does not
            point along its claimed axis (e.g. the sensor was upside down).
    """
    missing = [p for p in POSITIONS if p not in windows or np.asarray(windows[p]).size == 0]
    if missing:
        raise ValueError(f"6-position calibration needs all of {POSITIONS}; missing {missing}")
    raw, target = [], []
    for position in POSITIONS:
        samples = np.asarray(windows[position], dtype=float).reshape(-1, 3)
        _check_still_and_aligned(position, samples, max_std)
        up = np.zeros(3)
        up["xyz".index(position[0])] = gravity if position[1] == "+" else -gravity
        raw.append(samples)
        target.append(np.broadcast_to(up, samples.shape))
    a, y = np.vstack(raw), np.vstack(target)
    design = _design_matrix(a)
    solution, _, _, singular = np.linalg.lstsq(design, y.reshape(-1), rcond=None)
    sm, bias = solution[:9].reshape(3, 3), solution[9:]
    residual = design @ solution - y.reshape(-1)
    quality = CalibrationQuality(
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        condition_number=float(singular[0] / singular[-1]),
        samples=a.shape[0],
    )
    return ImuCalibration(sm, bias, np.zeros(3), quality)


def fit_gyro_bias(gyro: np.ndarray, max_std: float = 0.02, min_samples: int = 20) -> np.ndarray:
    """Gyro bias [rad/s] as the mean of a rest window (n, 3) [rad/s].

    Raises:
        ValueError: too few samples, non-finite values, or a per-axis deviation above ``max_std`` [rad/s]
            (the sensor was moving).
    """
    gyro = np.asarray(gyro, dtype=float).reshape(-1, 3)
    if gyro.shape[0] < min_samples:
        raise ValueError(f"gyro bias needs at least {min_samples} rest samples, got {gyro.shape[0]}")
    if not np.isfinite(gyro).all():
        raise ValueError("gyro bias window contains non-finite values")
    spread = gyro.std(axis=0).max()
    if spread > max_std:
        raise ValueError(f"gyro bias window is not still: deviation {spread:.4f} rad/s > {max_std} rad/s")
    return gyro.mean(axis=0)


def _check_still_and_aligned(position: str, samples: np.ndarray, max_std: float) -> None:
    if not np.isfinite(samples).all():
        raise ValueError(f"position {position}: non-finite samples")
    spread = samples.std(axis=0).max()
    if spread > max_std:
        raise ValueError(
            f"position {position}: the sensor was not still (deviation {spread:.3f} m/s² > {max_std})"
        )
    mean = samples.mean(axis=0)
    axis = int(np.argmax(np.abs(mean)))
    seen = "xyz"[axis] + ("+" if mean[axis] > 0 else "-")
    if seen != position:
        raise ValueError(f"position {position}: the reading points along {seen} (wrong orientation?)")


def _design_matrix(a: np.ndarray) -> np.ndarray:
    """Rows of ``SM·a − b`` for unknowns ``[SM row 0, SM row 1, SM row 2, b]`` (12), three rows per sample."""
    n = a.shape[0]
    design = np.zeros((n, 3, 12))
    for i in range(3):
        design[:, i, 3 * i : 3 * i + 3] = a
        design[:, i, 9 + i] = -1.0
    return design.reshape(3 * n, 12)
