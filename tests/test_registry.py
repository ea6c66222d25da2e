"""Solver registry: every name builds a working solver on the standard stack; unknown names are refused."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from solver_cases import TASK, arm_stack, make_state

from taskctl.solution import Solver
from taskctl.solvers import DEFAULT_CHAIN, SOFAR_2020, Weighter, describe, make, names

EXPECTED = {
    "hqp",
    "hqp-proxqp",
    "hqp-osqp",
    "icat",
    "icat-ik1-minvel",
    "icat-ik1-posture",
    "icat-ik2-minvel",
    "icat-ik2-posture",
    "analytic6",
    "jtranspose",
    "weighter",
}


def test_names_and_descriptions() -> None:
    assert set(names()) == EXPECTED and len(names()) == len(EXPECTED)
    descriptions = describe()
    assert list(descriptions) == names()
    assert all(text and "\n" not in text for text in descriptions.values())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_solver_builds_and_solves_the_standard_stack(name: str) -> None:
    model, q0, stack = arm_stack()
    pose = model.frame_pose("left_gripper")
    stack.task(TASK).set_target(pin.SE3(pose.rotation, pose.translation + [0.005, -0.004, 0.003]))
    state = make_state(model, q0)
    solver = make(name, stack)
    assert isinstance(solver, Solver) and solver.name == name
    solution = solver.solve(state)
    assert solution.ok, solution.message
    assert solution.solver == (DEFAULT_CHAIN[0] if name == "weighter" else name)
    lower, upper = stack.bounds(state)
    assert np.all(solution.qdot >= lower) and np.all(solution.qdot <= upper)
    twist = model.frame_jacobian("left_gripper") @ solution.qdot
    assert twist[:3] @ [0.005, -0.004, 0.003] > 0  # every solver moves the gripper toward the target


def test_options_reach_the_constructor() -> None:
    stack = arm_stack()[2]
    assert make("jtranspose", stack, dead_band=0.5).dead_band == 0.5
    assert make("icat-ik2-minvel", stack, regularization=SOFAR_2020).regularization is SOFAR_2020
    chain = make("weighter", stack, chain=("hqp", "jtranspose"))
    assert isinstance(chain, Weighter) and [s.name for s in chain.solvers] == ["hqp", "jtranspose"]


def test_unknown_names_are_refused_with_the_list() -> None:
    stack = arm_stack()[2]
    with pytest.raises(ValueError, match="registered solvers: hqp, hqp-proxqp"):
        make("icat-ik3", stack)
    with pytest.raises(ValueError, match="unknown solver"):
        make("weighter", stack, chain=("hqp", "nope"))
    with pytest.raises(ValueError, match="cannot chain itself"):
        make("weighter", stack, chain=("weighter",))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    fraction=arrays(np.float64, 7, elements=st.floats(0.0, 1.0)),
    offset=arrays(np.float64, 6, elements=st.floats(-0.3, 0.3)),
    qdot_prev=arrays(np.float64, 7, elements=st.floats(-1.0, 1.0)),
)
def test_every_solver_stays_finite_and_inside_the_hard_bounds(
    fraction: np.ndarray, offset: np.ndarray, qdot_prev: np.ndarray
) -> None:
    model, _, stack = arm_stack()
    q = model.q_min + fraction * (
        model.q_max - model.q_min
    )  # anywhere in the limits, also in the margin band
    state = make_state(model, q, qdot_prev=qdot_prev)
    pose = model.frame_pose("left_gripper")
    stack.task(TASK).set_target(pin.SE3(pin.exp3(offset[3:]) @ pose.rotation, pose.translation + offset[:3]))
    lower, upper = stack.bounds(state)
    for name in sorted(EXPECTED):
        solution = make(name, stack).solve(state)
        # the closed-form solvers always succeed here; an HQP backend may report a failure (zero command)
        assert solution.ok or name.startswith("hqp"), f"{name}: {solution.message}"
        assert np.all(np.isfinite(solution.qdot)), name
        assert np.all(solution.qdot >= lower) and np.all(solution.qdot <= upper), name
