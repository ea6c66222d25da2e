"""Weighter: first valid solution of the chain, fallbacks counted, previous command held, hard bounds."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from solver_cases import TASK, arm_stack, make_state

from taskctl.solution import Solution, Solver, Status
from taskctl.solvers import Weighter, make
from taskctl.solvers.weighter import HOLD
from taskctl.task import State


class Scripted(Solver):
    """A solver returning a fixed outcome: a command, a failure, a NaN 'success' or an exception."""

    def __init__(self, stack, name: str, outcome: str, qdot: float = 0.1) -> None:
        super().__init__(stack)
        self.name, self.outcome, self.value, self.calls = name, outcome, qdot, 0

    def solve(self, state: State) -> Solution:
        self.calls += 1
        n = state.model.nq
        if self.outcome == "raise":
            raise IndexError("injected")  # not a numerical error: the chain must survive it too
        if self.outcome == "fail":
            return Solution.failed(n, self.name, "injected failure")
        value = np.nan if self.outcome == "nan" else self.value
        return Solution(np.full(n, value), Status.OK, self.name)


@pytest.fixture
def setup():
    model, q0, stack = arm_stack()
    return stack, make_state(model, q0, qdot_prev=np.full(7, 0.05))


def test_takes_the_first_valid_solution(setup) -> None:
    stack, state = setup
    first, second = Scripted(stack, "a", "ok", 0.1), Scripted(stack, "b", "ok", 0.2)
    weighter = Weighter(stack, [first, second])
    solution = weighter.solve(state)
    assert solution.status is Status.OK and solution.solver == "a" and solution.message == ""
    np.testing.assert_allclose(solution.qdot, 0.1)
    assert second.calls == 0 and weighter.fallbacks == 0 and weighter.used == {"a": 1}


def test_skips_failed_nan_and_raising_solvers(setup) -> None:
    stack, state = setup
    chain = [Scripted(stack, "f", "fail"), Scripted(stack, "n", "nan"), Scripted(stack, "r", "raise")]
    weighter = Weighter(stack, [*chain, Scripted(stack, "ok", "ok", 0.3)])
    solution = weighter.solve(state)
    assert solution.solver == "ok" and solution.ok
    np.testing.assert_allclose(solution.qdot, 0.3)
    assert "f: injected failure" in solution.message and "r: raised IndexError" in solution.message
    assert weighter.fallbacks == 1 and weighter.used == {"ok": 1}


def test_holds_the_previous_command_when_every_solver_fails(setup) -> None:
    stack, state = setup
    weighter = Weighter(stack, [Scripted(stack, "f", "fail"), Scripted(stack, "r", "raise")])
    for _ in range(3):
        solution = weighter.solve(state)
    assert solution.ok and solution.solver == HOLD
    np.testing.assert_allclose(solution.qdot, state.qdot_prev)
    assert weighter.used == {HOLD: 3} and weighter.fallbacks == 3


def test_chosen_command_is_clamped_to_the_hard_bounds(setup) -> None:
    stack, state = setup
    solution = Weighter(stack, [Scripted(stack, "fast", "ok", 10.0)]).solve(state)
    lower, upper = stack.bounds(state)
    np.testing.assert_allclose(solution.qdot, np.clip(np.full(7, 10.0), lower, upper))
    assert np.all(solution.qdot <= state.model.v_max)


def test_bad_state_fails_instead_of_holding_a_nan(setup) -> None:
    stack, state = setup
    state.qdot_prev = np.full(7, np.nan)
    solution = Weighter(stack, [Scripted(stack, "f", "fail")]).solve(state)
    assert solution.status is Status.FAILED and np.all(solution.qdot == 0)


def test_chains_real_solvers_including_the_hqp(setup) -> None:
    stack, state = setup
    model = state.model
    pose = model.frame_pose("left_gripper")
    stack.task(TASK).set_target(pin.SE3(pose.rotation, pose.translation + [0.01, 0, 0]))
    weighter = Weighter(
        stack, [Scripted(stack, "broken", "fail"), make("hqp", stack), make("jtranspose", stack)]
    )
    solution = weighter.solve(state)
    assert solution.ok and solution.solver == "hqp" and len(solution.levels) == 3
    assert weighter.used == {"hqp": 1}


def test_needs_a_solver(setup) -> None:
    with pytest.raises(ValueError, match="at least one"):
        Weighter(setup[0], [])
