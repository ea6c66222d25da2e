"""Readers that turn IMU recordings into validated :class:`~estimators.samples.Recording` objects.

Formats: the project's IMU CSV, BROAD HDF5 trials, ROS 1/2 bags with ``sensor_msgs/Imu`` (via
``rosbags``), Sensor Logger JSON batches, and the 2020 system's output CSVs. Every reader raises
``ValueError`` with a clear message on missing columns/fields and counts dropped rows (non-finite, out of
range, time backwards, duplicated) in the recording's :class:`~estimators.samples.ReadReport`.
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from estimators.samples import SHAPE, TIME_BACKWARDS, Recording

CSV_REQUIRED = ("t", "gx", "gy", "gz", "ax", "ay", "az")
CSV_MAG = ("mx", "my", "mz")
CSV_QUAT = ("qw", "qx", "qy", "qz")
STANDARD_GRAVITY = 9.80665  # m/s²


def read_imu_csv(path: str | Path) -> Recording:
    """The project's IMU CSV: header ``t,gx,gy,gz,ax,ay,az`` then optional ``mx,my,mz`` and ``qw,qx,qy,qz``
    (any column order; a group is used only when complete). Rows with the wrong number of fields are
    dropped as ``wrong_shape``; unparsable numbers count as non-finite."""
    path = Path(path)
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise ValueError(f"{path}: empty file (a header {','.join(CSV_REQUIRED)} is required)")
    header = [name.strip() for name in rows[0]]
    missing = [name for name in CSV_REQUIRED if name not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)} (header is {','.join(header)})")
    body = [row for row in rows[1:] if row]
    good = [row for row in body if len(row) == len(header)]
    table = np.array([[_to_float(v) for v in row] for row in good], dtype=float)
    table = table.reshape(len(good), len(header))
    column = {name: table[:, i] for i, name in enumerate(header)}

    def group(names: tuple[str, ...]) -> np.ndarray | None:
        return np.column_stack([column[n] for n in names]) if all(n in column for n in names) else None

    recording = Recording.from_arrays(
        str(path),
        column["t"],
        group(("gx", "gy", "gz")),
        group(("ax", "ay", "az")),
        mag=group(CSV_MAG),
        quat=group(CSV_QUAT),
    )
    _count(recording, SHAPE, len(body) - len(good))
    return recording


def write_imu_csv(path: str | Path, recording: Recording) -> None:
    """Write a recording in the project's IMU CSV format (inverse of :func:`read_imu_csv`)."""
    names = list(CSV_REQUIRED)
    blocks = [recording.t[:, None], recording.gyro, recording.accel]
    if recording.mag is not None:
        names += CSV_MAG
        blocks.append(recording.mag)
    if recording.quat is not None:
        names += CSV_QUAT
        blocks.append(recording.quat)
    np.savetxt(path, np.hstack(blocks), delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def _to_float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return float("nan")


def _count(recording: Recording, reason: str, n: int) -> None:
    if n:
        recording.report.dropped[reason] += n


@dataclass(frozen=True)
class BroadTrial:
    """One BROAD trial: the IMU recording plus the optical ground truth on the kept rows.

    Attributes:
        name: trial name (the file stem).
        recording: IMU data; ``t = row / sampling_rate`` [s]; ``mag`` in µT.
        opt_quat: (N, 4) optical orientation, IMU→ENU, ``(w, x, y, z)``; NaN where the markers dropped out.
        opt_pos: (N, 3) optical position [m] in the ENU reference frame.
        movement: (N,) bool, the samples the BROAD metric scores.
    """

    name: str
    recording: Recording
    opt_quat: np.ndarray
    opt_pos: np.ndarray
    movement: np.ndarray


BROAD_KEYS = ("imu_gyr", "imu_acc", "imu_mag", "opt_quat", "opt_pos", "movement")


def read_broad(path: str | Path, stop: int | None = None) -> BroadTrial:
    """Read a BROAD HDF5 trial (optionally only its first ``stop`` rows, to keep tests fast)."""
    import h5py

    path = Path(path)
    with h5py.File(path, "r") as handle:
        missing = [key for key in BROAD_KEYS if key not in handle]
        if missing:
            raise ValueError(f"{path}: not a BROAD trial, missing dataset(s) {', '.join(missing)}")
        rate = float(np.asarray(handle.attrs.get("sampling_rate", 285.714285714)))
        data = {key: np.asarray(handle[key][:stop]) for key in BROAD_KEYS}
    t = np.arange(data["imu_gyr"].shape[0]) / rate
    recording = Recording.from_arrays(str(path), t, data["imu_gyr"], data["imu_acc"], mag=data["imu_mag"])
    kept = recording.index
    return BroadTrial(
        name=path.stem,
        recording=recording,
        opt_quat=data["opt_quat"][kept].astype(float),
        opt_pos=data["opt_pos"][kept].astype(float),
        movement=data["movement"][kept].astype(bool).reshape(-1),
    )


IMU_MSGTYPE = "sensor_msgs/msg/Imu"


def read_rosbag(path: str | Path, topic: str | None = None) -> Recording:
    """Read ``sensor_msgs/Imu`` messages from a ROS 1 ``.bag`` or a ROS 2 bag folder (``ros`` extra).

    Time is the message header stamp. The orientation is used when the message provides one (covariance[0] is
    not −1 and the quaternion is not all zeros); ROS order ``(x, y, z, w)`` is converted to ``(w, x, y, z)``.
    """
    path = Path(path)
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ModuleNotFoundError:
        raise ValueError(f"{path}: reading ROS bags needs rosbags: pip install 'taskctl[ros]'") from None
    bag = path.parent if path.suffix in (".db3", ".mcap") else path
    store = Stores.ROS1_NOETIC if bag.suffix == ".bag" else Stores.ROS2_HUMBLE
    with AnyReader([bag], default_typestore=get_typestore(store)) as reader:
        connections = [c for c in reader.connections if c.msgtype == IMU_MSGTYPE]
        topics = sorted({c.topic for c in connections})
        if topic is None and len(topics) > 1:
            raise ValueError(f"{bag}: several Imu topics {topics}; choose one")
        if topic is not None:
            connections = [c for c in connections if c.topic == topic]
        if not connections:
            raise ValueError(f"{bag}: no {IMU_MSGTYPE} messages" + (f" on {topic}" if topic else ""))
        rows = [_imu_row(reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages(connections)]
    table = np.array(rows, dtype=float)
    quat = table[:, 7:11]
    has_quat = ~np.isnan(quat).any(axis=1)
    return Recording.from_arrays(
        str(bag), table[:, 0], table[:, 1:4], table[:, 4:7], quat=quat if has_quat.all() else None
    )


def _imu_row(msg: object) -> list[float]:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    w, a, o = msg.angular_velocity, msg.linear_acceleration, msg.orientation  # type: ignore[attr-defined]
    provided = msg.orientation_covariance[0] != -1.0 and any((o.x, o.y, o.z, o.w))  # type: ignore[attr-defined]
    quat = [o.w, o.x, o.y, o.z] if provided else [np.nan] * 4
    return [stamp.sec + 1e-9 * stamp.nanosec, w.x, w.y, w.z, a.x, a.y, a.z, *quat]


def read_sensor_logger(path: str | Path) -> Recording:
    """Read Sensor Logger JSON: one HTTP-push/MQTT message ``{"messageId", "payload": [entry…]}``, a list of
    such messages, or a flat list of entries. Entries are ``{"name", "time" (UTC ns), "values": {…}}``.

    Sensors used: ``gyroscope`` (rad/s, the time base), the specific force from ``totalacceleration`` or else
    ``accelerometer`` + ``gravity`` (Sensor Logger's calibrated ``accelerometer`` is gravity-removed; the
    Android frame convention, i.e. "Standardise Units & Frames" on iOS, is assumed), optional ``magnetometer``
    and ``orientation`` (``qw, qx, qy, qz``). Other sensors are interpolated linearly onto the gyro times (the
    orientation by nearest previous sample); gyro samples outside the accelerometer's time span are
    dropped and counted. Messages are put in ``messageId`` order (pushes may arrive out of order).
    """
    path = Path(path)
    streams, report_counts = sensor_logger_streams(json.loads(path.read_text()))
    try:
        t, gyro, accel, mag, quat, outside = align_sensor_logger(streams)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    t0 = t[0] if t.size else 0
    recording = Recording.from_arrays(str(path), (t - t0) * 1e-9, gyro, accel, mag=mag, quat=quat)
    recording.report.dropped.update(report_counts)
    _count(recording, "outside_accel_span", outside)
    return recording


def align_sensor_logger(
    streams: dict[str, tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None, int]:
    """Sensor Logger streams (see :func:`sensor_logger_streams`) on the gyro's time base: ``t`` (UTC ns),
    gyro, specific force, optional magnetometer and orientation, and how many gyro samples fell outside the
    accelerometer's time span (dropped). Raises ``ValueError`` when a needed sensor is missing."""
    if "gyroscope" not in streams:
        raise ValueError("no gyroscope entries")
    if "totalacceleration" in streams:
        t_acc, accel = streams["totalacceleration"]
    elif "accelerometer" in streams and "gravity" in streams:
        t_acc, user = streams["accelerometer"]
        accel = user + _interpolate(*streams["gravity"], t_acc)
    else:
        raise ValueError("needs totalacceleration, or accelerometer and gravity entries")
    t_gyro, gyro = streams["gyroscope"]
    inside = (t_gyro >= t_acc[0]) & (t_gyro <= t_acc[-1])
    t = t_gyro[inside]
    mag = _interpolate(*streams["magnetometer"], t) if "magnetometer" in streams else None
    quat = _previous(*streams["orientation"], t) if "orientation" in streams else None
    return t, gyro[inside], _interpolate(t_acc, accel, t), mag, quat, int((~inside).sum())


SENSOR_LOGGER_FIELDS = {
    "gyroscope": ("x", "y", "z"),
    "accelerometer": ("x", "y", "z"),
    "totalacceleration": ("x", "y", "z"),
    "gravity": ("x", "y", "z"),
    "magnetometer": ("x", "y", "z"),
    "orientation": ("qw", "qx", "qy", "qz"),
}


def sensor_logger_streams(document: object) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], Counter]:
    """Per sensor name, (time [UTC ns], values) in time order of a decoded Sensor Logger document, and the
    counts of dropped entries (``<sensor>:wrong_shape``, ``<sensor>:time_backwards``, duplicates included).
    Raises ``ValueError`` when the document is not Sensor Logger JSON."""
    messages = document if isinstance(document, list) else [document]
    if messages and all(isinstance(m, dict) and "payload" in m for m in messages):
        messages = sorted(messages, key=lambda m: m.get("messageId", 0))
        entries = [entry for m in messages for entry in m["payload"]]
    elif all(isinstance(m, dict) and "name" in m for m in messages):
        entries = messages
    else:
        raise ValueError("not Sensor Logger JSON: expected messages with 'payload' or entries with 'name'")
    counts: Counter = Counter()
    raw: dict[str, list[list[float]]] = {}
    for entry in entries:
        name = str(entry.get("name", "")).lower()
        fields = SENSOR_LOGGER_FIELDS.get(name)
        if fields is None:
            continue
        values = entry.get("values", {})
        try:
            raw.setdefault(name, []).append([float(entry["time"]), *(float(values[f]) for f in fields)])
        except (KeyError, TypeError, ValueError):
            counts[f"{name}:{SHAPE}"] += 1
    streams = {}
    for name, rows in raw.items():
        table = np.array(rows)
        increasing = table[:, 0] > np.concatenate([[-np.inf], np.maximum.accumulate(table[:-1, 0])])
        counts[f"{name}:{TIME_BACKWARDS}"] += int((~increasing).sum())
        streams[name] = (table[increasing, 0], table[increasing, 1:])
    return streams, Counter({k: v for k, v in counts.items() if v})


def _interpolate(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_src, values[:, k]) for k in range(values.shape[1])])


def _previous(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    index = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, t_src.size - 1)
    return values[index]


def read_sofar(folder: str | Path, rate: float = 100.0) -> Recording:
    """The 2020 system's output CSVs in ``folder``: ``lin_acc.csv`` (gravity-removed, clipped specific
    force, IMU frame, m/s²), ``angVel.csv`` (rad/s), ``orientation.csv`` (static-xyz Euler roll, pitch, yaw
    in degrees, sensor→world). They carry no timestamps: ``t = (index − 1) / rate`` with the assumed 100 Hz.

    The specific force is rebuilt as ``lin_acc + R(q)ᵀ·g_w`` with ``g_w`` from ``gravity.csv`` when present
    (else standard gravity on +z). This undoes the 2020 gravity removal exactly only where each axis had the
    sign of its gravity component (its per-axis magnitude bug, B2); residuals of that bug stay in the data.
    """
    folder = Path(folder)
    tables = {name: _sofar_table(folder / f"{name}.csv") for name in ("lin_acc", "angVel", "orientation")}
    n = min(len(table) for table in tables.values())
    index = tables["lin_acc"][:n, 0]
    euler = np.radians(tables["orientation"][:n, 1:])
    finite = np.isfinite(euler).all(axis=1)
    quat_xyzw = np.full((n, 4), np.nan)
    quat_xyzw[finite] = Rotation.from_euler("xyz", euler[finite]).as_quat()
    quat = quat_xyzw[:, [3, 0, 1, 2]]
    gravity_file = folder / "gravity.csv"
    g_world = np.array([0.0, 0.0, STANDARD_GRAVITY])
    if gravity_file.exists():
        g_world = _sofar_table(gravity_file)[0, 1:]
    g_sensor = np.full((n, 3), np.nan)
    g_sensor[finite] = Rotation.from_quat(quat_xyzw[finite]).inv().apply(g_world)
    return Recording.from_arrays(
        str(folder),
        (index - 1.0) / rate,
        tables["angVel"][:n, 1:],
        tables["lin_acc"][:n, 1:] + g_sensor,
        quat=quat,
    )


def _sofar_table(path: Path) -> np.ndarray:
    if not path.exists():
        raise ValueError(f"{path}: missing (the 2020 output needs lin_acc.csv, angVel.csv, orientation.csv)")
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows or [c.strip() for c in rows[0]][1:] != ["X", "Y", "Z"]:
        raise ValueError(f"{path}: expected the header ',X,Y,Z'")
    return np.array([[_to_float(v) for v in row] for row in rows[1:] if len(row) == 4], dtype=float)


def read_recording(path: str | Path) -> Recording:
    """Read any supported recording, chosen by extension: ``.csv`` project CSV, ``.hdf5``/``.h5`` BROAD,
    ``.bag`` or a ROS 2 bag folder/``.db3``/``.mcap``, ``.json`` Sensor Logger, a folder with ``lin_acc.csv``
    the 2020 output."""
    path = Path(path)
    suffix = path.suffix.lower()
    if path.is_dir():
        if (path / "lin_acc.csv").exists():
            return read_sofar(path)
        if (path / "metadata.yaml").exists():
            return read_rosbag(path)
        raise ValueError(f"{path}: folder is neither a ROS 2 bag nor the 2020 output (lin_acc.csv)")
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if suffix == ".csv":
        return read_imu_csv(path)
    if suffix in (".hdf5", ".h5"):
        return read_broad(path).recording
    if suffix in (".bag", ".db3", ".mcap"):
        return read_rosbag(path)
    if suffix == ".json":
        return read_sensor_logger(path)
    raise ValueError(f"{path}: unsupported recording format {suffix!r} (use .csv, .hdf5, .bag, .db3, .json)")
