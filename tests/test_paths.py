"""Reference generators of the benchmark: analytic derivatives against finite differences, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from benchmarks.paths import CurveReference, FigureEight, JointPathReference, Line, SampledReference, Timing
from robots import baxter

H = 1e-5


@pytest.fixture(scope="module")
def model():
    return baxter.load()


@pytest.fixture(scope="module")
def joint_path(model):
    q0 = np.array([0.2, -0.55, 0.1, 1.2, 0.0, 0.9, 0.0])
    q1 = q0 + np.array([0.5, 0.2, -0.3, -0.8, 0.4, -0.6, 0.7])
    return JointPathReference(model, "left_gripper", [q0, q1, q0], segment_duration=2.0, lead=0.5, tail=1.0)


@pytest.fixture(scope="module")
def figure_eight(model):
    model.update(np.array([0.0, -0.55, 0.0, 1.2, 0.0, 0.9, 0.0]))
    start = model.frame_pose("left_gripper")
    curve = FigureEight(
        start.translation, np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.15, 0.2, 2, 0.35
    )
    return CurveReference(curve, start.rotation, 4.0, axis=np.array([1.0, 0.0, 0.0]))


def _finite_difference(source, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the pose (twist) and of the twist (acceleration) at t."""
    before, after = source.at(t - H), source.at(t + H)
    v = (after.pose.translation - before.pose.translation) / (2 * H)
    omega = pin.log3(after.pose.rotation @ before.pose.rotation.T) / (2 * H)
    return np.concatenate([v, omega]), (after.twist - before.twist) / (2 * H)


@settings(max_examples=30, deadline=None)
@given(u=st.floats(0.01, 0.99))
def test_timing_is_a_smooth_rest_to_rest_law(u: float) -> None:
    timing = Timing(2.0, lead=0.5)
    t = 0.5 + 2.0 * u
    s, ds, dds = timing(t)
    assert 0.0 < s < 1.0 and ds > 0.0
    assert ds == pytest.approx((timing(t + H)[0] - timing(t - H)[0]) / (2 * H), rel=1e-6, abs=1e-9)
    assert dds == pytest.approx((timing(t + H)[1] - timing(t - H)[1]) / (2 * H), rel=1e-5, abs=1e-8)


def test_timing_rests_at_both_ends() -> None:
    timing = Timing(2.0, lead=0.5)
    assert timing(0.0) == (0.0, 0.0, 0.0)
    assert timing(0.5) == (0.0, 0.0, 0.0)
    assert timing(2.5) == pytest.approx((1.0, 0.0, 0.0))
    assert timing(10.0) == pytest.approx((1.0, 0.0, 0.0))


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf, np.nan])
def test_timing_rejects_bad_durations(bad: float) -> None:
    with pytest.raises(ValueError):
        Timing(bad)


@settings(max_examples=25, deadline=None)
@given(t=st.floats(0.55, 4.45))
def test_joint_path_twist_and_accel_are_exact(joint_path, t: float) -> None:
    assume(abs(t - 2.5) > 1e-3)  # the jerk steps at the waypoint: central differences are off by O(h) there
    ref = joint_path.at(t)
    twist_fd, accel_fd = _finite_difference(joint_path, t)
    np.testing.assert_allclose(ref.twist, twist_fd, atol=1e-7)
    np.testing.assert_allclose(ref.accel, accel_fd, atol=1e-5)


def test_joint_path_is_forward_kinematics_of_its_waypoints(model, joint_path) -> None:
    q, qd, _ = joint_path.joint_state(2.5)  # end of the first segment
    model.update(q)
    assert np.allclose(qd, 0.0)
    assert np.allclose(joint_path.at(2.5).pose.homogeneous, model.frame_pose("left_gripper").homogeneous)
    model.update(joint_path.joint_state(0.0)[0])
    start = model.frame_pose("left_gripper")
    for t in (0.0, 0.3, joint_path.duration, joint_path.duration + 5.0):
        ref = joint_path.at(t)
        if t != 0.3:
            assert np.allclose(ref.twist, 0.0) and np.allclose(ref.accel, 0.0)
        assert np.allclose(ref.pose.homogeneous, start.homogeneous)
    assert joint_path.duration == pytest.approx(0.5 + 2 * 2.0 + 1.0)


def test_joint_path_keeps_its_own_kinematics_cache(model, joint_path) -> None:
    q = np.array([0.1, -0.3, 0.0, 0.8, 0.0, 0.5, 0.0])
    model.update(q)
    joint_path.at(1.3)
    assert np.array_equal(model.q, q)


def test_joint_path_rejects_bad_waypoints(model) -> None:
    with pytest.raises(ValueError):
        JointPathReference(model, "left_gripper", [np.zeros(7)], 1.0)
    with pytest.raises(ValueError):
        JointPathReference(model, "left_gripper", [np.zeros(7), np.full(7, np.nan)], 1.0)
    with pytest.raises(ValueError):
        JointPathReference(model, "left_gripper", [np.zeros(7), np.zeros(6)], 1.0)


@settings(max_examples=25, deadline=None)
@given(t=st.floats(0.51, 4.49))
def test_figure_eight_twist_and_accel_are_exact(figure_eight, t: float) -> None:
    ref = figure_eight.at(t)
    twist_fd, accel_fd = _finite_difference(figure_eight, t)
    np.testing.assert_allclose(ref.twist, twist_fd, atol=1e-6)
    np.testing.assert_allclose(ref.accel, accel_fd, atol=1e-4)


def test_figure_eight_returns_to_its_start(figure_eight) -> None:
    start, end = figure_eight.at(0.0), figure_eight.at(figure_eight.duration)
    assert np.allclose(start.pose.homogeneous, end.pose.homogeneous, atol=1e-12)
    assert np.allclose(end.twist, 0.0)


def test_line_moves_by_its_displacement_at_fixed_orientation() -> None:
    rotation = pin.exp3(np.array([0.1, -0.2, 0.3]))
    line = CurveReference(Line(np.array([0.5, 0.5, 0.2]), np.array([-0.3, 0.0, 0.0])), rotation, 3.0)
    assert line.duration == pytest.approx(0.5 + 3.0 + 1.0)
    end = line.at(line.duration)
    assert np.allclose(end.pose.translation, [0.2, 0.5, 0.2])
    mid = line.at(2.0)
    assert np.allclose(mid.pose.rotation, rotation)
    assert mid.twist[0] < 0 and np.allclose(mid.twist[1:], 0.0)


def test_curve_reference_rejects_bad_axis_and_time() -> None:
    line = Line(np.zeros(3), np.ones(3))
    with pytest.raises(ValueError):
        CurveReference(line, np.eye(3), 1.0, axis=np.array([1.0, 1.0, 0.0]))
    with pytest.raises(ValueError):
        CurveReference(line, np.eye(3), 1.0).at(float("nan"))


def test_sampled_reference_holds_each_sample_for_a_period() -> None:
    line = CurveReference(Line(np.zeros(3), np.array([0.2, 0.0, 0.0])), np.eye(3), 1.0, lead=0.0, tail=0.0)
    sampled = SampledReference.record(line, start=0.25, duration=0.5, period=0.1)
    assert sampled.duration == pytest.approx(0.5)
    for t, source_t in ((0.0, 0.25), (0.05, 0.25), (0.1, 0.35), (0.199, 0.35), (0.5, 0.75), (9.0, 0.75)):
        ref, expected = sampled.at(t), line.at(source_t)
        assert ref.t == t
        assert np.allclose(ref.pose.translation, expected.pose.translation)
        assert np.allclose(ref.twist, expected.twist)


def test_sampled_reference_holds_over_gaps_and_rejects_empty_windows() -> None:
    class Gappy:
        duration = 1.0

        def at(self, t: float):
            return None if 0.3 < t < 0.6 else HOLD

    HOLD = CurveReference(Line(np.ones(3), np.zeros(3)), np.eye(3), 1.0).at(0.0)
    sampled = SampledReference.record(Gappy(), 0.0, 1.0, 0.1)
    assert np.allclose(sampled.at(0.45).pose.translation, 1.0)

    class Silent:
        duration = 1.0

        def at(self, t: float):
            return None

    with pytest.raises(ValueError, match="no reference"):
        SampledReference.record(Silent(), 0.0, 1.0, 0.1)
    with pytest.raises(ValueError):
        SampledReference([], 0.1)
