"""IMU estimators: calibration, orientation filters, translation Kalman filter, teleop mapping, readers.

Conventions (DESIGN.md): quaternions ``(w, x, y, z)`` sensor→world, world z up; accelerometer = specific force
including gravity [m/s²]; gyro [rad/s]; time [s] from a monotonic clock; dt always measured.
"""

from estimators.calibration import CalibrationQuality, ImuCalibration, fit_accel_six_position, fit_gyro_bias
from estimators.gravity import GravityEstimator, RestDetector, gravity_magnitude, linear_acceleration
from estimators.mapping import MappingConfig, Pipeline, PipelineConfig, TeleopMapping, Workspace
from estimators.orientation import (
    FILTERS,
    GyroIntegrator,
    MekfFilter,
    MekfNoise,
    OrientationEstimate,
    OrientationFilter,
    PhoneFilter,
    VqfFilter,
    make_orientation_filter,
)
from estimators.readers import (
    BroadTrial,
    read_broad,
    read_imu_csv,
    read_recording,
    read_rosbag,
    read_sensor_logger,
    read_sofar,
    write_imu_csv,
)
from estimators.samples import ImuSample, ReadReport, Recording, SampleValidator, SensorLimits
from estimators.simulate import SimulatedImu, simulate_imu
from estimators.translation import TranslationFilter, TranslationState

__all__ = [
    "FILTERS",
    "BroadTrial",
    "CalibrationQuality",
    "GravityEstimator",
    "GyroIntegrator",
    "ImuCalibration",
    "ImuSample",
    "MappingConfig",
    "MekfFilter",
    "MekfNoise",
    "OrientationEstimate",
    "OrientationFilter",
    "PhoneFilter",
    "Pipeline",
    "PipelineConfig",
    "ReadReport",
    "Recording",
    "RestDetector",
    "SampleValidator",
    "SensorLimits",
    "SimulatedImu",
    "TeleopMapping",
    "TranslationFilter",
    "TranslationState",
    "VqfFilter",
    "Workspace",
    "fit_accel_six_position",
    "fit_gyro_bias",
    "gravity_magnitude",
    "linear_acceleration",
    "make_orientation_filter",
    "read_broad",
    "read_imu_csv",
    "read_recording",
    "read_rosbag",
    "read_sensor_logger",
    "read_sofar",
    "simulate_imu",
    "write_imu_csv",
]
