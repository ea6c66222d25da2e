"""Gravity and rest: gravity magnitude from still data, gravity-free world acceleration, a rest detector.

World frame: z up (ENU for VQF and BROAD). A still accelerometer measures the specific force ``+g·e_z``
rotated into the sensor frame, so the linear acceleration in the world frame is the *vector* ``R·f − g·e_z``
(not the 2020 system's per-axis magnitude subtraction, bug B2).
"""

from __future__ import annotations

import numpy as np

from estimators.rotations import quat_rotate

STANDARD_GRAVITY = 9.80665  # m/s²


def gravity_magnitude(accel_rest: np.ndarray) -> float:
    """Local gravity [m/s²]: the mean norm of still accelerometer samples (n, 3) [m/s²].

    Raises:
        ValueError: no samples or non-finite values.
    """
    accel_rest = np.asarray(accel_rest, dtype=float).reshape(-1, 3)
    if accel_rest.shape[0] == 0 or not np.isfinite(accel_rest).all():
        raise ValueError("gravity magnitude needs finite rest samples")
    return float(np.linalg.norm(accel_rest, axis=1).mean())


def linear_acceleration(quat: np.ndarray, accel: np.ndarray, gravity: float = STANDARD_GRAVITY) -> np.ndarray:
    """Gravity-free acceleration (3,) in the world frame [m/s²]: ``R(q)·f − g·e_z``.

    Args:
        quat: sensor→world orientation ``(w, x, y, z)``.
        accel: specific force in the sensor frame [m/s²].
        gravity: gravity magnitude [m/s²].
    """
    world = quat_rotate(quat, accel)
    world[2] -= gravity
    return world


class GravityEstimator:
    """Online gravity magnitude: the mean accelerometer norm over the rest samples seen so far, starting from
    a prior (standard gravity, worth ``prior_weight`` samples)."""

    def __init__(self, prior: float = STANDARD_GRAVITY, prior_weight: int = 50) -> None:
        self._sum = prior * prior_weight
        self._count = float(prior_weight)

    @property
    def value(self) -> float:
        """Current estimate [m/s²]."""
        return self._sum / self._count

    def update(self, accel: np.ndarray) -> float:
        """Add one still sample's specific force (3,) [m/s²]; returns the new estimate."""
        self._sum += float(np.linalg.norm(accel))
        self._count += 1.0
        return self.value


class RestDetector:
    """Rest detection; replaces the 2020 system's acceleration-norm clipping.

    A sample is *quiet* when ``|ω| < gyro_threshold``, ``| |f| − g | < accel_threshold`` and the specific
    force is within ``accel_threshold`` of its recent mean (an exponential average over ``window``; this
    catches horizontal accelerations, which barely change ``|f|``). Rest begins after ``window`` seconds of
    quiet samples and ends at the first non-quiet sample (so no motion onset is missed).
    A still device's noise spike is forgiven: when quiet returns within ``spike_time`` of the end of a rest,
    rest resumes at once instead of waiting a new window.

    Args:
        gyro_threshold: [rad/s] (default ≈ 5.7 °/s: hand tremor passes, deliberate rotation does not).
        accel_threshold: deviation of the specific-force norm from gravity [m/s²].
        window: quiet time needed to enter rest [s].
        spike_time: the longest non-quiet interruption a rest resumes after [s].
    """

    def __init__(
        self,
        gyro_threshold: float = 0.1,
        accel_threshold: float = 0.4,
        window: float = 0.3,
        spike_time: float = 0.05,
    ) -> None:
        self.gyro_threshold = gyro_threshold
        self.accel_threshold = accel_threshold
        self.window = window
        self.spike_time = spike_time
        self.rest = False
        self._quiet_since: float | None = None
        self._rest_ended: float | None = None
        self._accel_mean: np.ndarray | None = None
        self._last_t: float | None = None

    def reset(self) -> None:
        """Forget the history (not at rest; the next sample starts a new window)."""
        self.rest = False
        self._quiet_since = None
        self._rest_ended = None
        self._accel_mean = None
        self._last_t = None

    def update(
        self, t: float, gyro: np.ndarray, accel: np.ndarray, gravity: float = STANDARD_GRAVITY
    ) -> bool:
        """Feed one sample (time [s], gyro [rad/s], specific force [m/s²]); returns whether at rest."""
        change = self._accel_change(t, accel)
        quiet = (
            float(gyro @ gyro) < self.gyro_threshold**2
            and abs(float(np.sqrt(accel @ accel)) - gravity) < self.accel_threshold
            and change < self.accel_threshold
        )
        if not quiet:
            if self.rest:
                self._rest_ended = t
            self.rest = False
            self._quiet_since = None
            return False
        if self._quiet_since is None:
            self._quiet_since = t
        spike = self._rest_ended is not None and t - self._rest_ended <= self.spike_time
        self.rest = self.rest or spike or t - self._quiet_since >= self.window
        return self.rest

    def _accel_change(self, t: float, accel: np.ndarray) -> float:
        """Distance of ``accel`` from its running mean, then update the mean (time constant ``window``)."""
        if self._accel_mean is None or self._last_t is None:
            self._accel_mean, self._last_t = np.array(accel, dtype=float), t
            return 0.0
        difference = accel - self._accel_mean
        weight = 1.0 - np.exp(-max(t - self._last_t, 0.0) / self.window)
        self._accel_mean = self._accel_mean + weight * difference
        self._last_t = t
        return float(np.sqrt(difference @ difference))
