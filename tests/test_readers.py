"""Readers: every format round-trips synthetic data; bad rows are counted, missing fields raise."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimators.readers import (
    read_broad,
    read_imu_csv,
    read_recording,
    read_rosbag,
    read_sensor_logger,
    read_sofar,
    write_imu_csv,
)
from estimators.samples import DUPLICATE_TIME, NON_FINITE, SHAPE, TIME_BACKWARDS
from estimators.simulate import simulate_imu

BROAD_TRIAL = "07_undisturbed_fast_rotation_B.hdf5"


@pytest.fixture(scope="module")
def sim():
    return simulate_imu(1.0, rate=50.0, body_rate=lambda t: np.array([0.1, 0.2, 0.3]), gyro_noise=0.01)


def test_csv_round_trip_with_quat(tmp_path: Path, sim) -> None:
    path = tmp_path / "imu.csv"
    write_imu_csv(path, sim.recording)
    recording = read_recording(path)
    np.testing.assert_allclose(recording.gyro, sim.recording.gyro, rtol=1e-8)
    np.testing.assert_allclose(recording.quat, sim.quat, atol=1e-8)
    assert recording.mag is None and recording.report.total_dropped == 0


def test_csv_counts_bad_rows_and_requires_columns(tmp_path: Path) -> None:
    path = tmp_path / "imu.csv"
    path.write_text(
        "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n"
        "0.005,0,0,0,0,0,9.8\n0.02,nan,0,0,0,0,9.8\n0.03,x,0,0,0,0,9.8\n0.04,0,0\n0.05,0,0,0,0,0,9.8\n"
    )
    recording = read_imu_csv(path)
    np.testing.assert_array_equal(recording.t, [0.0, 0.01, 0.05])
    assert recording.report.dropped == {DUPLICATE_TIME: 1, TIME_BACKWARDS: 1, NON_FINITE: 2, SHAPE: 1}
    path.write_text("t,gx,gy,gz,ax,ay\n0,0,0,0,0,0\n")
    with pytest.raises(ValueError, match="missing column\\(s\\) az"):
        read_imu_csv(path)


def test_broad_slice_keeps_truth_aligned(shared_data: Path) -> None:
    trial = read_broad(shared_data / "broad" / BROAD_TRIAL, stop=3000)
    assert len(trial.recording) == 3000 == trial.opt_quat.shape[0] == trial.movement.size
    assert np.isclose(1.0 / trial.recording.sample_period, 285.714, rtol=1e-4)
    assert 9.7 < np.linalg.norm(trial.recording.accel[:100], axis=1).mean() < 9.95  # still, m/s²
    assert trial.recording.mag is not None and trial.opt_pos.shape == (3000, 3)


def test_broad_rejects_other_hdf5(tmp_path: Path) -> None:
    import h5py

    with h5py.File(tmp_path / "x.hdf5", "w") as handle:
        handle["imu_gyr"] = np.zeros((3, 3))
    with pytest.raises(ValueError, match="missing dataset"):
        read_broad(tmp_path / "x.hdf5")


def _write_bag(path: Path, sim, ros1: bool, with_orientation: bool) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = store.types
    msgtype = "sensor_msgs/msg/Imu"
    if ros1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer

        writer = Writer(path, version=8)
    rec = sim.recording
    with writer:
        connection = writer.add_connection("/android/imu", msgtype, typestore=store)
        order = list(range(len(rec)))
        order[3], order[4] = order[4], order[3]  # one message out of order
        for k, i in enumerate(order):  # bag (receive) time increases; header stamps are swapped
            sec, nanosec = int(rec.t[i]) + 100, int(round((rec.t[i] % 1.0) * 1e9))
            stamp = types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
            header_fields = {"stamp": stamp, "frame_id": "imu"} | ({"seq": i} if ros1 else {})
            w, x, y, z = rec.quat[i] if with_orientation else (0.0, 0.0, 0.0, 0.0)
            covariance = np.zeros(9) if with_orientation else np.array([-1.0] + [0.0] * 8)
            vector = types["geometry_msgs/msg/Vector3"]
            message = types[msgtype](
                header=types["std_msgs/msg/Header"](**header_fields),
                orientation=types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
                orientation_covariance=covariance,
                angular_velocity=vector(*rec.gyro[i]),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=vector(*rec.accel[i]),
                linear_acceleration_covariance=np.zeros(9),
            )
            data = store.serialize_ros1(message, msgtype) if ros1 else store.serialize_cdr(message, msgtype)
            writer.write(connection, int((rec.t[k] + 100) * 1e9), data)


@pytest.mark.parametrize("ros1", [True, False])
def test_rosbag_round_trip(tmp_path: Path, sim, ros1: bool) -> None:
    path = tmp_path / ("imu.bag" if ros1 else "imu_bag")
    _write_bag(path, sim, ros1=ros1, with_orientation=True)
    recording = read_recording(path)
    assert len(recording) == len(sim.recording) - 1  # the out-of-order message is dropped and counted
    assert recording.report.dropped == {TIME_BACKWARDS: 1}
    np.testing.assert_allclose(recording.t - recording.t[0], np.delete(sim.recording.t, 3), atol=1e-9)
    np.testing.assert_allclose(recording.quat, np.delete(sim.quat, 3, axis=0), atol=1e-12)
    np.testing.assert_allclose(recording.gyro, np.delete(sim.recording.gyro, 3, axis=0))


def test_rosbag_without_orientation(tmp_path: Path, sim) -> None:
    _write_bag(tmp_path / "bag", sim, ros1=False, with_orientation=False)
    recording = read_rosbag(tmp_path / "bag")
    assert recording.quat is None and len(recording) == len(sim.recording) - 1


def _entry(name: str, t: float, **values: float) -> dict:
    return {"name": name, "time": int(1.7e18 + t * 1e9), "values": values}


def test_rosbag_without_rosbags_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)  # (importing it raises ModuleNotFoundError)
    with pytest.raises(ValueError, match=r"pip install 'taskctl\[ros\]'"):
        read_rosbag(tmp_path / "trip.bag")


def test_sensor_logger_messages(tmp_path: Path, sim) -> None:
    rec = sim.recording
    gravity = rec.accel  # the simulated device is not accelerating: all of f is gravity
    entries = []
    for i in range(len(rec)):
        entries.append(_entry("gyroscope", rec.t[i], **dict(zip("xyz", rec.gyro[i], strict=True))))
        entries.append(_entry("accelerometer", rec.t[i], x=0.0, y=0.0, z=0.0))
        entries.append(_entry("gravity", rec.t[i], **dict(zip("xyz", gravity[i], strict=True))))
        entries.append(
            _entry("orientation", rec.t[i], **dict(zip(("qw", "qx", "qy", "qz"), sim.quat[i], strict=True)))
        )
    entries.append({"name": "gyroscope", "time": int(1.7e18), "values": {"x": 1.0}})  # malformed
    messages = [
        {"messageId": 1, "sessionId": "s", "deviceId": "d", "payload": entries[len(entries) // 2 :]},
        {"messageId": 0, "sessionId": "s", "deviceId": "d", "payload": entries[: len(entries) // 2]},
    ]  # arrive out of order
    path = tmp_path / "push.json"
    path.write_text(json.dumps(messages))
    recording = read_recording(path)
    np.testing.assert_allclose(recording.t, rec.t, atol=1e-6)
    np.testing.assert_allclose(recording.accel, rec.accel, atol=1e-9)
    np.testing.assert_allclose(recording.quat, sim.quat, atol=1e-9)
    assert recording.report.dropped == {f"gyroscope:{SHAPE}": 1}


def test_sensor_logger_needs_gravity_or_total(tmp_path: Path) -> None:
    path = tmp_path / "push.json"
    path.write_text(
        json.dumps([_entry("gyroscope", 0.0, x=0, y=0, z=0), _entry("accelerometer", 0.0, x=0, y=0, z=0)])
    )
    with pytest.raises(ValueError, match="totalacceleration, or accelerometer and gravity"):
        read_sensor_logger(path)


def test_sofar_output(shared_data: Path) -> None:
    recording = read_sofar(shared_data / "sofar")
    assert len(recording) == 890 and recording.report.total_dropped == 0
    np.testing.assert_allclose(np.diff(recording.t), 0.01)
    # rest phase: clipped lin_acc + gravity back: exactly the gravity file's magnitude along the up axis
    np.testing.assert_allclose(np.linalg.norm(recording.accel[:300], axis=1), 9.870338, atol=1e-4)
    roll, pitch, yaw = Rotation.from_quat(recording.quat[0, [1, 2, 3, 0]]).as_euler("xyz", degrees=True)
    np.testing.assert_allclose([roll, pitch, yaw], [0.68867, -1.45741, -11.60216], atol=1e-4)


def test_dispatch_errors(tmp_path: Path) -> None:
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(ValueError, match="unsupported"):
        read_recording(tmp_path / "x.txt")
    with pytest.raises(ValueError, match="no such file"):
        read_recording(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="neither a ROS 2 bag"):
        read_recording(tmp_path)
