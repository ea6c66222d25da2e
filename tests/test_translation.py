"""Translation Kalman filter: exact (trapezoid) integration in motion, clutch, ZUPT without back-drag, rest
bias, speed bound, leak, gaps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimators.translation import TranslationFilter


def run(kf: TranslationFilter, steps: int, accel: np.ndarray, rest: bool = False, dt: float = 0.01):
    state = kf.state
    for _ in range(steps):
        state = kf.update(dt, accel, rest)
    return state


def test_constant_acceleration_matches_closed_form() -> None:
    kf = TranslationFilter()
    kf.clutch(True)
    state = run(kf, 101, np.array([1.0, -2.0, 0.5]))  # the first moving sample starts the integration
    np.testing.assert_allclose(state.velocity, [1.0, -2.0, 0.5], rtol=1e-12)
    np.testing.assert_allclose(state.position, 0.5 * np.array([1.0, -2.0, 0.5]), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(state.covariance) >= -1e-15) and state.covariance[0, 0] > 0


def test_measured_dt_is_used() -> None:
    kf = TranslationFilter()
    kf.clutch(True)
    for dt in (0.01, 0.005, 0.02, 0.013, 0.002):
        kf.update(dt, np.array([2.0, 0, 0]), False)
    assert np.isclose(kf.state.velocity[0], 2.0 * 0.04)


@settings(max_examples=30, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1))
def test_motion_is_integrated_exactly_as_trapezoidal_double_integration(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dt = rng.uniform(0.002, 0.02, size=200)
    accel = rng.normal(scale=2.0, size=(200, 3))
    kf = TranslationFilter(max_speed=np.inf)
    kf.clutch(True)
    for k in range(200):
        position = kf.update(dt[k], accel[k], False).position
    h = dt[1:, None]
    velocity = np.vstack([np.zeros(3), np.cumsum(0.5 * (accel[1:] + accel[:-1]) * h, axis=0)])
    expected = np.sum(0.5 * (velocity[1:] + velocity[:-1]) * h, axis=0)
    np.testing.assert_allclose(position, expected, rtol=1e-9, atol=1e-12)


def test_clutch_holds_position_and_restarts_from_zero_velocity() -> None:
    kf = TranslationFilter()
    before = run(kf, 50, np.ones(3))
    np.testing.assert_array_equal(before.position, 0.0)  # not engaged: nothing moves
    kf.clutch(True)
    moved = run(kf, 50, np.ones(3))
    assert moved.position[0] > 0.1
    kf.clutch(False)
    held = run(kf, 50, np.ones(3))
    np.testing.assert_array_equal(held.position, moved.position)
    kf.clutch(True)
    np.testing.assert_array_equal(kf.state.velocity, 0.0)
    np.testing.assert_array_equal(kf.state.position, moved.position)


def test_zupt_stops_without_dragging_the_position_back() -> None:
    kf = TranslationFilter()
    kf.clutch(True)
    moving = run(kf, 200, np.array([1.0, 0.0, 0.0]))
    at_rest = run(kf, 1, np.array([0.3, 0.2, 0.0]), rest=True)  # accel not integrated at rest
    assert np.linalg.norm(at_rest.velocity) < 1e-3 * np.linalg.norm(moving.velocity)
    still = run(kf, 1000, np.array([0.3, 0.2, 0.0]), rest=True)
    assert np.linalg.norm(still.position - moving.position) < 0.02  # one step of residual motion at most
    assert np.linalg.norm(still.position - at_rest.position) < 1e-5  # 10 µm while resting


def test_rest_bias_is_estimated_disengaged_and_removed_from_the_motion() -> None:
    bias = np.array([0.05, -0.03, 0.02])
    kf = TranslationFilter(bias_walk=1e-3)
    run(kf, 300, bias, rest=True)  # 3 s at rest, clutch released: the filter still learns the bias
    np.testing.assert_allclose(kf.state.bias, bias, atol=2e-3)
    kf.clutch(True)
    drift = run(kf, 300, bias)  # 3 s of "motion" whose only acceleration is the bias
    plain = TranslationFilter()
    plain.clutch(True)
    raw = run(plain, 300, bias)
    assert np.linalg.norm(drift.position) < 0.05 * np.linalg.norm(raw.position)


def test_without_bias_estimation_rest_leaves_the_bias_at_zero() -> None:
    kf = TranslationFilter()
    state = run(kf, 300, np.array([0.05, 0.0, 0.0]), rest=True)
    np.testing.assert_array_equal(state.bias, 0.0)


def test_speed_is_bounded() -> None:
    kf = TranslationFilter(max_speed=0.5)
    kf.clutch(True)
    state = run(kf, 500, np.array([3.0, 4.0, 0.0]))
    assert np.isclose(np.linalg.norm(state.velocity), 0.5)
    np.testing.assert_allclose(state.velocity / 0.5, [0.6, 0.8, 0.0])  # direction kept


def test_leak_bounds_the_velocity_of_a_constant_error() -> None:
    kf = TranslationFilter(leak_time=1.0)
    kf.clutch(True)
    state = run(kf, 2000, np.array([0.1, 0.0, 0.0]))  # 20 s of a 0.1 m/s² bias
    assert abs(state.velocity[0] - 0.1 * 1.0) < 0.01  # settles at error · leak_time


def test_gap_resets_velocity_instead_of_integrating() -> None:
    kf = TranslationFilter(max_step=0.1)
    kf.clutch(True)
    moving = run(kf, 50, np.ones(3))
    after_gap = kf.update(3.0, np.ones(3), False)
    np.testing.assert_array_equal(after_gap.velocity, 0.0)
    np.testing.assert_array_equal(after_gap.position, moving.position)


@pytest.mark.parametrize(
    "options", [{"accel_noise": 0.0}, {"bias_walk": -1.0}, {"max_speed": 0.0}, {"zupt_sigma": np.nan}]
)
def test_invalid_parameters_are_refused(options: dict) -> None:
    with pytest.raises(ValueError):
        TranslationFilter(**options)
