"""The phone socket protocol: decoding, rejection reasons, the axis mapping, clock sync, the rate cap."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from taskctl.teleop.phone.protocol import (
    MALFORMED,
    MAX_MESSAGE_BYTES,
    NON_FINITE,
    TOO_LARGE,
    UNKNOWN,
    WRONG_TYPE,
    ClockSync,
    ProtocolError,
    RateCap,
    imu_sample,
    parse,
    pose_sample,
)


def test_an_imu_row_becomes_a_sample_in_project_units_and_axes() -> None:
    # Chrome, Firefox and iOS Safari: alpha about device x, beta about y, gamma about z (w3c #44), deg/s.
    row = [1500.0, 0.1, 0.2, 9.8, 5.7, 11.5, 28.6, 0.9, 0.1, 0.2, 0.3, 1]
    parsed = parse(json.dumps({"type": "imu", "s": [row]}))
    tp, values, hold = parsed.rows[0]
    assert tp == 1.5 and hold
    sample = imu_sample(10.0, values)
    np.testing.assert_allclose(sample.gyro, np.radians([5.7, 11.5, 28.6]))
    np.testing.assert_allclose(sample.gyro[2], 0.5, atol=1e-3)  # measured: z 0.5 rad/s = gamma 28.6
    np.testing.assert_array_equal(sample.accel, [0.1, 0.2, 9.8])
    np.testing.assert_array_equal(sample.quat, [0.9, 0.1, 0.2, 0.3])
    assert imu_sample(0.0, parse(json.dumps({"type": "imu", "s": [row[:7] + [0]]})).rows[0][1]).quat is None


def test_a_pose_row_is_reordered_to_wxyz() -> None:
    parsed = parse(json.dumps({"type": "pose", "s": [[10, 1, 2, 3, 0.1, 0.2, 0.3, 0.9, 0]]}))
    sample = pose_sample(0.01, parsed.rows[0][1])
    np.testing.assert_array_equal(sample.position, [1, 2, 3])
    np.testing.assert_array_equal(sample.quat, [0.9, 0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("{not json", MALFORMED),
        ("[1, 2]", WRONG_TYPE),
        ('{"type": 3}', WRONG_TYPE),
        ('{"type": "teleport"}', UNKNOWN),
        ('{"type": "imu", "s": []}', WRONG_TYPE),
        ('{"type": "imu", "s": [[1, 2, 3]]}', WRONG_TYPE),
        ('{"type": "imu", "s": [[1, 0, 0, 9.8, 0, 0, "0", 0]]}', WRONG_TYPE),
        ('{"type": "imu", "s": [[1, 0, 0, 9.8, 0, 0, true, 0]]}', WRONG_TYPE),
        ('{"type": "imu", "s": [[1, 0, 0, NaN, 0, 0, 0, 0]]}', NON_FINITE),
        ('{"type": "imu", "s": [[1, 0, 0, Infinity, 0, 0, 0, 0]]}', NON_FINITE),
        ('{"type": "imu", "s": [[1, 0, 0, 9.8, 0, 0, 0, 2]]}', WRONG_TYPE),
        ('{"type": "cmd", "cmd": "exit"}', WRONG_TYPE),
        ('{"type": "pong", "ts": "x", "tp": 1}', WRONG_TYPE),
        ("x" * (MAX_MESSAGE_BYTES + 1), TOO_LARGE),
    ],
)
def test_bad_messages_are_rejected_with_their_reason(text: str, reason: str) -> None:
    with pytest.raises(ProtocolError) as info:
        parse(text)
    assert info.value.reason == reason


def test_commands_map_to_session_commands() -> None:
    assert parse('{"type": "cmd", "cmd": "calibrate"}').command == "calibration"
    assert parse('{"type": "cmd", "cmd": "pause"}').command == "pause"


@given(st.text(max_size=300) | st.binary(max_size=300))
def test_any_input_is_decoded_or_rejected_with_a_reason(text: str | bytes) -> None:
    try:
        parsed = parse(text)
    except ProtocolError as exc:
        assert exc.reason
        return
    for _, values, _ in parsed.rows:
        assert np.isfinite(values).all()


def test_clock_sync_takes_the_fastest_round_trip() -> None:
    clock = ClockSync()
    assert clock.to_server(1.0, arrival=101.0) == 101.0  # before any pong: the first arrival
    true_offset = 50.0
    for ts, up, down in ((200.0, 0.004, 0.010), (201.0, 0.001, 0.001), (202.0, 0.020, 0.002)):
        tp = ts + up - true_offset
        clock.pong(ts, tp, ts + up + down)
    assert math.isclose(clock.offset, true_offset, abs_tol=0.001)  # the 2 ms round trip's error ≤ 1 ms
    assert math.isclose(clock.rtt, 0.022)
    assert clock.to_server(160.0, arrival=210.02) == pytest.approx(210.0, abs=0.001)
    assert clock.to_server(170.0, arrival=210.0) == 210.0  # never in the future
    clock.pong(300.0, 0.0, 299.0)  # a negative round trip is ignored
    assert math.isclose(clock.offset, true_offset, abs_tol=0.001)


def test_rate_cap_allows_bursts_then_the_rate() -> None:
    cap = RateCap(rate=100.0, burst=10.0)
    assert sum(cap.allow(0.0) for _ in range(20)) == 10
    assert sum(cap.allow(0.1) for _ in range(20)) == 10  # 0.1 s refilled 10 tokens
    assert not cap.allow(0.1)
