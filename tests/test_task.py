"""The task protocol (taskctl.task): Rows constructors, row checks, per-row weights."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest

from taskctl import HQP, Rows, RowWeights, Stack, State, Task, TaskError, check_rows
from taskctl.solvers import ICAT


@dataclass(eq=False)
class Fixed(Task):
    """Constant equality rows ``A·qdot = b``."""

    A: np.ndarray = field(default_factory=lambda: np.eye(3))
    b: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def rows(self, state: State) -> Rows:
        return Rows.equality(self.A, self.b)


def state_for(n: int) -> State:
    return State(SimpleNamespace(nq=n), np.zeros(n), np.zeros(n), 0.01)


def test_inequality_rows_broadcast_scalar_bounds_and_leave_activation_to_the_solver() -> None:
    rows = Rows.inequality(np.ones((2, 3)), 0.5)
    np.testing.assert_array_equal(rows.lower, [0.5, 0.5])
    np.testing.assert_array_equal(rows.upper, [np.inf, np.inf])
    assert rows.activation is None and rows.reference is None and not rows.is_equality
    with pytest.raises(ValueError, match="both activation and reference"):
        Rows.inequality(np.ones((2, 3)), 0.0, 1.0, activation=np.ones(2))


def test_equality_is_told_by_value() -> None:
    b = np.array([1.0, 2.0])
    assert Rows(np.eye(2), b, b.copy()).is_equality
    assert not Rows(np.eye(2), b, b + [0.0, 1e-12]).is_equality


@pytest.mark.parametrize(
    ("lower", "upper", "message"),
    [
        ([0.0, np.nan], [1.0, 1.0], "NaN bounds at rows [1]"),
        ([0.0, 2.0], [1.0, 1.0], "crossed bounds (lower > upper) at rows [1]"),
        ([-np.inf, 0.0], [-np.inf, 1.0], "cannot be met"),
    ],
)
def test_check_rows_names_the_task_and_the_fault(lower, upper, message: str) -> None:
    with pytest.raises(TaskError, match="plane: ") as error:
        check_rows("plane", Rows(np.ones((2, 3)), np.array(lower), np.array(upper)), 3)
    assert message in str(error.value)
    check_rows("plane", Rows(np.ones((2, 3)), np.zeros(2), np.ones(2)), 3)  # valid: nothing raised


def test_row_weights_give_the_weighted_least_squares_of_a_level() -> None:
    # One level, two conflicting tasks on 3 joints: the optimum of Σ w_i·(a_i·x − b_i)² (+ tiny damping) is
    # the weighted normal equations' solution; the HQP and iCAT (its level: a weighted least squares too)
    # both find it.
    rng = np.random.default_rng(3)
    A1, A2 = rng.normal(size=(3, 3)), rng.normal(size=(2, 3))
    b1, b2 = rng.normal(size=3), rng.normal(size=2)
    w1, w2 = np.array([1.0, 10.0, 0.1]), np.array([5.0, 0.5])
    A, b, w = np.vstack([A1, A2]), np.concatenate([b1, b2]), np.concatenate([w1, w2])
    expected = np.linalg.solve(A.T @ (w[:, None] * A), A.T @ (w * b))
    level = [RowWeights(Fixed(A1, b1, name="one"), w1), RowWeights(Fixed(A2, b2, name="two"), w2)]
    hqp = HQP(Stack([level], damping=1e-12)).solve(state_for(3))
    assert hqp.ok
    np.testing.assert_allclose(hqp.qdot, expected, atol=1e-7)
    unweighted = HQP(Stack([[Fixed(A1, b1, name="one"), Fixed(A2, b2, name="two")]], damping=1e-12))
    assert np.linalg.norm(unweighted.solve(state_for(3)).qdot - expected) > 1e-2  # the weights matter


def test_row_weights_check_their_shape() -> None:
    with pytest.raises(ValueError, match="positive and finite"):
        RowWeights(Fixed(), [1.0, 0.0, 1.0])
    solution = HQP(Stack([[RowWeights(Fixed(), [1.0, 1.0])]])).solve(state_for(3))
    assert not solution.ok and "2 weights for 3 rows" in solution.message
    assert "Fixed" in solution.message


def test_icat_level_weights_rows_the_same_way() -> None:
    # iCAT with a single full-rank level is its regularized inverse: equal to the weighted least squares
    rng = np.random.default_rng(4)
    A = rng.normal(size=(4, 3))
    b = rng.normal(size=4)
    w = np.array([1.0, 4.0, 0.25, 2.0])
    expected = np.linalg.solve(A.T @ (w[:, None] * A), A.T @ (w * b))
    model = SimpleNamespace(nq=3, v_max=np.full(3, 1e3))
    state = State(model, np.zeros(3), np.zeros(3), 0.01)
    solution = ICAT(Stack([[RowWeights(Fixed(A, b), w)]])).solve(state)
    assert solution.ok, solution.message
    np.testing.assert_allclose(solution.qdot, expected, atol=1e-6)
