"""Benchmark measures against closed-form oracles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.measures import command_jerk, limit_excess, motion_onset, onset_peak, tracking_lag

DT = 0.01
T = np.arange(0.0, 4.0, DT)


def _circle(t: np.ndarray) -> np.ndarray:
    return np.stack([0.2 * np.cos(t), 0.2 * np.sin(t), 0.05 * t], axis=1)


@settings(max_examples=20, deadline=None)
@given(delay_ticks=st.integers(0, 40))
def test_tracking_lag_recovers_a_pure_delay(delay_ticks: int) -> None:
    delay = delay_ticks * DT
    assert tracking_lag(T, _circle(T), _circle(T - delay)) == pytest.approx(delay)


def test_tracking_lag_is_undefined_for_a_still_reference() -> None:
    still = np.tile([0.5, 0.2, 0.1], (len(T), 1))
    assert tracking_lag(T, still, still + 1e-3) is None


def test_onset_peak_looks_only_after_the_motion_starts() -> None:
    twist = np.zeros((len(T), 6))
    twist[T >= 1.0, 0] = 0.3
    errors = np.where(T < 1.0, 5.0, 0.0) + np.where((T >= 1.2) & (T < 1.3), 2.0, 0.0)
    assert motion_onset(T, twist) == pytest.approx(1.0)
    assert onset_peak(T, errors, twist) == 2.0
    assert onset_peak(T, errors, np.zeros((len(T), 6))) is None


def test_limit_excess_is_the_worst_overshoot() -> None:
    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    inside = np.array([[0.0, 1.9], [-0.9, -2.0]])
    assert limit_excess(inside, lower, upper) == 0.0
    outside = np.array([[1.05, 0.0], [0.0, -2.2]])
    assert limit_excess(outside, lower, upper) == pytest.approx(0.2)
    assert limit_excess(np.array([[np.nan, 0.0]]), lower, upper) == np.inf


def test_command_jerk_of_a_cubic_is_constant() -> None:
    a = np.array([0.5, -2.0])
    q = T[:, None] ** 3 * a
    rms, peak = command_jerk(T, q)
    expected = 6.0 * np.linalg.norm(a)
    assert rms == pytest.approx(expected, rel=1e-6)
    assert peak == pytest.approx(expected, rel=1e-6)
    assert command_jerk(T[:3], q[:3]) == (None, None)
