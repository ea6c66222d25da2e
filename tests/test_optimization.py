"""Low-priority objectives (tasks.optimization)."""

from __future__ import annotations

import numpy as np
import pytest
from rows_fast_path import assert_writes_its_rows, buffers_of

from robots import baxter
from taskctl import State
from tasks import MinJointVelocity, Posture

ARM = baxter.load("left")


def state(q: np.ndarray) -> State:
    ARM.update(q)
    return State(ARM, q, np.zeros(7), 0.01)


def test_posture_moves_toward_the_preferred_configuration() -> None:
    # B9: the 2020 code used +k·q, which drives away from q_pref = 0.
    q_pref = np.array([0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    q = q_pref + np.array([0.2, -0.1, 0.0, 0.3, -0.4, 0.0, 0.1])
    rows = Posture(q_pref, gain=2.0).rows(state(q))
    np.testing.assert_allclose(rows.lower, 2.0 * (q_pref - q))
    np.testing.assert_array_equal(rows.A, np.eye(7))
    assert rows.is_equality
    # Following the rows shrinks the distance to q_pref.
    assert np.linalg.norm(q + 0.01 * rows.lower - q_pref) < np.linalg.norm(q - q_pref)


def test_posture_validation() -> None:
    with pytest.raises(ValueError):
        Posture([0.0, np.nan])
    with pytest.raises(ValueError):
        Posture(np.zeros(7), gain=0.0)
    with pytest.raises(ValueError, match="7 joints"):
        Posture(np.zeros(6)).rows(state(ARM.neutral()))


def test_min_joint_velocity_asks_for_zero() -> None:
    rows = MinJointVelocity().rows(state(ARM.neutral()))
    np.testing.assert_array_equal(rows.A, np.eye(7))
    np.testing.assert_array_equal(rows.lower, np.zeros(7))
    assert rows.is_equality


def test_shared_constant_rows_are_read_only() -> None:
    rows = MinJointVelocity().rows(state(ARM.neutral()))
    with pytest.raises(ValueError):
        rows.A[0, 0] = 2.0
    with pytest.raises(ValueError):
        rows.lower[0] = 1.0


def test_fast_paths_write_the_rows() -> None:
    posture, minimum = Posture(ARM.neutral(), gain=2.0), MinJointVelocity()
    q = ARM.neutral() + 0.1
    earlier_posture, earlier_minimum = posture.rows(state(q)), minimum.rows(state(q))
    now = state(q + 0.05)
    assert_writes_its_rows(posture, earlier_posture, now)
    assert_writes_its_rows(minimum, earlier_minimum, now)


def test_posture_fast_path_declines_a_wrongly_sized_target() -> None:
    posture = Posture(ARM.neutral())
    out = buffers_of(posture.rows(state(ARM.neutral())))
    posture.set_target(np.zeros(6))
    assert not posture.write_rows(state(ARM.neutral()), out)
    with pytest.raises(ValueError, match="6 entries"):
        posture.rows(state(ARM.neutral()))
