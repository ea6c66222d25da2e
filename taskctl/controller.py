"""The control loop step: model update, solve, uniform scaling into the stack's hard bounds, integration,
position clamping.

Time ``t`` is a monotonic clock [s]; the control period of a step is the measured time since the previous
step, bounded to ``[dt_min, dt_max]`` (the first step after construction or ``reset`` uses ``dt_nominal``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from taskctl.hqp import HQP
from taskctl.model import RobotModel
from taskctl.solution import Solution, Solver, Status
from taskctl.stack import Stack
from taskctl.task import State
from taskctl.transition import DEFAULT_DURATION, BlendedSolver

LOG = logging.getLogger(__name__)

Integration = Literal["euler", "trapezoid"]
INTEGRATIONS: tuple[Integration, ...] = ("euler", "trapezoid")
DEFAULT_INTEGRATION: Integration = "euler"
"""The default rule, chosen by ``taskctl bench track`` run with both (see the README)."""
SCALE_TOL = 1e-9
"""A command scaled by less than this fraction does not count as scaled (solver tolerances)."""


@dataclass
class Step:
    """One control step.

    Attributes:
        qdot: the joint velocity command [rad/s]: the solver's times ``scale`` (zero when the solve failed).
        q_next: the integrated joint positions [rad], within the model's position limits.
        dt: the control period used [s].
        solution: the solver's result (its ``qdot`` before scaling).
        scale: the uniform factor in [0, 1] applied to the whole solver command to bring it inside the stack's
            hard bounds (1 when it already was; every task row then holds as solved).
    """

    qdot: np.ndarray
    q_next: np.ndarray
    dt: float
    solution: Solution
    scale: float = 1.0

    @property
    def ok(self) -> bool:
        """True when the solve succeeded (otherwise the command is the safe zero velocity)."""
        return self.solution.ok

    @property
    def scaled(self) -> bool:
        """True when the controller shrank the solver's command (a solver left the stack's hard bounds)."""
        return self.scale < 1.0 - SCALE_TOL


class Controller:
    """Runs a solver on a stack at every tick and integrates its command.

    The controller never changes the direction of what the solver decided. A command outside the stack's
    hard bounds (``stack.bounds``: a solver that does not honour them) is scaled as a whole by the largest
    factor in [0, 1] that brings it inside every bound containing zero, counted in ``scaled``, reported in
    the step and logged (level INFO); a stack without limits bounds nothing (the model's ``v_max`` binds
    only through a ``JointVelocityLimits``).

    Integration (``integration``): ``"euler"`` ``q + dt·qdot`` is exact for the command held over the period
    (what the task rows assume, so inequalities such as a plane hold); ``"trapezoid"`` ``q + dt·(qdot +
    qdot_prev)/2`` is the 2020 rule (Euler on the first step after construction or a reset). The result is
    clamped to the model's position limits. A failed solve holds the position with zero velocity, is counted
    in ``failures``, logged with its reason (logger ``taskctl.controller``, level WARNING) and reported in
    the step. A *degraded* solve (ok, but some levels reported ``Status.FAILED``: the HQP keeps the levels
    above a level no backend could solve) is counted in ``degraded`` and logged the same way.

    Args:
        stack: the task stack.
        solver: a Solver on that stack, or None for ``HQP(stack)``.
        model: the robot model the tasks read.
        dt_nominal: control period of a first step [s].
        dt_min, dt_max: bounds of the measured control period [s].
        integration: ``"euler"`` (default) or ``"trapezoid"``.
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
        integration: Integration = DEFAULT_INTEGRATION,
    ) -> None:
        if not 0 < dt_min <= dt_nominal <= dt_max < math.inf:
            raise ValueError(f"need 0 < dt_min <= dt_nominal <= dt_max, got {dt_min}, {dt_nominal}, {dt_max}")
        if integration not in INTEGRATIONS:
            raise ValueError(f"integration must be one of {', '.join(INTEGRATIONS)}, got {integration!r}")
        self.stack = stack
        self.solver = HQP(stack) if solver is None else solver
        self.model = model
        self.dt_nominal, self.dt_min, self.dt_max = dt_nominal, dt_min, dt_max
        self.integration: Integration = integration
        self.failures = 0
        self.degraded = 0
        self.scaled = 0
        self.steps = 0
        self._t_prev: float | None = None
        self._qdot_prev = np.zeros(model.nq)

    def reset(self) -> None:
        """Forget all history: previous time and command (the next step is an Euler step at ``dt_nominal``),
        the solver's warm starts and the tasks' internal state. ``failures``, ``degraded``, ``scaled`` and
        ``steps`` keep counting. A running transition ends: the changed stack is used from now on."""
        self._finish_transition()
        self._t_prev = None
        self._qdot_prev = np.zeros(self.model.nq)
        self.solver.reset()
        self.stack.reset()

    def warm_up(self, q: np.ndarray) -> Step:
        """Take one step at ``q`` [rad] and forget it (as ``reset`` does; the counters are left as they were):
        the numba kernels are compiled (on a first run, 10–25 s) or loaded from their cache and the solver's
        buffers are built, so that the first step of a real-time loop runs at its normal speed. The tasks
        need their targets; returns the step (``ok`` tells whether the stack solves at ``q``)."""
        counts = self.steps, self.failures, self.degraded, self.scaled
        step = self.step(q, 0.0)
        self.reset()
        self.steps, self.failures, self.degraded, self.scaled = counts
        return step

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
            ValueError: for a non-finite or wrongly shaped ``q``, a non-finite or non-numeric ``t``, or ``t``
                earlier than the previous step's.
        """
        q = self.model.update(q)  # (validates q)
        t = _seconds(t)
        dt = self._period(t)
        first = self._t_prev is None
        state = State(self.model, q, self._qdot_prev, dt, t)
        solution = self.solver.solve(state)
        if isinstance(self.solver, BlendedSolver) and self.solver.done(t):
            self._finish_transition()
        self._t_prev = t
        self.steps += 1
        if not solution.ok:
            self.failures += 1
            LOG.warning("solve failed at t = %.4f s (%s): %s", t, solution.solver, solution.message)
            self._qdot_prev = np.zeros(self.model.nq)
            q_hold = np.minimum(np.maximum(q, self.model.q_min), self.model.q_max)
            return Step(self._qdot_prev.copy(), q_hold, dt, solution)
        if any(level.status is Status.FAILED for level in solution.levels):
            self.degraded += 1
            LOG.warning("degraded solve at t = %.4f s (%s): %s", t, solution.solver, solution.message)
        scale = self._scale(solution.qdot, state) if self.stack.limits else 1.0
        qdot = solution.qdot * scale
        if scale < 1.0 - SCALE_TOL:
            self.scaled += 1
            LOG.info("t = %.4f s: %s left the hard bounds; command scaled by %.6f", t, solution.solver, scale)
        rate = qdot if first or self.integration == "euler" else 0.5 * (qdot + self._qdot_prev)
        q_next = np.minimum(np.maximum(q + dt * rate, self.model.q_min), self.model.q_max)
        self._qdot_prev = qdot
        return Step(qdot.copy(), q_next, dt, solution, scale)

    def _scale(self, qdot: np.ndarray, state: State) -> float:
        """The largest factor in [0, 1] keeping ``scale·qdot`` inside every hard bound that contains zero."""
        lower, upper = self.stack.bounds(state)
        over, under = qdot > upper, qdot < lower
        if not (over.any() or under.any()):
            return 1.0
        over &= upper >= 0.0
        under &= lower <= 0.0
        ratios = np.concatenate([upper[over] / qdot[over], lower[under] / qdot[under]])
        return float(min(1.0, ratios.min(initial=1.0)))

    def _finish_transition(self) -> None:
        while isinstance(self.solver, BlendedSolver):
            self.solver = self.solver.target

    def _period(self, t: float) -> float:
        if self._t_prev is None:
            return self.dt_nominal
        if t < self._t_prev:
            raise ValueError(f"time went backwards: t = {t} s after {self._t_prev} s")
        return min(max(t - self._t_prev, self.dt_min), self.dt_max)


def _seconds(t: object) -> float:
    """``t`` as a finite float [s]: any real number (Python or numpy: ``np.int64``, ``np.float32`` …)."""
    if isinstance(t, bool) or not isinstance(t, int | float | np.integer | np.floating):
        raise ValueError(f"t must be a real number of seconds, got {type(t).__name__} {t!r}")
    value = float(t)
    if not math.isfinite(value):
        raise ValueError(f"t must be finite, got {value}")
    return value
