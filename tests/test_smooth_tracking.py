"""Issue 15's goal: every first- and second-order tracking law, in the HQP and in the iCAT variants, follows a
smooth reference read from a CSV (``csv-smooth``: FK of a smooth joint motion, 50 Hz rows) within 1 mm RMS,
kinematically (q integrated by the controller), errors measured as the benchmark measures them."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.scenarios import build
from robots import baxter
from taskctl import HQP, Controller, Stack
from taskctl.geometry import pose_error
from taskctl.solvers import make
from tasks import standard_stack
from tasks.tracking import FramePoseSecondOrder

FRAME = "left_gripper"


def _second_order_stack(stack: Stack) -> Stack:
    """The standard stack with the tracking level's FramePose replaced by a FramePoseSecondOrder."""
    levels = [[(t, w) for t, w in level.tasks] for level in stack.levels]
    levels[1] = [(FramePoseSecondOrder(FRAME, name=f"FramePose[{FRAME}]"), 1.0)]
    return Stack(
        levels,
        stack.limits,
        damping=[lvl.damping for lvl in stack.levels],
        singular_damping=[lvl.singular_damping for lvl in stack.levels],
        singular_threshold=[lvl.singular_threshold for lvl in stack.levels],
    )


def _rms_error(solver: str) -> float:
    model = baxter.load()
    scenario = build("csv-smooth", model)
    stack = standard_stack(model, q_posture=scenario.q0)
    if solver == "hqp-ik2":
        stack = _second_order_stack(stack)
        controller = Controller(stack, HQP(stack), model)
    else:
        controller = Controller(stack, make(solver, stack), model)
    task = stack.task(f"FramePose[{FRAME}]")
    q, errors = scenario.q0.copy(), []
    for k in range(int(round(scenario.duration / 0.01)) + 1):
        ref = scenario.source.at(0.01 * k)
        model.update(q)
        errors.append(np.linalg.norm(pose_error(ref.pose, model.frame_pose(FRAME))[:3]))
        task.set_target(ref)
        step = controller.step(q, 0.01 * k)
        assert step.ok, step.solution.message
        q = step.q_next
    return float(np.sqrt(np.mean(np.square(errors))))


@pytest.mark.slow
@pytest.mark.parametrize(
    "solver", ["hqp", "hqp-ik2", "icat-ik1-minvel", "icat-ik2-minvel", "icat-ik2-posture"]
)
def test_a_smooth_csv_reference_is_tracked_within_a_millimetre(solver: str) -> None:
    assert _rms_error(solver) < 1e-3
