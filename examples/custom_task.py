"""A custom inequality task: keep the gripper above a table plane (z ≥ height) at the top level.

The pose task below is driven 0.3 m down, through the plane: the gripper stops on the plane and slides
along it, because strict priority lets the pose task use only what the plane leaves free.

    python examples/custom_task.py
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots import baxter
from taskctl import HQP, Constraint, Controller, Rows, Stack, State
from tasks import FramePose, JointPositionLimits, JointVelocityLimits, MinJointVelocity, Posture


@dataclass(eq=False)
class AbovePlane(Constraint):
    """``z(frame) ≥ height`` in the base frame, as the velocity damper ``ż ≥ gain·(height − z)`` [m/s].

    A :class:`~taskctl.task.Constraint` (only inequality rows): every solver keeps it, or refuses the stack.

    Attributes:
        frame: the frame kept above the plane; height: the plane's z [m]; gain: [1/s].
    """

    frame: str
    height: float
    gain: float = 10.0

    def rows(self, state: State) -> Rows:
        """One inequality row: ``J_z·qdot ≥ gain·(height − z)``."""
        model = state.model
        z = model.frame_pose(self.frame).translation[2]
        A = model.frame_jacobian(self.frame)[2:3].copy()
        return Rows.inequality(A, lower=self.gain * (self.height - z))


def main(seconds: float = 3.0) -> dict[str, float]:
    """Run the scenario (kinematic, 100 Hz); the lowest gripper height and the plane's [m]."""
    model = baxter.load("left")
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    model.update(q)
    start = model.frame_pose("left_gripper")
    height = start.translation[2] - 0.1
    pose = FramePose("left_gripper", gain=5.0)
    stack = Stack(
        limits=[JointPositionLimits(), JointVelocityLimits()],
        levels=[[AbovePlane("left_gripper", height)], [pose], [Posture(q), (MinJointVelocity(), 1e-2)]],
    )
    controller = Controller(stack, HQP(stack), model)
    lowest = np.inf
    for k in range(round(seconds / 0.01)):
        depth = min(0.3, 0.15 * k * 0.01)  # the target goes 0.3 m down at 15 cm/s, 0.2 m below the plane
        pose.set_target(pin.SE3(start.rotation, start.translation - [0.0, 0.0, depth]))
        step = controller.step(q, t=0.01 * k)
        q = step.q_next
        model.update(q)
        lowest = min(lowest, model.frame_pose("left_gripper").translation[2])
    print(
        f"plane at z = {height:.4f} m, lowest gripper z = {lowest:.4f} m, failed solves {controller.failures}"
    )
    return {"plane": height, "lowest": lowest, "failures": controller.failures}


if __name__ == "__main__":
    main()
