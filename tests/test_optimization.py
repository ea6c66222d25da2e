"""Low-priority objectives (tasks.optimization)."""

from __future__ import annotations

import numpy as np
import pytest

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
