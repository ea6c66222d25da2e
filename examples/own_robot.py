"""Your own robot from its URDF: load it with its limits, build the standard stack, reach a point.

By default the Franka Panda of the ``example-robot-data`` package (``pip install example-robot-data``);
give another URDF, its controlled joints and its end-effector link on the command line:

    python examples/own_robot.py [ROBOT.urdf JOINT1,JOINT2,... EE_LINK]

Joints not listed are locked at 0 (clipped into their limits), e.g. the Panda's fingers.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robots.catalog import example_robot_data
from taskctl import HQP, Controller, RobotModel
from tasks import standard_stack


def main(argv: Sequence[str] = (), seconds: float = 2.0) -> dict[str, float]:
    """Reach 10 cm forward and 5 cm down from the middle of the joint ranges; the final pose error."""
    if argv:
        path, joints, ee = argv[0], argv[1].split(","), argv[2]
    else:
        path, joints, ee = example_robot_data("panda_description/urdf/panda.urdf"), None, "panda_hand_tcp"
        joints = [f"panda_joint{i}" for i in range(1, 8)]
    model = RobotModel.from_urdf(path, joints, [ee])
    print(model)
    print("q_min", model.q_min.round(3), "\nq_max", model.q_max.round(3), "\nv_max", model.v_max.round(3))
    q = (model.q_min + model.q_max) / 2  # (finite: the file or you gave every limit)
    stack = standard_stack(model, ee, q)
    controller = Controller(stack, HQP(stack), model)
    model.update(q)
    start = model.frame_pose(ee)
    stack.task(f"FramePose[{ee}]").set_target(pin.SE3(start.rotation, start.translation + [0.1, 0.0, -0.05]))
    for k in range(round(seconds / 0.01)):
        q = controller.step(q, t=0.01 * k).q_next
    model.update(q)
    error = np.linalg.norm(stack.task(f"FramePose[{ee}]").error(model))
    print(f"pose error after {seconds:.1f} s: {error:.2e} (m, rad), failed solves {controller.failures}")
    return {"error": error, "failures": controller.failures}


if __name__ == "__main__":
    main(sys.argv[1:])
