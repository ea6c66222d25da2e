"""IMU estimators: calibration, orientation filters, translation Kalman filter, teleop mapping, readers."""
