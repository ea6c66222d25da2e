"""Teleop mapping (IMU → end-effector reference) and the :class:`Pipeline` the teleop driver calls.

Alignment (the correct form of the 2020 orientation calibration, bug B5): at the calibration instant the
operator holds the device aligned with the end effector, so with ``G`` the sensor→world orientation and
``R_ee`` the end-effector orientation in the robot base frame,

    ``R0 = R_ee(q_cal) · G_cᵀ``  (IMU world → robot base),   ``R_goal,k = R0 · G_k``.

Translation: each step's displacement of the (clutched) translation filter, rotated by ``R0``, scaled and
limited to ``speed_cap·dt``, is added to the reference position, which starts at the end-effector position at
calibration and stays inside a workspace box. Motion beyond the cap is dropped, not delayed, so the reference
never keeps moving after the hand stopped.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from estimators.calibration import ImuCalibration
from estimators.gravity import GravityEstimator, RestDetector, linear_acceleration
from estimators.orientation import OrientationEstimate, OrientationFilter, make_orientation_filter
from estimators.rotations import quat_rotate, quat_to_matrix
from estimators.samples import ImuSample, SampleValidator, SensorLimits
from estimators.translation import TranslationFilter, TranslationState
from taskctl.reference import Reference

NO_ORIENTATION = "no_orientation"
NON_FINITE_OUTPUT = "non_finite_output"
FILTER_DIVERGED = "filter_diverged"


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box [m] in the robot base frame that the reference position never leaves."""

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))):
            raise ValueError("workspace bounds must be finite")
        if np.any(np.asarray(self.lower) > np.asarray(self.upper)):
            raise ValueError("workspace lower bound above upper bound")

    def limit(
        self, position: np.ndarray, velocity: np.ndarray, accel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Clamp the position into the box; on a face, zero the velocity and acceleration pointing out."""
        clamped = np.clip(position, self.lower, self.upper)
        outward = ((clamped >= self.upper) & ((velocity > 0) | (accel > 0))) | (
            (clamped <= self.lower) & ((velocity < 0) | (accel < 0))
        )
        return clamped, np.where(outward, 0.0, velocity), np.where(outward, 0.0, accel)


@dataclass(frozen=True)
class MappingConfig:
    """Scale of the hand's displacement onto the robot, speed cap [m/s] of the reference, workspace box."""

    scale: float = 1.0
    speed_cap: float = 0.5
    workspace: Workspace | None = None

    def __post_init__(self) -> None:
        if not (
            np.isfinite(self.scale) and self.scale > 0 and np.isfinite(self.speed_cap) and self.speed_cap > 0
        ):
            raise ValueError("scale and speed_cap must be positive and finite")


class TeleopMapping:
    """Turns orientation, angular rate and clutched translation into an end-effector
    :class:`~taskctl.reference.Reference` in the robot base frame (see the module docstring)."""

    def __init__(self, config: MappingConfig | None = None) -> None:
        self.config = config or MappingConfig()
        self.world_to_base: np.ndarray | None = None
        self._position: np.ndarray | None = None
        self._last_displacement = np.zeros(3)

    @property
    def calibrated(self) -> bool:
        return self.world_to_base is not None

    def calibrate(self, ee_pose: pin.SE3, imu_quat: np.ndarray) -> None:
        """Capture ``R0 = R_ee · G_cᵀ`` and the end-effector position (the device is aligned with the EE)."""
        self.world_to_base = ee_pose.rotation @ quat_to_matrix(imu_quat).T
        self._position = np.array(ee_pose.translation, dtype=float)
        self._last_displacement = np.zeros(3)

    def reference(
        self,
        t: float,
        dt: float,
        imu_quat: np.ndarray,
        world_rate: np.ndarray,
        translation: TranslationState,
        world_accel: np.ndarray,
    ) -> Reference | None:
        """The reference for one sample (None before :meth:`calibrate`).

        Args:
            t: time [s] since the stream started; dt: measured step [s].
            imu_quat: sensor→world orientation; world_rate: angular velocity in the IMU world frame [rad/s].
            translation: the clutched displacement and velocity (IMU world frame); its position must be 0 at
                calibration.
            world_accel: gravity-free acceleration in the IMU world frame [m/s²] (0 when not moving).
        """
        if self.world_to_base is None or self._position is None:
            return None
        R0, cfg = self.world_to_base, self.config
        rotation = R0 @ quat_to_matrix(imu_quat)
        step = cfg.scale * (R0 @ (translation.position - self._last_displacement))
        self._last_displacement = translation.position
        position = self._position + _capped(step, cfg.speed_cap * max(dt, 0.0))
        velocity = cfg.scale * (R0 @ translation.velocity)
        accel = cfg.scale * (R0 @ world_accel)
        speed = float(np.linalg.norm(velocity))
        if speed > cfg.speed_cap:
            velocity *= cfg.speed_cap / speed
        if cfg.workspace is not None:
            position, velocity, accel = cfg.workspace.limit(position, velocity, accel)
        self._position = position
        twist = np.concatenate([velocity, R0 @ world_rate])
        accel6 = np.concatenate([accel, np.zeros(3)])
        return Reference(t=t, pose=pin.SE3(rotation, position), twist=twist, accel=accel6)


@dataclass
class PipelineConfig:
    """Options of :class:`Pipeline`.

    Attributes:
        estimator: orientation filter name (``vqf``, ``mekf``, ``phone``, ``gyro``).
        sample_period: nominal sample period [s] (for VQF; all integration uses measured steps).
        filter_options: passed to :func:`~estimators.orientation.make_orientation_filter`.
        limits: plausibility limits for incoming samples.
    """

    estimator: str = "vqf"
    sample_period: float = 0.01
    filter_options: dict = field(default_factory=dict)
    limits: SensorLimits = field(default_factory=SensorLimits)


class Pipeline:
    """Samples in → calibration → orientation filter → gravity-free world acceleration → rest detection →
    clutched translation filter → mapping → :class:`~taskctl.reference.Reference`.

    API for the teleop driver:

    * ``update(sample) -> Reference | None``: None until :meth:`calibrate` was called; a bad sample (wrong
      shape, NaN/inf, out of range, time backwards or duplicated, no quaternion for ``phone``) is rejected and
      counted in :attr:`rejected`, and the last good reference is returned (held). An orientation filter
      whose state turns non-finite is restarted (counted as ``filter_diverged``).
    * ``calibrate(ee_pose)``: align the device with the end effector now (needs one accepted sample).
    * ``clutch(engaged)``: translation integrates only while engaged.
    * ``rejected``: counts per reason; ``accepted``: samples the filters used (a ``non_finite_output``
      rejection withholds the reference of a used sample, so it is counted in both); ``gaps``: how many
      steps longer than the translation filter's ``max_step`` reset the translation velocity (a stream
      gap of seconds never integrates).
    """

    def __init__(
        self,
        config: PipelineConfig | None = None,
        calibration: ImuCalibration | None = None,
        mapping: MappingConfig | None = None,
        translation: TranslationFilter | None = None,
        rest: RestDetector | None = None,
    ) -> None:
        self.config = cfg = config or PipelineConfig()
        self.calibration = calibration or ImuCalibration()
        self.filter: OrientationFilter = self._new_filter()
        self.translation = translation or TranslationFilter()
        self.rest_detector = rest or RestDetector()
        self.gravity = GravityEstimator()
        self.mapping = TeleopMapping(mapping)
        self.rejected: Counter = Counter()
        self.gaps = 0
        self.accepted = 0
        self.rest = False
        self.orientation: OrientationEstimate | None = None
        self.last: Reference | None = None
        self._validator = SampleValidator(cfg.limits)
        self._t0: float | None = None
        self._last_t: float | None = None

    def _new_filter(self) -> OrientationFilter:
        cfg = self.config
        return make_orientation_filter(cfg.estimator, cfg.sample_period, **cfg.filter_options)

    def clutch(self, engaged: bool) -> None:
        """Engage (translation restarts from zero velocity) or release (the translation reference holds)."""
        self.translation.clutch(engaged)

    def calibrate(self, ee_pose: pin.SE3) -> None:
        """Align the current device orientation with ``ee_pose`` (base frame); restart the translation at 0.

        Raises:
            ValueError: no sample has been accepted yet, or the pose is not finite.
        """
        if self.orientation is None:
            raise ValueError("calibrate needs at least one accepted IMU sample")
        if not (np.isfinite(ee_pose.rotation).all() and np.isfinite(ee_pose.translation).all()):
            raise ValueError("calibrate needs a finite end-effector pose")
        self.translation.reset()
        self.mapping.calibrate(ee_pose, self.orientation.quat)
        t = 0.0 if self._last_t is None or self._t0 is None else self._last_t - self._t0
        self.last = Reference(t=t, pose=pin.SE3(ee_pose.rotation.copy(), ee_pose.translation.copy()))

    def update(self, sample: ImuSample) -> Reference | None:
        """Process one sample; returns the new reference, the held one after a rejection, or None before
        calibration."""
        reason = self._validator.check(sample)
        if reason is None and self.filter.requires_quat and sample.quat is None:
            reason = NO_ORIENTATION
        if reason is not None:
            self.rejected[reason] += 1
            return self.last
        sample = self.calibration.apply(sample)
        dt = 0.0 if self._last_t is None else sample.t - self._last_t
        self._last_t = sample.t
        self._t0 = sample.t if self._t0 is None else self._t0
        if dt > self.translation.max_step:
            self.gaps += 1
            self.rest_detector.reset()
        estimate = self.filter.update(sample, dt)
        if not (np.isfinite(estimate.quat).all() and np.isfinite(estimate.covariance).all()):
            self.rejected[FILTER_DIVERGED] += 1  # restart the filter from the next sample
            self.filter = self._new_filter()
            return self.last
        self.orientation = estimate
        self.accepted += 1
        self.rest = self.rest_detector.update(sample.t, sample.gyro, sample.accel, self.gravity.value)
        if self.rest:
            self.gravity.update(sample.accel)
        world_accel = linear_acceleration(estimate.quat, sample.accel, self.gravity.value)
        moving = self.translation.engaged and not self.rest
        state = self.translation.update(dt, world_accel, self.rest)
        world_rate = quat_rotate(estimate.quat, sample.gyro - estimate.gyro_bias)
        reference = self.mapping.reference(
            sample.t - self._t0, dt, estimate.quat, world_rate, state, world_accel if moving else np.zeros(3)
        )
        if reference is None:
            return None
        if not _finite(reference):
            self.rejected[NON_FINITE_OUTPUT] += 1
            return self.last
        self.last = reference
        return reference


def _capped(step: np.ndarray, max_length: float) -> np.ndarray:
    length = float(np.linalg.norm(step))
    return step if length <= max_length else step * (max_length / length)


def _finite(reference: Reference) -> bool:
    pose = reference.pose
    return bool(
        np.isfinite(pose.rotation).all()
        and np.isfinite(pose.translation).all()
        and np.isfinite(reference.twist).all()
        and np.isfinite(reference.accel).all()
    )
