"""Every legacy solver closed-loop on a reachable moving target with the standard stack: tracking error at
rest, limits never violated, no failures."""

from __future__ import annotations

import numpy as np
import pytest
from solver_cases import closed_loop

from taskctl import solvers
from taskctl.solution import Solution
from taskctl.task import State

VARIANTS = ["icat-ik1-minvel", "icat-ik1-posture", "icat-ik2-minvel", "icat-ik2-posture"]
EXACT = ["icat", *VARIANTS, "analytic6", "weighter"]


def _registry(name: str):
    return lambda stack: solvers.make(name, stack)


@pytest.mark.parametrize("name", EXACT)
def test_converges_below_a_millimetre_and_a_milliradian_at_rest(name: str) -> None:
    result = closed_loop(_registry(name))
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.position_excess <= 1e-12
    assert result.position_error[-1] < 1e-3 and result.orientation_error[-1] < 1e-3
    # while moving the CLIK laws lag by well under a centimetre / 10 mrad (measured: 0.2–0.5 mm)
    assert result.position_error.max() < 5e-3 and result.orientation_error.max() < 5e-3


def test_jacobian_transpose_moves_and_keeps_converging_at_rest() -> None:
    # The error-norm gain makes the error decay like 1/t near the target, so with the 2020 gains it does not
    # reach 1 mm in seconds (measured: 12 mm after 3 s of rest, 2 mm after 30 s): check it follows, settles.
    result = closed_loop(_registry("jtranspose"), rest=3.0)
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.position_excess <= 1e-12
    stop = 200  # end of the motion
    assert result.target_travel > 0.2 and result.position_error.max() < 0.1 * result.target_travel
    assert result.position_error[-1] < 0.7 * result.position_error[stop]
    assert result.orientation_error[-1] < 0.7 * result.orientation_error[stop]
    assert np.all(np.diff(result.position_error[stop + 50 :]) <= 1e-9)


class FailsAfter:
    """Wraps a solver and makes it fail (or raise) from tick ``start`` on."""

    def __init__(self, solver, start: int, raises: bool = False) -> None:
        self.solver, self.start, self.raises, self.ticks = solver, start, raises, 0
        self.name = solver.name

    def solve(self, state: State) -> Solution:
        self.ticks += 1
        if self.ticks <= self.start:
            return self.solver.solve(state)
        if self.raises:
            raise RuntimeError("injected")
        return Solution.failed(state.model.nq, self.name, "injected failure")

    def reset(self) -> None:
        self.solver.reset()


@pytest.mark.parametrize("raises", [False, True])
def test_weighter_falls_back_mid_motion_and_keeps_tracking(raises: bool) -> None:
    chains = []

    def build(stack):
        first = FailsAfter(solvers.make("icat-ik1-minvel", stack), start=100, raises=raises)
        chain = solvers.Weighter(stack, [first, solvers.make("analytic6", stack)])
        chains.append(chain)
        return chain

    result = closed_loop(build)
    weighter = chains[0]
    assert result.failures == 0 and result.solvers_used == {"icat-ik1-minvel", "analytic6"}
    assert weighter.fallbacks == 300 and weighter.used == {"icat-ik1-minvel": 100, "analytic6": 300}
    assert result.position_error[-1] < 1e-3 and result.orientation_error[-1] < 1e-3
    assert result.velocity_excess <= 1e-12 and result.position_excess <= 1e-12


@pytest.mark.parametrize("name", [*EXACT, "jtranspose"])
def test_target_beyond_a_joint_limit_never_violates_it(name: str) -> None:
    # The target needs s0 0.4 rad beyond its upper limit: every solver stops at the limit (hard bounds); the
    # iCAT variants, whose top level keeps s0 out of the limit band, stay within a few centimetres of it.
    offset = np.zeros(7)
    offset[0] = 1.70168 + 0.4
    result = closed_loop(_registry(name), offset=offset)
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.position_excess <= 1e-12
    if name.startswith("icat"):
        assert result.position_error[-1] < 0.05
