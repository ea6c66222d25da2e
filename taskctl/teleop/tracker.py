"""The session's tracker: the standard stack, a registry solver and the controller, one step per reference."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from taskctl.controller import DEFAULT_INTEGRATION, Controller, Integration
from taskctl.model import RobotModel
from taskctl.reference import Reference
from taskctl.solvers import make
from taskctl.stack import Stack
from taskctl.task import Limit, State
from taskctl.teleop.session import Command
from tasks.standard import standard_stack
from tasks.tracking import FrameTarget

EE_FRAME = "left_gripper"
HOLD_RATE = 1e-6
"""The speed bound [rad/s] of a held arm's joints in the solve (not 0: a solver's tolerance above an exact 0
would make the controller scale the whole command, the other arm's too, down to 0)."""


class ControllerTracker:
    """Tracks ``frame`` with ``tasks.standard.standard_stack``, the registry solver ``solver`` and
    ``taskctl.controller.Controller`` (measured and bounded dt, uniform scaling into the hard bounds,
    ``integration`` rule, position clamping). A failed solve holds position, as does a solver that raises; the
    command's status is then ``failed: <reason>``.

    Several frames (both grippers) are tracked together, each from its own reference. A None reference holds
    its frame: the target is the frame's pose at ``q``, at rest, the joints that move that frame alone (its
    arm) are bounded to ``±HOLD_RATE`` by a hard limit added to the stack (:class:`HeldJoints`), so every
    level, collision avoidance included, is solved with that arm standing still, and the command keeps them
    where they are with zero velocity.

    Args:
        model: the robot model.
        solver: a name of ``taskctl.solvers.names()``.
        period: the nominal control period [s] (the first step after a reset).
        frame: the tracked frame, or several (references then come as a tuple, in that order).
        stack: the stack to use instead of ``standard_stack(model, frame)`` (it must have a
            ``FramePose[<frame>]`` task for each frame, e.g. ``tasks.bimanual_stack``).
        integration: the controller's integration rule.
    """

    def __init__(
        self,
        model: RobotModel,
        solver: str = "hqp",
        period: float = 0.01,
        frame: str | Sequence[str] = EE_FRAME,
        stack: Stack | None = None,
        integration: Integration = DEFAULT_INTEGRATION,
    ) -> None:
        self.frames = (frame,) if isinstance(frame, str) else tuple(frame)
        self.stack = standard_stack(model, self.frames) if stack is None else stack
        self.tasks = [self.stack.task(f"FramePose[{name}]") for name in self.frames]
        self.task = self.tasks[0]
        self.arms = _own_joints(model, self.frames)
        self.held = HeldJoints(model.nq)
        self._held: list[int] = []
        if len(self.frames) > 1:
            self.stack.limits.append(self.held)
        self.controller = Controller(
            self.stack, make(solver, self.stack), model, dt_nominal=period, integration=integration
        )

    def reset(self, q: np.ndarray) -> None:
        self.controller.reset()

    def warm_up(self, q: np.ndarray) -> bool:
        """One solve at ``q`` [rad] with every frame held where it is, then forgotten (see
        ``Controller.warm_up``); True when it solved."""
        model = self.controller.model
        model.update(q)
        for task in self.controller.stack.tasks():
            if isinstance(task, FrameTarget):
                task.set_target_from_model(model)
        return self.controller.warm_up(q).ok

    def track(self, q: np.ndarray, t: float, ref: Reference | tuple[Reference, ...]) -> Command:
        refs = (ref,) if isinstance(ref, Reference) else ref
        if len(refs) != len(self.tasks):
            raise ValueError(f"{len(refs)} references for the {len(self.tasks)} frames {self.frames}")
        held = [k for k, reference in enumerate(refs) if reference is None]
        model = self.controller.model
        if held:
            model.update(q)
        if held != self._held:
            self._held = held
            self.held.hold(np.concatenate([self.arms[k] for k in held]) if held else np.zeros(0, dtype=int))
        for task, frame, reference in zip(self.tasks, self.frames, refs, strict=True):
            task.set_target(Reference(t, model.frame_pose(frame)) if reference is None else reference)
        try:
            step = self.controller.step(q, t)
        except Exception as exc:  # noqa: BLE001 - a broken solver must hold the robot, not crash the loop
            return Command(q.copy(), np.zeros_like(q), f"failed: {type(exc).__name__}: {exc}")
        q_next, qdot = step.q_next, step.qdot
        for k in held:
            q_next[self.arms[k]], qdot[self.arms[k]] = q[self.arms[k]], 0.0
        return Command(q_next, qdot, "ok" if step.ok else f"failed: {step.solution.message}")


@dataclass(eq=False)
class HeldJoints(Limit):
    """Hard bounds ``|qdot_j| ≤ HOLD_RATE`` [rad/s] on the held joints, none (±inf) on the others.

    Args:
        n: the number of joints.
    """

    n: int = 0
    _lower: np.ndarray = field(init=False, repr=False)
    _upper: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._lower, self._upper = np.full(self.n, -np.inf), np.full(self.n, np.inf)

    def hold(self, joints: np.ndarray) -> None:
        """Hold the joints of indices ``joints`` (and only those) from the next solve on."""
        self._lower.fill(-np.inf)
        self._upper.fill(np.inf)
        self._lower[joints], self._upper[joints] = -HOLD_RATE, HOLD_RATE

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        return self._lower, self._upper


def _own_joints(model: RobotModel, frames: tuple[str, ...]) -> list[np.ndarray]:
    """Per frame, the indices of the joints that move it and no other of ``frames`` (its arm)."""
    model.update(model.neutral())
    moves = np.array([np.any(model.frame_jacobian(frame) != 0.0, axis=0) for frame in frames])
    return [np.flatnonzero(row & (moves.sum(axis=0) == 1)) for row in moves]
