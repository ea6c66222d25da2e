"""IMU samples, whole recordings, and the validation every reader and the pipeline share.

Conventions: time ``t`` in seconds from a monotonic clock; ``gyro`` (3,) in rad/s and ``accel`` (3,) the
specific force including gravity in m/s² (≈ +9.81 along the sensor's up axis when still), both in the sensor
frame; ``mag`` (3,) in any unit (µT usually); ``quat`` (4,) the device's own orientation estimate, unit,
``(w, x, y, z)``, sensor→world.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

# Rejection reasons (the keys of ReadReport.dropped and Pipeline.rejected).
SHAPE = "wrong_shape"
NON_FINITE = "non_finite"
OUT_OF_RANGE = "out_of_range"
TIME_BACKWARDS = "time_backwards"
DUPLICATE_TIME = "duplicate_time"


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading (see the module docstring for units and frames). Not validated on construction: a
    :class:`SampleValidator` decides whether a sample is usable, so that bad input is counted, not raised."""

    t: float
    gyro: np.ndarray
    accel: np.ndarray
    quat: np.ndarray | None = None
    mag: np.ndarray | None = None


@dataclass
class ReadReport:
    """What a reader or the pipeline kept and what it dropped, with a count per reason."""

    source: str
    accepted: int = 0
    dropped: Counter = field(default_factory=Counter)

    @property
    def total_dropped(self) -> int:
        return sum(self.dropped.values())

    def __str__(self) -> str:
        reasons = ", ".join(f"{k}: {v}" for k, v in sorted(self.dropped.items())) or "none"
        return f"{self.source}: {self.accepted} samples kept, {self.total_dropped} dropped ({reasons})"


@dataclass(frozen=True)
class SensorLimits:
    """Plausibility limits of a reading; beyond them a sample is rejected as out of range.

    Defaults are above any consumer IMU's full scale: 35 rad/s (≈ 2000 °/s) and 160 m/s² (≈ 16 g).
    """

    max_gyro: float = 35.0
    max_accel: float = 160.0
    max_mag: float = 1e4


class SampleValidator:
    """Checks samples one at a time against shape, finiteness, range and strictly increasing time.

    ``check`` returns None for a good sample (and remembers its time) or the rejection reason.
    """

    def __init__(self, limits: SensorLimits | None = None) -> None:
        self.limits = limits or SensorLimits()
        self.last_t = -np.inf

    def check(self, sample: object) -> str | None:
        reason = self._content_problem(sample, self.limits)
        if reason is not None:
            return reason
        t = float(sample.t)  # type: ignore[attr-defined]
        if t == self.last_t:
            return DUPLICATE_TIME
        if t < self.last_t:
            return TIME_BACKWARDS
        self.last_t = t
        return None

    @staticmethod
    def _content_problem(sample: object, limits: SensorLimits) -> str | None:
        try:
            t = np.asarray(sample.t, dtype=float)  # type: ignore[attr-defined]
            rows = {
                name: None if value is None else np.asarray(value, dtype=float)[None]
                for name, value in (
                    ("gyro", sample.gyro),  # type: ignore[attr-defined]
                    ("accel", sample.accel),  # type: ignore[attr-defined]
                    ("mag", sample.mag),  # type: ignore[attr-defined]
                    ("quat", sample.quat),  # type: ignore[attr-defined]
                )
            }
        except (AttributeError, TypeError, ValueError):
            return SHAPE
        widths = {"gyro": 3, "accel": 3, "mag": 3, "quat": 4}
        if t.shape != () or rows["gyro"] is None or rows["accel"] is None:
            return SHAPE
        if any(v is not None and v.shape != (1, widths[k]) for k, v in rows.items()):
            return SHAPE
        return row_problems(t[None], rows, limits)[0]


@dataclass(frozen=True)
class Recording:
    """A validated recording as arrays: ``t`` (N,), ``gyro``/``accel`` (N, 3), optional ``mag`` (N, 3) and
    ``quat`` (N, 4); ``report`` tells what the reader dropped and ``index`` (N,) the source row of each kept
    sample. Build it with :meth:`from_arrays`."""

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray | None
    quat: np.ndarray | None
    report: ReadReport
    index: np.ndarray

    @classmethod
    def from_arrays(
        cls,
        source: str,
        t: np.ndarray,
        gyro: np.ndarray,
        accel: np.ndarray,
        mag: np.ndarray | None = None,
        quat: np.ndarray | None = None,
        limits: SensorLimits | None = None,
    ) -> Recording:
        """Validate arrays row by row (vectorised) and keep the good rows; every dropped row is counted.

        Raises:
            ValueError: on inconsistent shapes or when no valid sample remains.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        columns = {"gyro": (gyro, 3), "accel": (accel, 3), "mag": (mag, 3), "quat": (quat, 4)}
        arrays: dict[str, np.ndarray | None] = {}
        for name, (values, width) in columns.items():
            if values is None:
                arrays[name] = None
                continue
            values = np.asarray(values, dtype=float)
            if values.shape != (t.size, width):
                raise ValueError(f"{source}: {name} has shape {values.shape}, expected ({t.size}, {width})")
            arrays[name] = values
        keep, report = _validate_rows(source, t, arrays, limits or SensorLimits())
        if not keep.any():
            raise ValueError(f"{source}: no valid samples ({report})")
        kept = {k: (None if v is None else np.ascontiguousarray(v[keep])) for k, v in arrays.items()}
        if kept["quat"] is not None:
            kept["quat"] = kept["quat"] / np.linalg.norm(kept["quat"], axis=1, keepdims=True)
        return cls(t=t[keep], report=report, index=np.flatnonzero(keep), **kept)  # type: ignore[arg-type]

    def __len__(self) -> int:
        return self.t.size

    @property
    def sample_period(self) -> float:
        """Median time between samples [s] (the nominal rate for filters that need one)."""
        return float(np.median(np.diff(self.t))) if self.t.size > 1 else 0.01

    def samples(self) -> Iterator[ImuSample]:
        """The recording as a stream of :class:`ImuSample`."""
        for i in range(self.t.size):
            yield ImuSample(
                t=float(self.t[i]),
                gyro=self.gyro[i],
                accel=self.accel[i],
                quat=None if self.quat is None else self.quat[i],
                mag=None if self.mag is None else self.mag[i],
            )

    def window(self, start: int, stop: int) -> Recording:
        """Rows ``start:stop`` as a new recording (same report)."""
        part = slice(start, stop)
        return Recording(
            t=self.t[part],
            gyro=self.gyro[part],
            accel=self.accel[part],
            mag=None if self.mag is None else self.mag[part],
            quat=None if self.quat is None else self.quat[part],
            report=self.report,
            index=self.index[part],
        )


def row_problems(t: np.ndarray, rows: dict[str, np.ndarray | None], limits: SensorLimits) -> list[str | None]:
    """The content problem of each row (non-finite, out of range) or None; ``rows`` maps gyro, accel and the
    optional mag, quat to (N, k) arrays. Time order is not checked here."""
    finite = np.isfinite(t)
    for values in rows.values():
        if values is not None:
            finite &= np.isfinite(values).all(axis=1)
    with np.errstate(invalid="ignore"):
        in_range = np.abs(rows["gyro"]).max(axis=1) <= limits.max_gyro  # type: ignore[arg-type]
        in_range &= np.abs(rows["accel"]).max(axis=1) <= limits.max_accel  # type: ignore[arg-type]
        if rows["mag"] is not None:
            in_range &= np.abs(rows["mag"]).max(axis=1) <= limits.max_mag
        if rows["quat"] is not None:
            in_range &= np.abs(np.linalg.norm(rows["quat"], axis=1) - 1.0) <= 0.1
    good = finite & in_range
    return [None if g else (OUT_OF_RANGE if f else NON_FINITE) for f, g in zip(finite, good, strict=True)]


def _validate_rows(
    source: str, t: np.ndarray, arrays: dict[str, np.ndarray | None], limits: SensorLimits
) -> tuple[np.ndarray, ReadReport]:
    report = ReadReport(source)
    problems = row_problems(t, arrays, limits)
    usable = np.array([p is None for p in problems], dtype=bool)
    report.dropped.update(p for p in problems if p is not None)
    # A row is out of order when its time is not above every earlier usable time; dropped rows never raise
    # that maximum, so a running maximum over the usable rows is exact.
    usable_t = np.where(usable, t, -np.inf)
    previous_max = np.concatenate([[-np.inf], np.maximum.accumulate(usable_t)[:-1]])
    duplicate = usable & (t == previous_max)
    backwards = usable & (t < previous_max)
    report.dropped.update({DUPLICATE_TIME: int(duplicate.sum()), TIME_BACKWARDS: int(backwards.sum())})
    report.dropped = Counter({k: v for k, v in report.dropped.items() if v})
    keep = usable & ~duplicate & ~backwards
    report.accepted = int(keep.sum())
    return keep, report
