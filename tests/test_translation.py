"""Translation Kalman filter: integration against closed form, clutch, ZUPT without back-drag, leak, gaps."""

from __future__ import annotations

import numpy as np

from estimators.translation import TranslationFilter


def run(kf: TranslationFilter, steps: int, accel: np.ndarray, rest: bool = False, dt: float = 0.01):
    state = kf.state
    for _ in range(steps):
        state = kf.update(dt, accel, rest)
    return state


def test_constant_acceleration_matches_closed_form_without_leak() -> None:
    kf = TranslationFilter(leak_time=np.inf)
    kf.clutch(True)
    state = run(kf, 100, np.array([1.0, -2.0, 0.5]))
    np.testing.assert_allclose(state.velocity, [1.0, -2.0, 0.5], rtol=1e-12)
    np.testing.assert_allclose(state.position, 0.5 * np.array([1.0, -2.0, 0.5]), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(state.covariance) >= -1e-15) and state.covariance[0, 0] > 0


def test_measured_dt_is_used() -> None:
    kf = TranslationFilter(leak_time=np.inf)
    kf.clutch(True)
    for dt in (0.005, 0.02, 0.013, 0.002):
        kf.update(dt, np.array([2.0, 0, 0]), False)
    assert np.isclose(kf.state.velocity[0], 2.0 * 0.04)


def test_clutch_holds_position_and_restarts_from_zero_velocity() -> None:
    kf = TranslationFilter()
    before = run(kf, 50, np.ones(3))
    np.testing.assert_array_equal(before.position, 0.0)  # not engaged: nothing moves
    kf.clutch(True)
    moved = run(kf, 50, np.ones(3))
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
    at_rest = run(kf, 1, np.array([0.3, 0.2, 0.0]), rest=True)  # accel ignored at rest
    assert np.linalg.norm(at_rest.velocity) < 1e-3 * np.linalg.norm(moving.velocity)
    still = run(kf, 1000, np.array([0.3, 0.2, 0.0]), rest=True)
    assert np.linalg.norm(still.position - moving.position) < 0.02  # one step of residual motion at most
    assert np.linalg.norm(still.position - at_rest.position) < 1e-5  # 10 µm while resting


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
