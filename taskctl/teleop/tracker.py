"""The session's tracker: the standard stack solved by a registry solver, one control tick per reference."""

from __future__ import annotations

import numpy as np

from taskctl.model import RobotModel
from taskctl.reference import Reference
from taskctl.solvers import make
from taskctl.task import State
from taskctl.teleop.session import Command
from tasks.standard import standard_stack

EE_FRAME = "left_gripper"


class StackTracker:
    """Tracks ``frame`` with ``tasks.standard.standard_stack`` and the solver ``solver`` of the registry.

    Each tick: the tracking task gets the reference, the solver returns ``qdot`` [rad/s], which is saturated
    to the velocity limits and integrated over the measured period (Euler) into the next configuration,
    clamped to the position limits. A failed solve (or a solver that raises) holds position, with status
    ``failed: <reason>``.

    Args:
        model: the robot model.
        solver: a name of ``taskctl.solvers.names()``.
        period: the nominal control period [s] (used for the first tick and to bound measured periods).
        frame: the tracked frame.
    """

    def __init__(
        self, model: RobotModel, solver: str = "hqp", period: float = 0.01, frame: str = EE_FRAME
    ) -> None:
        self.model = model
        self.period = period
        self.stack = standard_stack(model, frame)
        self.task = self.stack.task(f"FramePose[{frame}]")
        self.solver = make(solver, self.stack)
        self._qdot = np.zeros(model.nq)
        self._t: float | None = None

    def reset(self, q: np.ndarray) -> None:
        self.stack.reset()
        self.solver.reset()
        self._qdot = np.zeros(self.model.nq)
        self._t = None

    def track(self, q: np.ndarray, t: float, ref: Reference) -> Command:
        dt = (
            self.period
            if self._t is None
            else float(np.clip(t - self._t, 0.2 * self.period, 5 * self.period))
        )
        self._t = t
        self.task.set_target(ref)
        self.model.update(q)
        try:
            solution = self.solver.solve(State(self.model, q, self._qdot, dt, t))
        except Exception as exc:  # noqa: BLE001 - a broken solver must hold the robot, not crash the loop
            return self._hold(q, f"{type(exc).__name__}: {exc}")
        if not solution.ok:
            return self._hold(q, solution.message)
        qdot = np.clip(solution.qdot, -self.model.v_max, self.model.v_max)
        q_next = np.clip(q + qdot * dt, self.model.q_min, self.model.q_max)
        self._qdot = (q_next - q) / dt
        return Command(q_next, self._qdot.copy())

    def _hold(self, q: np.ndarray, reason: str) -> Command:
        self._qdot = np.zeros(self.model.nq)
        return Command(q.copy(), self._qdot.copy(), f"failed: {reason}")
