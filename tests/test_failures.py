"""Failures, one behaviour: every registry solver turns a task's exception and invalid rows into a failed
Solution (zero velocity) whose message names the task and the reason; nothing escapes into the loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from solver_cases import FRAME, make_state

import robots.baxter as baxter
from taskctl.solution import Status
from taskctl.solvers import make, names
from taskctl.stack import Stack
from taskctl.task import PoseTask, Rows, State, fast_path_rows
from tasks import FramePose, MinJointVelocity, Posture

FAULTS = {
    "missing target": "RuntimeError: FramePose[left_gripper]: no target set",
    "unknown frame": "KeyError",
    "NaN matrix": "Faulty: non-finite entries in A",
    "NaN bound": "Faulty: NaN bounds at rows [2]",
    "crossed bounds": "Faulty: crossed bounds (lower > upper) at rows [0]",
    "wrong shape": "Faulty: rows of shapes A(6, 6), lower(6,), upper(6,) for 7 joints",
}


@dataclass(eq=False)
class Faulty(PoseTask):
    """A pose task (so that every solver accepts the stack) whose rows carry one fault."""

    fault: str = ""
    frame: str = FRAME

    def rows(self, state: State) -> Rows:
        if self.fault == "missing target":
            return FramePose(FRAME).rows(state)
        if self.fault == "unknown frame":
            state.model.frame_jacobian("no_such_frame")
        J = state.model.frame_jacobian(FRAME).copy()
        lower, upper = np.zeros(6), np.zeros(6)
        if self.fault == "NaN matrix":
            J[1, 3] = np.nan
        elif self.fault == "NaN bound":
            lower[2] = np.nan
        elif self.fault == "crossed bounds":
            lower[0], upper[0] = 0.1, -0.1
        elif self.fault == "wrong shape":
            J = J[:, :6]
        return Rows(J, lower, upper, np.ones(6), lower, np.zeros(6), J, np.zeros(6))


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("name", names())
def test_faults_become_failed_solutions_naming_the_task(name: str, fault: str) -> None:
    model = baxter.load("left")
    state = make_state(model, baxter.neutral("left"))
    stack = Stack([[Faulty(fault=fault)], [Posture(baxter.neutral("left")), MinJointVelocity()]])
    solution = make(name, stack).solve(state)
    if name == "weighter":  # it holds the previous command and reports each member's failure
        assert solution.ok and solution.solver == "hold-previous"
    else:
        assert solution.status is Status.FAILED
        np.testing.assert_array_equal(solution.qdot, np.zeros(7))
    assert FAULTS[fault] in solution.message, solution.message


def test_fast_path_buffers_share_no_writable_memory() -> None:
    A, lower, upper = np.zeros((2, 3)), np.zeros(2), np.ones(2)
    inequality = fast_path_rows(A, lower, upper)
    assert not np.shares_memory(inequality.lower, inequality.upper)
    assert inequality.activation is None and inequality.reference is None
    equality = fast_path_rows(A, lower)
    assert not equality.upper.flags.writeable  # a read-only view of lower: one place to write
    with pytest.raises(ValueError, match="read-only"):
        equality.upper[0] = 1.0
