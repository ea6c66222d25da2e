"""The control loop step: model update, solve, velocity saturation, integration, position clamping.

Time ``t`` is a monotonic clock [s]; the control period of a step is the measured time since the previous
step, bounded to ``[dt_min, dt_max]`` (the first step after construction or ``reset`` uses ``dt_nominal``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taskctl.hqp import HQP
from taskctl.model import RobotModel
from taskctl.solution import Solution, Solver
from taskctl.stack import Stack
from taskctl.task import State
from taskctl.transition import DEFAULT_DURATION, BlendedSolver


@dataclass
class Step:
    """One control step.

    Attributes:
        qdot: the joint velocity command [rad/s] (zero when the solve failed), within ``±v_max``.
        q_next: the integrated joint positions [rad], within the position limits.
        dt: the control period used [s].
        solution: the solver's result (its ``qdot`` before saturation).
    """

    qdot: np.ndarray
    q_next: np.ndarray
    dt: float
    solution: Solution

    @property
    def ok(self) -> bool:
        """True when the solve succeeded (otherwise the command is the safe zero velocity)."""
        return self.solution.ok


class Controller:
    """Runs a solver on a stack at every tick and integrates its command.

    Integration is trapezoidal, ``q + dt·(qdot + qdot_prev)/2``, except on the first step after construction
    or a reset (Euler, ``q + dt·qdot``); the result is clamped to the model's position limits. A failed solve
    holds the position with zero velocity, is counted in ``failures`` and is reported in the step's solution.

    Args:
        stack: the task stack.
        solver: a Solver on that stack, or None for ``HQP(stack)``.
        model: the robot model the tasks read.
        dt_nominal: control period of a first step [s].
        dt_min, dt_max: bounds of the measured control period [s].
    """

    def __init__(
        self,
        stack: Stack,
        solver: Solver | None,
        model: RobotModel,
        *,
        dt_nominal: float = 0.01,
        dt_min: float = 1e-4,
        dt_max: float = 0.1,
    ) -> None:
        if not 0 < dt_min <= dt_nominal <= dt_max < math.inf:
            raise ValueError(f"need 0 < dt_min <= dt_nominal <= dt_max, got {dt_min}, {dt_nominal}, {dt_max}")
        self.stack = stack
        self.solver = HQP(stack) if solver is None else solver
        self.model = model
        self.dt_nominal, self.dt_min, self.dt_max = dt_nominal, dt_min, dt_max
        self.failures = 0
        self.steps = 0
        self._t_prev: float | None = None
        self._qdot_prev = np.zeros(model.nq)

    def reset(self) -> None:
        """Forget all history: previous time and command (the next step is an Euler step at ``dt_nominal``),
        the solver's warm starts and the tasks' internal state. ``failures`` and ``steps`` keep counting. A
        running transition ends: the changed stack is used from the next step on."""
        self._finish_transition()
        self._t_prev = None
        self._qdot_prev = np.zeros(self.model.nq)
        self.solver.reset()
        self.stack.reset()

    def switch(self, solver: Solver, duration: float = DEFAULT_DURATION) -> None:
        """Change to ``solver`` (on a changed stack: a task added, removed or re-masked; the same hard limits)
        without a velocity step: from the next step on, the command ramps from the current solver's to the new
        one's over ``duration`` seconds (0: a hard switch), see :class:`taskctl.transition.BlendedSolver`.
        ``stack`` is the new one at once (targets set on tasks the two stacks share reach both solves)."""
        solver.reset()
        self.solver = BlendedSolver(self.solver, solver, duration)
        self.stack = solver.stack

    def step(self, q: np.ndarray, t: float) -> Step:
        """One control step from the measured joint positions ``q`` [rad] at time ``t`` [s].

        Raises:
            ValueError: for a non-finite or wrongly shaped ``q``, a non-finite ``t``, or ``t`` earlier than
                the previous step's.
        """
        q = self.model.update(q)  # (validates q)
        dt = self._period(t)
        first = self._t_prev is None
        solution = self.solver.solve(State(self.model, q, self._qdot_prev, dt, t))
        if isinstance(self.solver, BlendedSolver) and self.solver.done(t):
            self._finish_transition()
        self._t_prev = float(t)
        self.steps += 1
        if not solution.ok:
            self.failures += 1
            self._qdot_prev = np.zeros(self.model.nq)
            q_hold = np.minimum(np.maximum(q, self.model.q_min), self.model.q_max)
            return Step(self._qdot_prev.copy(), q_hold, dt, solution)
        v_max = self.model.v_max
        qdot = np.minimum(np.maximum(solution.qdot, -v_max), v_max)
        rate = qdot if first else 0.5 * (qdot + self._qdot_prev)
        q_next = np.minimum(np.maximum(q + dt * rate, self.model.q_min), self.model.q_max)
        self._qdot_prev = qdot
        return Step(qdot.copy(), q_next, dt, solution)

    def _finish_transition(self) -> None:
        while isinstance(self.solver, BlendedSolver):
            self.solver = self.solver.target

    def _period(self, t: float) -> float:
        if not isinstance(t, int | float | np.floating) or not math.isfinite(t):
            raise ValueError(f"t must be a finite time in seconds, got {t!r}")
        if self._t_prev is None:
            return self.dt_nominal
        if t < self._t_prev:
            raise ValueError(f"time went backwards: t = {t} s after {self._t_prev} s")
        return min(max(t - self._t_prev, self.dt_min), self.dt_max)
