"""Sensor Logger's HTTP push (``POST /push``) as a live source: JSON batches ``{messageId, sessionId,
deviceId, payload: [{name, time (UTC ns), values}]}`` decoded with ``estimators.readers``' Sensor Logger
functions, merged into per-sensor buffers (so batches may arrive out of order: times are sorted, duplicates
dropped), aligned on the gyro's time base and pushed to the link as samples on the server clock.

Frames: the Android convention (specific force ≈ +9.81 m/s² up at rest) is the project's. iOS gives the
opposite sign unless "Standardise Units & Frames" is on; when the orientation is streamed, the sign is
checked against it (the specific force must point along the device's up axis) and flipped if needed.
Sensor Logger has no hold button: the session's ``clutch on|off`` command sets the hold of its rows.
"""

from __future__ import annotations

import json
from collections import deque

import numpy as np

from estimators import ImuSample
from estimators.readers import align_sensor_logger, sensor_logger_streams
from estimators.rotations import quat_to_matrix
from taskctl.teleop.phone.link import PhoneLink
from taskctl.teleop.phone.protocol import MALFORMED, WRONG_TYPE, ClockSync, ProtocolError

DUPLICATE_MESSAGE = "duplicate_message"
LATE = "late_or_duplicate_sample"


class SensorLoggerPush:
    """Turns pushed documents into samples on ``link`` (call it with the body and its arrival time [s]).

    Args:
        link: where the samples go (its ``hold`` is the hold state of every row).
        window: how much of each sensor's stream is kept for alignment [s].
    """

    def __init__(self, link: PhoneLink, window: float = 2.0) -> None:
        self.link = link
        self.window_ns = window * 1e9
        self.clock = ClockSync()
        self.flip: bool | None = None
        self._buffers: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._seen: deque = deque(maxlen=4096)
        self._last_ns = -np.inf
        self._last_t = -np.inf

    def __call__(self, body: bytes, arrival: float) -> int:
        try:
            document = json.loads(body)
        except (ValueError, UnicodeDecodeError):
            raise ProtocolError(MALFORMED) from None
        messages = document if isinstance(document, list) else [document]
        fresh = []
        for message in messages:
            key = (message.get("sessionId"), message.get("messageId")) if isinstance(message, dict) else None
            if key is not None and key[1] is not None and key in self._seen:
                self.link.drops[DUPLICATE_MESSAGE] += 1
                continue
            self._seen.append(key)
            fresh.append(message)
        if not fresh:
            return 0
        try:
            streams, counts = sensor_logger_streams(fresh)
        except (ValueError, TypeError, AttributeError, KeyError) as exc:
            raise ProtocolError(WRONG_TYPE, f"not a Sensor Logger push: {exc}") from None
        for reason, n in counts.items():
            self.link.drops[f"sensorlogger_{reason}"] += n
        if "gyroscope" in streams:
            self.link.drops[LATE] += int((streams["gyroscope"][0] <= self._last_ns).sum())
        self._merge(streams)
        try:
            t_ns, gyro, accel, _, quat, _ = align_sensor_logger(self._buffers)
        except ValueError:
            return 0  # not every sensor has arrived yet
        new = t_ns > self._last_ns
        if not new.any():
            return 0
        t_ns, gyro, accel = t_ns[new], gyro[new], accel[new]
        quat = None if quat is None else quat[new]
        if self.flip is None and quat is not None:
            up = np.array([quat_to_matrix(q)[2] for q in quat])  # the world's up axis in the device frame
            self.flip = bool(np.mean(np.sum(accel * up, axis=1)) < 0)
        if self.flip:
            accel = -accel
        self.clock.to_server(t_ns[-1] * 1e-9, arrival)  # the first batch's newest sample sets the offset
        for k in range(t_ns.size):
            t = max(self.clock.to_server(t_ns[k] * 1e-9, arrival), self._last_t + 1e-6)
            self._last_t = t
            sample = ImuSample(t, gyro[k], accel[k], None if quat is None else quat[k])
            self.link.push(sample, self.link.hold, arrival)
        self._last_ns = t_ns[-1]
        self.link.set_connected(True)
        return int(t_ns.size)

    def _merge(self, streams: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        for name, (t, values) in streams.items():
            if name in self._buffers:
                t = np.concatenate([self._buffers[name][0], t])
                values = np.concatenate([self._buffers[name][1], values])
            t, first = np.unique(t, return_index=True)  # sorted, one row per time
            values = values[first]
            keep = t >= t[-1] - self.window_ns
            self._buffers[name] = (t[keep], values[keep])
