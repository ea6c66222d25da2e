"""Hard joint limits and the joint-limit inequality task (tasks.safety)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rows_fast_path import assert_writes_its_rows

from robots import baxter
from taskctl import Limit, Stack, State, TaskError
from tasks import (
    JointLimitTask,
    JointPositionLimits,
    JointVelocityLimits,
    MinJointVelocity,
    approach_bounds,
)

ARM = baxter.load("left")
# The 2020 system's limits (sofar §2.2), for its activation values.
SOFAR = baxter.load("left", limits="sofar")


def state(q: np.ndarray, model=ARM, dt: float = 0.01) -> State:
    model.update(q)
    return State(model, q, np.zeros(model.nq), dt)


def test_position_limit_bounds_never_exceed_the_speed_limits() -> None:
    q = ARM.q_max - 1e-3  # close to the upper limit: the upper bound is tiny, the lower one saturates
    lower, upper = JointPositionLimits(fraction=0.5).bounds(state(q))
    np.testing.assert_allclose(upper, 0.5 * 1e-3 / 0.01)
    np.testing.assert_allclose(lower, -ARM.v_max)


def test_position_limit_pushes_back_in_from_outside_within_v_max() -> None:
    q = ARM.neutral()
    q[0] = ARM.q_max[0] + 0.002  # slightly beyond the limit
    q[1] = ARM.q_min[1] - 1.0  # far beyond: the push is capped by v_max
    lower, upper = JointPositionLimits(fraction=1.0).bounds(state(q))
    assert upper[0] == pytest.approx(-0.2) and lower[0] == -ARM.v_max[0]
    assert lower[1] == ARM.v_max[1] and upper[1] == ARM.v_max[1]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-4.0, 4.0), min_size=7, max_size=7),
    st.floats(0.05, 1.0),
    st.floats(1e-3, 0.1),
)
def test_bounds_are_ordered_and_within_v_max(q: list[float], gain: float, dt: float) -> None:
    q_arr = np.asarray(q)
    lower, upper = approach_bounds(q_arr, ARM.q_min, ARM.q_max, gain, dt, ARM.v_max)
    assert np.all(lower <= upper)
    assert np.all(np.abs(lower) <= ARM.v_max) and np.all(np.abs(upper) <= ARM.v_max)
    # One Euler step with any velocity inside the bounds never crosses a limit it is inside of.
    inside = (q_arr >= ARM.q_min) & (q_arr <= ARM.q_max)
    for qdot in (lower, upper):
        q_next = q_arr + dt * qdot
        assert np.all(q_next[inside] <= ARM.q_max[inside] + 1e-12)
        assert np.all(q_next[inside] >= ARM.q_min[inside] - 1e-12)


def test_velocity_limits_scale() -> None:
    lower, upper = JointVelocityLimits(scale=0.5).bounds(state(ARM.neutral()))
    np.testing.assert_allclose(upper, 0.5 * ARM.v_max)
    np.testing.assert_allclose(lower, -0.5 * ARM.v_max)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, np.nan])
def test_gains_outside_zero_one_are_rejected(bad: float) -> None:
    with pytest.raises(ValueError):
        JointPositionLimits(fraction=bad)
    with pytest.raises(ValueError):
        JointLimitTask(fraction=bad)


def test_sofar_activation_values() -> None:
    task = JointLimitTask(margin=0.1)
    q = np.array([1.65, -0.4, 0.2, 0.8, -0.3, 0.6, 0.1])
    rows = task.rows(state(q, SOFAR))
    assert rows.activation[0] == pytest.approx(0.77188, abs=5e-6)
    np.testing.assert_array_equal(rows.activation[1:], 0.0)
    q = SOFAR.neutral()
    q[3] = SOFAR.q_max[3] - 0.098
    q[5] = SOFAR.q_max[5] - 0.0986
    rows = task.rows(state(q, SOFAR))
    assert rows.activation[3] == pytest.approx(0.000987, abs=5e-7)
    assert rows.activation[5] == pytest.approx(0.000484, abs=5e-7)


def test_joint_limit_task_rows_hold_the_band_and_refer_back_out_at_most_at_v_max() -> None:
    task = JointLimitTask(margin=0.1, fraction=0.5)
    q = ARM.neutral()
    q[0] = ARM.q_max[0] - 0.05  # in the upper band of s0
    q[3] = 1.0  # e1 well inside its range
    rows = task.rows(state(q))
    np.testing.assert_array_equal(rows.A, np.eye(7))
    assert rows.upper[0] == 0.0  # no deeper into the band, no push out
    assert rows.lower[0] == -ARM.v_max[0]  # free to leave it
    assert rows.reference[0] == -ARM.v_max[0]  # 0.5·(−0.05)/0.01 = −2.5 rad/s, capped at −1.5
    assert rows.activation[0] == pytest.approx(0.5)
    assert rows.lower[3] < 0 < rows.upper[3] and rows.reference[3] == 0.0 and rows.activation[3] == 0.0
    # Approaching the band from inside: at most gain·distance/dt toward its edge.
    q[3] = ARM.q_min[3] + 0.1 + 0.002
    rows = task.rows(state(q))
    assert rows.lower[3] == pytest.approx(-0.5 * 0.002 / 0.01)
    # Deep outside the limit: fully active, reference still capped.
    q[0] = ARM.q_max[0] + 0.3
    rows = task.rows(state(q))
    assert rows.activation[0] == 1.0 and rows.upper[0] == 0.0 and rows.reference[0] == -ARM.v_max[0]


def test_joint_limit_task_rejects_a_margin_wider_than_the_range() -> None:
    with pytest.raises(ValueError, match="no safe interval"):
        JointLimitTask(margin=1.5).rows(state(ARM.neutral()))
    with pytest.raises(ValueError):
        JointLimitTask(margin=-0.1)


def test_joint_limit_task_fast_path_writes_the_bounds() -> None:
    task = JointLimitTask(margin=0.1, fraction=0.5)
    earlier = task.rows(state(ARM.neutral()))  # inside the safe interval
    q = ARM.neutral()
    q[0] = ARM.q_max[0] - 0.05  # in the band: a push back
    assert_writes_its_rows(task, earlier, state(q))


class ListedLimits(Limit):
    """A user's limit without its own ``narrow``: plain lists, one bound open."""

    def bounds(self, state: State) -> tuple[list[float], list[float]]:
        return [-0.5] * state.model.nq, [np.inf] * state.model.nq


box_values = st.sampled_from([-np.inf, -2.0, -0.0, 0.0, 0.3, 2.0, np.inf, np.nan])


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-4.0, 4.0), min_size=7, max_size=7),
    st.lists(box_values, min_size=14, max_size=14),
    st.sampled_from([JointPositionLimits(fraction=0.3), JointVelocityLimits(scale=0.7), ListedLimits()]),
)
def test_a_limit_narrows_a_box_as_numpy_intersects_its_bounds(
    q: list[float], box: list[float], limit: Limit
) -> None:
    """``narrow`` (compiled for the library's limits) gives numpy's maximum / minimum with ``bounds``, NaN
    included, value for value."""
    s = state(np.asarray(q))
    lower, upper = np.array(box[:7]), np.array(box[7:])
    lo, hi = limit.bounds(s)
    expected = np.maximum(lower, lo), np.minimum(upper, hi)
    limit.narrow(s, lower, upper)
    np.testing.assert_array_equal(lower, expected[0])
    np.testing.assert_array_equal(upper, expected[1])


def test_a_limit_of_the_wrong_shape_is_named() -> None:
    class Short(ListedLimits):
        def bounds(self, state: State) -> tuple[list[float], list[float]]:
            return [-1.0] * 3, [1.0] * 3

    with pytest.raises(TaskError, match=r"Short: bounds of shapes \(3,\), \(3,\) for 7 joints"):
        Stack([[MinJointVelocity()]], limits=[Short()]).bounds(state(ARM.neutral()))


@pytest.mark.parametrize("base", [JointPositionLimits, JointVelocityLimits])
def test_a_subclass_s_own_bounds_are_the_ones_that_narrow(base: type[Limit]) -> None:
    class Halved(base):
        def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
            lower, upper = super().bounds(state)
            return 0.5 * lower, 0.5 * upper

    s = state(ARM.neutral())
    lower, upper = Stack([[MinJointVelocity()]], limits=[Halved()]).bounds(s)
    expected = base().bounds(s)
    np.testing.assert_array_equal(lower, 0.5 * expected[0])
    np.testing.assert_array_equal(upper, 0.5 * expected[1])
