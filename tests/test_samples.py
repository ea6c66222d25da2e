"""Sample validation: every bad sample is rejected with its reason; Recording drops and counts rows."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimators.samples import (
    DUPLICATE_TIME,
    NON_FINITE,
    OUT_OF_RANGE,
    SHAPE,
    TIME_BACKWARDS,
    ImuSample,
    Recording,
    SampleValidator,
)

G = np.array([0.0, 0.0, 9.81])


def sample(t: float = 0.0, **changes: object) -> ImuSample:
    fields = {"t": t, "gyro": np.zeros(3), "accel": G, "quat": None, "mag": None} | changes
    return ImuSample(**fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("bad", "reason"),
    [
        (sample(gyro=np.zeros(2)), SHAPE),
        (sample(accel="abc"), SHAPE),
        (sample(quat=np.ones(3)), SHAPE),
        (sample(t=np.zeros(2)), SHAPE),
        (object(), SHAPE),
        (sample(gyro=np.array([np.nan, 0, 0])), NON_FINITE),
        (sample(t=float("inf")), NON_FINITE),
        (sample(mag=np.array([0, np.inf, 0])), NON_FINITE),
        (sample(accel=np.array([1e6, 0, 0])), OUT_OF_RANGE),
        (sample(gyro=np.array([0, 0, 100.0])), OUT_OF_RANGE),
        (sample(quat=np.array([2.0, 0, 0, 0])), OUT_OF_RANGE),
    ],
)
def test_bad_content_is_named(bad: object, reason: str) -> None:
    assert SampleValidator().check(bad) == reason


def test_time_order() -> None:
    validator = SampleValidator()
    assert validator.check(sample(1.0)) is None
    assert validator.check(sample(1.0)) == DUPLICATE_TIME
    assert validator.check(sample(0.5)) == TIME_BACKWARDS
    assert validator.check(sample(1.01, quat=np.array([1.0, 0, 0, 0]))) is None
    assert validator.last_t == 1.01


def test_recording_drops_and_counts_every_bad_row() -> None:
    t = np.array([0.0, 0.1, 0.1, 0.05, 0.2, 0.3, 0.4])
    gyro = np.zeros((7, 3))
    accel = np.tile(G, (7, 1))
    gyro[4, 0] = np.nan
    accel[5, 2] = 1e5
    recording = Recording.from_arrays("test", t, gyro, accel)
    np.testing.assert_array_equal(recording.t, [0.0, 0.1, 0.4])
    np.testing.assert_array_equal(recording.index, [0, 1, 6])
    assert recording.report.dropped == {DUPLICATE_TIME: 1, TIME_BACKWARDS: 1, NON_FINITE: 1, OUT_OF_RANGE: 1}
    assert recording.report.accepted == 3 and recording.report.total_dropped == 4
    assert "3 samples kept, 4 dropped" in str(recording.report)
    window = recording.window(1, 3)
    np.testing.assert_array_equal(window.t, [0.1, 0.4])
    assert [s.t for s in recording.samples()] == [0.0, 0.1, 0.4]


def test_recording_rejects_inconsistent_or_empty_input() -> None:
    with pytest.raises(ValueError, match="gyro has shape"):
        Recording.from_arrays("x", np.zeros(3), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="no valid samples"):
        Recording.from_arrays("x", np.full(2, np.nan), np.zeros((2, 3)), np.zeros((2, 3)))


@settings(max_examples=200)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=1, max_size=40))
def test_kept_times_strictly_increase_and_counts_add_up(times: list[float]) -> None:
    n = len(times)
    try:
        recording = Recording.from_arrays("fuzz", np.array(times), np.zeros((n, 3)), np.tile(G, (n, 1)))
    except ValueError:
        assert not np.isfinite(times).any()
        return
    assert np.all(np.diff(recording.t) > 0)
    assert recording.report.accepted + recording.report.total_dropped == n
