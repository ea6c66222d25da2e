"""The HQP's row buffers (taskctl.hqp_rows): layout, reuse, kinds, validation and reports."""

from __future__ import annotations

import numpy as np
import pytest

from taskctl import Rows, Stack, Task
from taskctl import hqp_kernels as kernels
from taskctl.hqp_rows import RowLayout
from taskctl.stack import Level


class Given(Task):
    """A task returning whatever rows were last given to it."""

    def __init__(self, rows: Rows, name: str) -> None:
        super().__init__(name=name)
        self.current = rows

    def rows(self, state: object) -> Rows:
        self.calls += 1
        return self.current

    calls = 0


class FastGiven(Given):
    """A Given task with a fast path (``Task.write_rows``) for rows of the shapes it holds."""

    def write_rows(self, state: object, out: Rows) -> bool:
        rows = self.current
        if rows.A.shape != out.A.shape:
            return False
        if out.A.flags.writeable:
            out.A[:] = rows.A
        out.lower[:] = rows.lower
        if out.upper.flags.writeable:  # (for equality rows a read-only view of lower)
            out.upper[:] = rows.upper
        return True


def inequality(A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> Rows:
    return Rows(A, lower, upper, np.ones(len(lower)), lower)


def rows_of(stack: Stack) -> list[list[Rows]]:
    return [[task.rows(None) for task, _ in level.tasks] for level in stack.levels]


def fresh(stack: Stack, n: int) -> RowLayout:
    layout = RowLayout(stack.levels, rows_of(stack), n)
    assert layout.fill(stack.levels, rows_of(stack))
    return layout


def test_rows_go_to_their_level_and_kind_with_their_weights() -> None:
    rng = np.random.default_rng(1)
    J = rng.normal(size=(2, 3))
    eq = Given(Rows.equality(J, np.array([1.0, 2.0])), "eq")
    box = Given(inequality(np.eye(3), -np.ones(3), np.ones(3)), "box")
    mixed = Given(inequality(J, np.array([0.5, -np.inf]), np.array([0.5, 3.0])), "mixed")
    stack = Stack([[box], [(eq, 2.0), (mixed, 3.0)]])
    layout = fresh(stack, 3)
    top, low = layout.levels
    assert top.E.shape == (0, 3)
    np.testing.assert_array_equal(top.C, np.eye(3))
    np.testing.assert_array_equal(low.E, np.vstack([J, J[:1]]))  # the mixed task's equality row follows
    np.testing.assert_array_equal(low.b, [1.0, 2.0, 0.5])
    np.testing.assert_array_equal(low.e_weight, [2.0, 2.0, 3.0])
    np.testing.assert_array_equal(low.C, J[1:])
    np.testing.assert_array_equal(low.lower, [-np.inf])
    np.testing.assert_array_equal(low.c_weight, [3.0])
    np.testing.assert_array_equal(layout.table, [[0, 0, 0, 3], [0, 3, 3, 4]])  # e0, e1, c0, c1 per level
    np.testing.assert_array_equal(layout.weights, np.concatenate([layout.e_weight, layout.c_weight]))


def test_a_layout_refuses_rows_of_another_shape_kind_or_task() -> None:
    task = Given(inequality(np.eye(2), -np.ones(2), np.ones(2)), "t")
    stack = Stack([[task]])
    layout = fresh(stack, 2)
    task.current = inequality(np.eye(2), np.array([-1.0, 0.0]), np.array([1.0, 0.0]))  # a row turns equality
    assert layout.fill(stack.levels, rows_of(stack))  # same shapes and kind: taken...
    assert not layout.valid()  # ...and refused by the check (lower < upper fails): derive a new layout
    layout = fresh(stack, 2)
    assert layout.valid() and layout.levels[0].E.shape == (1, 2)
    task.current = inequality(np.eye(2), -np.ones(2), np.ones(2))  # back to inequality rows only
    assert not layout.fill(stack.levels, rows_of(stack))
    task.current = Rows.equality(np.ones((3, 2)), np.zeros(3))
    assert not layout.fill(stack.levels, rows_of(stack))
    other = Stack([[Given(task.current, "other")]])
    assert not fresh(other, 2).fill(stack.levels, rows_of(stack))


def test_a_level_given_new_pairs_is_laid_out_anew() -> None:
    old = FastGiven(Rows.equality(np.eye(2), np.zeros(2)), "t")
    stack = Stack([[old]])
    layout = fresh(stack, 2)
    called: list[Rows | None] = []
    assert layout.update(stack.levels, None, called) and called == [None]  # the fast path wrote them
    new = FastGiven(Rows.equality(np.eye(2), np.ones(2)), "t")
    stack.levels[0] = Level(((new, 1.0),))  # the same shapes and kind, another task
    assert not layout.update(stack.levels, None, [])
    stack.levels[0] = Level(((old, 2.0),))  # the same task, another weight
    assert not layout.update(stack.levels, None, [])
    stack.levels[0] = Level(((old, 1.0),), damping=1e-3)  # the same pair, another damping
    assert not layout.update(stack.levels, None, [])


def test_a_read_only_matrix_is_copied_once_a_writeable_one_every_time() -> None:
    frozen = np.eye(2)
    frozen.flags.writeable = False
    writeable = np.eye(2)
    a = Given(Rows.equality(frozen, np.zeros(2)), "a")
    b = Given(Rows.equality(writeable, np.zeros(2)), "b")
    stack = Stack([[a], [b]])
    layout = fresh(stack, 2)
    layout.levels[0].E[:] = 7.0  # (stands for a stale copy: a read-only matrix cannot have changed)
    writeable[0, 1] = 5.0
    assert layout.fill(stack.levels, rows_of(stack))
    np.testing.assert_array_equal(layout.levels[0].E, 7.0)
    np.testing.assert_array_equal(layout.levels[1].E, writeable)


@pytest.mark.parametrize(
    ("A", "lower", "upper"),
    [
        (np.array([[np.inf, 0.0]]), [0.0], [1.0]),
        (np.eye(2)[:1], [np.nan], [1.0]),
        (np.eye(2)[:1], [-np.inf], [-np.inf]),
        (np.eye(2)[:1], [2.0], [1.0]),
    ],
)
def test_invalid_rows_are_found_and_located(A, lower, upper) -> None:
    good = Given(Rows.equality(np.eye(2), np.zeros(2)), "good")
    bad = Given(inequality(np.asarray(A), np.asarray(lower), np.asarray(upper)), "bad")
    layout = fresh(Stack([[good], [bad]]), 2)
    assert not layout.valid() and layout.invalid_level() == 1


def test_wrong_shapes_name_the_task() -> None:
    bad = Given(Rows.equality(np.eye(3), np.zeros(3)), "bad")
    with pytest.raises(ValueError, match="task bad: rows of shapes"):
        RowLayout(Stack([[bad]]).levels, [[bad.rows(None)]], 2)


def test_level_reports_match_a_direct_computation() -> None:
    rng = np.random.default_rng(7)
    tasks = []
    for k in range(5):
        A = rng.normal(size=(3, 4))
        lower = rng.normal(size=3)
        upper = lower + rng.uniform(0.1, 1.0, 3)
        if k % 3 == 2:  # mixed: the first row is an equality row
            upper[0] = lower[0]
        rows = Rows.equality(A, lower) if k % 3 == 0 else inequality(A, lower, upper)
        tasks.append(Given(rows, f"t{k}"))
    stack = Stack([[(tasks[0], 2.0), tasks[1]], [tasks[2]], [tasks[3], (tasks[4], 0.5)]])
    layout = fresh(stack, 4)
    qdot = rng.normal(size=4)
    ints = np.zeros(kernels.INT_SIZE, dtype=np.int64)
    ints[: kernels.LEVEL_EQUALITY] = 4, layout.n_eq, layout.n_in
    report = np.full((3, 3), np.nan)
    kernels.level_report(layout.buffer, layout.weights, layout.table, qdot, 1e-7, ints, report)
    for level, (got_residual, got_slack, got_active) in zip(stack.levels, report, strict=True):
        residual, slack, active = 0.0, 0.0, 0
        for task, weight in level.tasks:
            r = task.rows(None)
            Ax = r.A @ qdot
            excess = np.maximum(np.maximum(r.lower - Ax, Ax - r.upper), 0.0)
            residual += weight * float(excess @ excess)
            slack = max(slack, float(excess.max()))
            ineq = r.lower != r.upper
            active += int((np.maximum(r.lower - Ax, Ax - r.upper)[ineq] >= -1e-7).sum())
        assert got_residual == pytest.approx(residual, rel=1e-12)
        assert got_slack == pytest.approx(slack, rel=1e-12)
        assert got_active == active


def test_update_writes_through_fast_paths_and_copies_the_other_rows() -> None:
    fast = FastGiven(inequality(np.eye(2), -np.ones(2), np.ones(2)), "fast")
    slow = Given(Rows.equality(np.ones((1, 2)), np.zeros(1)), "slow")
    stack = Stack([[fast], [slow]])
    layout = fresh(stack, 2)
    fast.current = inequality(np.eye(2), -2.0 * np.ones(2), np.ones(2))
    slow.current = Rows.equality(np.array([[1.0, -1.0]]), np.array([3.0]))
    fast.calls = slow.calls = 0
    called: list[Rows | None] = []
    assert layout.update(stack.levels, None, called) and layout.valid()
    assert (fast.calls, slow.calls) == (0, 1) and called == [None, slow.current]
    np.testing.assert_array_equal(layout.levels[0].lower, [-2.0, -2.0])
    np.testing.assert_array_equal(layout.levels[1].E, [[1.0, -1.0]])
    np.testing.assert_array_equal(
        layout.levels[0].C, np.eye(2)
    )  # (the identity, read-only for the fast path, stayed)
    slow.current = Rows.equality(np.ones((2, 2)), np.zeros(2))  # another shape: a new layout is needed
    called.clear()
    assert not layout.update(stack.levels, None, called)
    assert called == [None, slow.current]


def test_update_refuses_another_stack() -> None:
    fast = FastGiven(inequality(np.eye(2), -np.ones(2), np.ones(2)), "fast")
    layout = fresh(Stack([[fast]]), 2)
    second = FastGiven(fast.current, "second")
    others = [[[second]], [[fast], [second]], [[fast, second]], [[(fast, 2.0)]]]
    for levels in others:
        assert not layout.update(Stack(levels).levels, None, [])


def test_a_task_without_a_fast_path_is_not_asked_for_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """A task that keeps ``Task.write_rows`` (no fast path) only has its ``rows`` called, tick after tick."""
    slow = Given(Rows.equality(np.ones((1, 2)), np.zeros(1)), "slow")
    stack = Stack([[slow]])
    layout = fresh(stack, 2)
    asked = []
    monkeypatch.setattr(Task, "write_rows", lambda task, state, out: asked.append(task) or False)
    for value in (1.0, 2.0):
        slow.current = Rows.equality(np.ones((1, 2)), np.array([value]))
        assert layout.update(stack.levels, None, []) and layout.levels[0].b[0] == value
    assert asked == []
