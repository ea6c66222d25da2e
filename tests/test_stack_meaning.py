"""One meaning of a stack in every solver: each registry solver honours a user's inequality task at the top
level (the gripper kept above a table plane while its target is driven through it) or refuses the stack when
it is built, naming the task; never a silent skip."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

import robots.baxter as baxter
from taskctl.controller import Controller
from taskctl.solvers import make, names
from taskctl.stack import Stack
from taskctl.task import Constraint, Rows, State, Task
from tasks import FramePose, JointPositionLimits, JointVelocityLimits, MinJointVelocity, Posture

FRAME = "left_gripper"
Z_MIN = 0.05  # [m], 12.6 mm below the gripper at Baxter's neutral pose
DT = 0.01
DROP, MOVE, HOLD = 0.3, 1.0, 0.5  # the target goes 0.3 m down in 1 s (0.3 m/s), then holds 0.5 s
#: How far below the plane the integration may take the gripper [m]: the averaged (trapezoid) rule crosses
#: by ≈ 0.31 mm at 0.3 m/s (half a tick at the speed change), the held-command (Euler) rule by nothing.
INTEGRATION_ERROR = 5e-4
#: Solvers that honour any task (their plane must hold; they may not refuse).
HONOUR_ANY = ("hqp", "icat")


@dataclass(eq=False)
class AbovePlane(Task):
    """A user's task: the frame's height stays above ``z_min`` [m]; the row allows closing half the distance
    to the plane in one period (a one-sided inequality, activation and reference left to the solver)."""

    frame: str = FRAME
    z_min: float = Z_MIN

    def rows(self, state: State) -> Rows:
        z = state.model.frame_pose(self.frame).translation[2]
        A = state.model.frame_jacobian(self.frame)[2:3]
        return Rows.inequality(A, 0.5 * (self.z_min - z) / state.dt)


@dataclass(eq=False)
class AbovePlaneConstraint(AbovePlane, Constraint):
    """The same task, declared a constraint (pose-only solvers then keep its rows)."""


@dataclass(eq=False)
class GripperPoint(Task):
    """A user's equality task: the gripper's position toward ``target`` at ``gain`` [1/s] (3 rows, m/s)."""

    target: np.ndarray
    gain: float = 10.0

    def rows(self, state: State) -> Rows:
        p = state.model.frame_pose(FRAME).translation
        return Rows.equality(state.model.frame_jacobian(FRAME)[:3], self.gain * (self.target - p))


def plane_stack(plane: Task, tracking: str) -> tuple[Stack, object]:
    """The plane at the top level, the tracking task (``pose``: FramePose; ``point``: GripperPoint) below,
    posture (+ minimum velocity) last; returns the stack and a function moving the target to height z."""
    model = baxter.load("left")
    q0 = baxter.neutral("left")
    model.update(q0)
    start = model.frame_pose(FRAME)
    if tracking == "pose":
        task = FramePose(FRAME)

        def move(z: float) -> None:
            task.set_target(pin.SE3(start.rotation, np.array([*start.translation[:2], z])))
    else:
        task = GripperPoint(start.translation.copy())

        def move(z: float) -> None:
            task.target[2] = z

    stack = Stack(
        limits=[JointPositionLimits(), JointVelocityLimits()],
        levels=[[plane], [task], [Posture(q0), (MinJointVelocity(), 1e-2)]],
        model=model,
    )
    return stack, move


def lowest_height(solver_name: str, plane: Task, tracking: str) -> tuple[float, float, int]:
    """Drive the target down through the plane with the controller: ``(lowest gripper height, final
    height, failed ticks)`` [m]. Raises the solver's refusal."""
    stack, move = plane_stack(plane, tracking)
    solver = make(solver_name, stack)
    model = baxter.load("left")
    q = baxter.neutral("left")
    controller = Controller(stack, solver, model, dt_nominal=DT)
    start_z = 0.0626182
    lowest = np.inf
    for k in range(int(round((MOVE + HOLD) / DT))):
        move(start_z - DROP * min(k * DT / MOVE, 1.0))
        q = controller.step(q, k * DT).q_next
        model.update(q)
        lowest = min(lowest, model.frame_pose(FRAME).translation[2])
    return lowest, model.frame_pose(FRAME).translation[2], controller.failures


@pytest.mark.parametrize("tracking", ["pose", "point"])
@pytest.mark.parametrize("declared", [False, True])
@pytest.mark.parametrize("name", names())
def test_every_solver_holds_the_plane_or_refuses(name: str, declared: bool, tracking: str) -> None:
    plane = AbovePlaneConstraint() if declared else AbovePlane()
    try:
        lowest, final, failures = lowest_height(name, plane, tracking)
    except ValueError as refusal:
        assert not name.startswith(HONOUR_ANY), f"{name} must honour any task: {refusal}"
        # the refusal names the task it cannot honour (a weighter: that of its member)
        assert "cannot honour" in str(refusal) and (
            "AbovePlane" in str(refusal) or "GripperPoint" in str(refusal)
        )
        return
    assert failures == 0
    assert lowest >= Z_MIN - INTEGRATION_ERROR, f"{name}: {1e3 * (Z_MIN - lowest):.2f} mm below the plane"
    assert final - Z_MIN < 2e-3, f"{name}: stops {1e3 * (final - Z_MIN):.1f} mm above the plane"


def test_pose_only_solvers_keep_a_declared_constraint_and_refuse_a_plain_task() -> None:
    # the outcome of the parametrized test for the pose-only solvers, stated: they refuse the plain task
    # and the user equality task, and hold the plane once the task is declared a Constraint
    for name in ("analytic6", "jtranspose", "weighter"):
        with pytest.raises(ValueError, match="cannot honour AbovePlane"):
            make(name, plane_stack(AbovePlane(), "pose")[0])
        with pytest.raises(ValueError, match="cannot honour GripperPoint"):
            make(name, plane_stack(AbovePlaneConstraint(), "point")[0])
        make(name, plane_stack(AbovePlaneConstraint(), "pose")[0])
