"""The page's socket protocol: parsing and validating messages, the page-clock → server-clock mapping, the
per-client rate cap. Everything here is pure (no I/O) so that it is unit-tested without a browser.

Page → server (JSON text frames):

* ``{"type": "imu", "s": [row, …]}``, ``row = [t_ms, ax, ay, az, alpha, beta, gamma, (qw..qz), hold]``:
  ``t_ms`` the event's ``timeStamp`` (page clock, ms), ``a*`` ``accelerationIncludingGravity`` (m/s², device
  frame), ``alpha, beta, gamma`` ``rotationRate`` (deg/s), the optional device→earth quaternion, ``hold`` 0/1.
* ``{"type": "pose", "s": [[t_ms, px, py, pz, qx, qy, qz, qw, hold], …]}``: WebXR viewer poses (m, xyzw).
* ``{"type": "cmd", "cmd": "start" | "pause" | "stop" | "calibrate"}``.
* ``{"type": "pong", "ts": s, "tp": ms}``: the answer to a ping (server time ``ts``, page time ``tp``).

Server → page: ``{"type": "ping", "ts": s}`` and ``{"type": "status", …}``.

Axis mapping of ``rotationRate``: Chrome (Android and desktop), Firefox and Safari on iOS all report
``alpha`` = rate about the device x axis, ``beta`` about y, ``gamma`` about z (w3c/deviceorientation
issue #44; the specification was changed to match in PR #43). Measured here: Chromium 156's emulated
gyroscope of 0.5 rad/s about z arrives as ``gamma`` = 28.6 deg/s. So ``gyro = radians([alpha, beta, gamma])``.
"""

from __future__ import annotations

import json
import math
from collections import Counter, deque
from dataclasses import dataclass

import numpy as np

from estimators import ImuSample

MAX_MESSAGE_BYTES = 64 * 1024
MAX_ROWS = 256  # rows per message (a 15 ms batch holds 1–10)
COMMANDS = {"start": "start", "pause": "pause", "stop": "stop", "calibrate": "calibration"}

# Rejection reasons (counted per client and in total).
MALFORMED = "malformed_json"
WRONG_TYPE = "wrong_type"
NON_FINITE = "non_finite"
TIME_BACKWARDS = "time_backwards"
TOO_LARGE = "too_large"
RATE_LIMITED = "rate_limited"
NOT_OPERATOR = "not_operator"
UNKNOWN = "unknown_type"


@dataclass(frozen=True)
class PoseSample:
    """A WebXR viewer pose: time [s, server clock], position (3,) [m] and orientation ``(w, x, y, z)`` in
    WebXR's reference space (right-handed, y up)."""

    t: float
    position: np.ndarray
    quat: np.ndarray


@dataclass(frozen=True)
class Parsed:
    """One decoded message: its type and content; ``rows`` are (page time [s], values (k,), hold)."""

    kind: str
    rows: tuple[tuple[float, np.ndarray, bool], ...] = ()
    command: str = ""
    ts: float = 0.0
    tp: float = 0.0


class ProtocolError(ValueError):
    """A message that is dropped; ``reason`` is its counter key."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(detail or reason)
        self.reason = reason


def _number(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProtocolError(WRONG_TYPE, f"not a number: {value!r}")
    return float(value)


def parse(text: str | bytes) -> Parsed:
    """Decode and type-check one message (not its time order); raises ``ProtocolError``."""
    if len(text) > MAX_MESSAGE_BYTES:
        raise ProtocolError(TOO_LARGE)
    try:
        message = json.loads(text)
    except (ValueError, UnicodeDecodeError):
        raise ProtocolError(MALFORMED) from None
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        raise ProtocolError(WRONG_TYPE, "a message is an object with a string 'type'")
    kind = message["type"]
    if kind in ("imu", "pose"):
        rows = message.get("s")
        if not isinstance(rows, list) or not 0 < len(rows) <= MAX_ROWS:
            raise ProtocolError(WRONG_TYPE, f"'s' must be a list of 1..{MAX_ROWS} rows")
        widths = (8, 12) if kind == "imu" else (9,)
        decoded = []
        for row in rows:
            if not isinstance(row, list) or len(row) not in widths:
                raise ProtocolError(WRONG_TYPE, f"a {kind} row has {' or '.join(map(str, widths))} numbers")
            values = np.array([_number(v) for v in row])
            if not np.isfinite(values).all():
                raise ProtocolError(NON_FINITE)
            if values[-1] not in (0.0, 1.0):
                raise ProtocolError(WRONG_TYPE, "hold must be 0 or 1")
            decoded.append((values[0] / 1000.0, values[1:-1], bool(values[-1])))
        return Parsed(kind, rows=tuple(decoded))
    if kind == "cmd":
        if message.get("cmd") not in COMMANDS:
            raise ProtocolError(WRONG_TYPE, f"cmd must be one of {sorted(COMMANDS)}")
        return Parsed(kind, command=COMMANDS[message["cmd"]])
    if kind == "pong":
        ts, tp = _number(message.get("ts")), _number(message.get("tp"))
        if not (math.isfinite(ts) and math.isfinite(tp)):
            raise ProtocolError(NON_FINITE)
        return Parsed(kind, ts=ts, tp=tp / 1000.0)
    raise ProtocolError(UNKNOWN, f"unknown message type {kind!r}")


def imu_sample(t: float, values: np.ndarray) -> ImuSample:
    """An ``ImuSample`` from an imu row's values (after the time; see the module docstring for the axes)."""
    quat = values[6:10] if values.size == 10 else None
    return ImuSample(t=t, gyro=np.radians(values[3:6]), accel=values[0:3].copy(), quat=quat)


def pose_sample(t: float, values: np.ndarray) -> PoseSample:
    """A ``PoseSample`` from a pose row's values (WebXR's ``x, y, z, w`` order made ``w, x, y, z``)."""
    return PoseSample(t=t, position=values[0:3].copy(), quat=values[[6, 3, 4, 5]])


class ClockSync:
    """Maps page time onto the server's monotonic clock [s].

    Each ping/pong gives ``offset = (ts + tr)/2 − tp`` with error at most half its round trip; the offset of
    the fastest of the last ``window`` round trips is used. Before the first pong the offset is taken from
    the first batch's arrival (samples then look zero-latency). Mapped times never lie in the future.
    """

    def __init__(self, window: int = 32) -> None:
        self._pongs: deque[tuple[float, float]] = deque(maxlen=window)  # (rtt, offset)
        self.offset: float | None = None
        self.rtt: float | None = None

    def pong(self, ts: float, tp: float, tr: float) -> None:
        """Record a round trip: sent at ``ts``, answered at page time ``tp``, received at ``tr`` [s]."""
        rtt = tr - ts
        if not 0.0 <= rtt < 10.0:
            return
        self.rtt = rtt
        self._pongs.append((rtt, 0.5 * (ts + tr) - tp))
        self.offset = min(self._pongs)[1]

    def to_server(self, tp: float, arrival: float) -> float:
        """Server time of page time ``tp`` [s] for a message that arrived at ``arrival`` [s]."""
        if self.offset is None:
            self.offset = arrival - tp
        return min(tp + self.offset, arrival)


class RateCap:
    """A token bucket: at most ``rate`` messages a second on average, bursts of ``burst``."""

    def __init__(self, rate: float = 250.0, burst: float = 500.0) -> None:
        self.rate, self.burst = rate, burst
        self._tokens = burst
        self._last: float | None = None

    def allow(self, now: float) -> bool:
        if self._last is not None:
            self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
        self._last = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


class Drops(Counter):
    """Dropped messages or rows per reason."""

    def summary(self) -> str:
        return ", ".join(f"{k}: {v}" for k, v in sorted(self.items()) if v) or "none"
