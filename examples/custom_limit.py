"""A custom hard limit: slower speed caps on some joints (e.g. a wrist with a camera cable), which every
level of every solver must respect, like the built-in joint limits.

    python examples/custom_limit.py
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from robots import baxter
from taskctl import HQP, Controller, Limit, State
from tasks import standard_stack


@dataclass(eq=False)
class JointSpeedCaps(Limit):
    """``|qdot_i| ≤ cap_i`` for the named joints [rad/s]; the other joints are left free (±inf).

    Attributes:
        caps: joint name -> speed cap [rad/s] (positive).
    """

    caps: Mapping[str, float] = field(default_factory=dict)

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """``(−caps, caps)`` on qdot, ±inf for the joints without a cap."""
        upper = np.full(state.model.nq, np.inf)
        for name, cap in self.caps.items():
            if not cap > 0:
                raise ValueError(f"{self.name}: the cap of {name} must be positive, got {cap}")
            upper[state.model.joint_names.index(name)] = cap
        return -upper, upper


def main(seconds: float = 4.0) -> dict[str, float]:
    """Reach a pose 10 cm away and turned 0.6 rad with the wrist capped at 0.2 rad/s; the fastest wrist
    command [rad/s] and the final pose error [m, rad]."""
    model = baxter.load("left")
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    stack = standard_stack(model)
    stack.limits.append(JointSpeedCaps(caps={"left_w0": 0.2, "left_w2": 0.2}))
    controller = Controller(stack, HQP(stack), model)
    model.update(q)
    start = model.frame_pose("left_gripper")
    pose = stack.task("FramePose[left_gripper]")
    capped = [model.joint_names.index(name) for name in ("left_w0", "left_w2")]
    fastest = 0.0
    for k in range(round(seconds / 0.01)):
        pose.set_target(
            pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.6])) @ start.rotation, start.translation + [0, 0.1, 0])
        )
        step = controller.step(q, t=0.01 * k)
        q = step.q_next
        fastest = max(fastest, float(np.abs(step.qdot[capped]).max()))
    model.update(q)
    error = np.linalg.norm(pose.error(model))
    print(f"fastest capped wrist command {fastest:.4f} rad/s (cap 0.2), final pose error {error:.2e} m, rad")
    return {"fastest": fastest, "error": error, "failures": controller.failures}


if __name__ == "__main__":
    main()
