"""The weighter: an ordered fallback chain of solvers (the 2020 ``weighter`` node, sofar §3.15, generalized).

Each tick it asks the solvers in order and takes the first valid solution (status OK and finite); when every
solver fails it holds the previous command. The result is clamped to the stack's hard bounds. Despite its 2020
name it does not blend solutions (neither did the original, B14).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence

import numpy as np

from taskctl.solution import Solution, Solver, Status
from taskctl.solvers.base import SOLVE_ERRORS, check_state, clamp, elapsed_us
from taskctl.stack import Stack
from taskctl.task import State, failure_reason

HOLD = "hold-previous"


class Weighter(Solver):
    """Fallback chain of solvers (module docstring).

    Attributes:
        solvers: the chain, most preferred first.
        used: how many ticks each solver's solution was taken (``HOLD`` counts the ticks holding the previous
            command).
        fallbacks: ticks on which the first solver's solution was not taken.

    Args:
        stack: the stack whose hard bounds clamp the chosen command (normally the one the solvers work on).
        solvers: the chain (at least one).
    """

    name = "weighter"

    def __init__(self, stack: Stack, solvers: Sequence[Solver]) -> None:
        super().__init__(stack)
        if not solvers:
            raise ValueError("a weighter needs at least one solver")
        self.solvers = list(solvers)
        self.used: Counter[str] = Counter()
        self.fallbacks = 0

    def solve(self, state: State) -> Solution:
        """The first valid solution of the chain, else the previous command, clamped to the hard bounds."""
        start = time.perf_counter()
        try:
            check_state(state)
            lower, upper = self.stack.bounds(state)
        except SOLVE_ERRORS as exc:
            return Solution.failed(state.model.nq, self.name, failure_reason(exc), elapsed_us(start))
        failures = []
        for solver in self.solvers:
            solution = _solve_safely(solver, state)
            if solution.ok:
                break
            failures.append(f"{solver.name}: {solution.message or 'failed'}")
        else:
            solution = Solution(state.qdot_prev, Status.OK, HOLD)
        self.used[solution.solver] += 1
        self.fallbacks += bool(failures)
        qdot = clamp(np.asarray(solution.qdot, dtype=float), lower, upper)
        message = "; ".join(failures)
        return Solution(qdot, Status.OK, solution.solver, solution.levels, elapsed_us(start), message)

    def reset(self) -> None:
        """Reset every solver of the chain (the counters are kept)."""
        for solver in self.solvers:
            solver.reset()


def _solve_safely(solver: Solver, state: State) -> Solution:
    """``solver.solve(state)``, with a raising solver turned into a failed Solution.

    Any ``Exception`` is caught: the chain exists to survive a faulty member, whatever it raises.
    """
    try:
        return solver.solve(state)
    except Exception as exc:
        return Solution.failed(state.model.nq, solver.name, f"raised {type(exc).__name__}: {exc}")
