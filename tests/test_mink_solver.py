"""The mink adapter: the same QP as a direct mink call, the CLIK-equivalent target, limits, bad stacks."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from benchmarks.mink_solver import UNIFORM_SINGULAR_DAMPING, MinkSolver, arm_model, for_baxter
from robots import baxter
from taskctl.solution import Status
from taskctl.stack import Stack
from taskctl.task import State
from tasks.collision import SelfCollisionAvoidance
from tasks.optimization import Posture
from tasks.safety import JointVelocityLimits
from tasks.standard import standard_stack
from tasks.tracking import FramePose

DT = 0.01
Q0 = np.array([0.2, -0.55, 0.1, 1.2, 0.0, 0.9, 0.0])


@pytest.fixture()
def model():
    return baxter.load()


def _state(model, q: np.ndarray) -> State:
    model.update(q)
    return State(model, q, np.zeros(model.nq), DT, 0.0)


def _offset_target(model, stack, q: np.ndarray, twist: np.ndarray | None = None) -> pin.SE3:
    model.update(q)
    pose = model.frame_pose("left_gripper")
    target = pin.SE3(
        pin.exp3(np.array([0.0, 0.02, -0.01])) @ pose.rotation, pose.translation + [0.01, -0.02, 0.005]
    )
    stack.task("FramePose[left_gripper]").set_target(target, twist)
    return target


def test_arm_model_keeps_exactly_the_robot_joints(model) -> None:
    mj = arm_model(mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)), model.joint_names)
    assert tuple(mj.joint(j).name for j in range(mj.njnt)) == model.joint_names and mj.nu == 0
    with pytest.raises(ValueError, match="do not match"):
        arm_model(mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)), ("left_s1", "left_s0"))


def test_solve_equals_a_direct_mink_call(model) -> None:
    stack = standard_stack(model, q_posture=Q0)
    solver = for_baxter(stack, model)
    target = _offset_target(model, stack, Q0)
    solution = solver.solve(_state(model, Q0))
    assert solution.status is Status.OK and solution.solver == "mink" and solution.time_us > 0

    mj = arm_model(mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)), model.joint_names)
    configuration = mink.Configuration(mj, Q0)
    frame = mink.FrameTask("left_gripper", "site", position_cost=1.0, orientation_cost=1.0, gain=10.0 * DT)
    frame.set_target(mink.SE3.from_matrix(target.homogeneous))
    posture = mink.PostureTask(mj, cost=1e-2, gain=1.0 * DT)
    posture.set_target(Q0)
    limits = [
        mink.ConfigurationLimit(mj, gain=0.5),
        mink.VelocityLimit(mj, dict(zip(model.joint_names, model.v_max, strict=True))),
    ]
    damping = stack.levels[1].damping + UNIFORM_SINGULAR_DAMPING  # the tracking level's, and uniform
    expected = mink.solve_ik(configuration, [frame, posture], DT, "daqp", damping=damping, limits=limits)
    np.testing.assert_allclose(solution.qdot, expected, atol=1e-9)


def test_feedforward_makes_it_the_clik_law(model) -> None:
    """With the twist pushed into the target, mink's step is v_ref + K·e to first order."""
    stack = standard_stack(model, q_posture=Q0, min_velocity_weight=1e-12)
    solver = for_baxter(stack, model)
    twist = np.array([0.05, -0.03, 0.02, 0.1, 0.0, -0.1])
    model.update(Q0)
    stack.task("FramePose[left_gripper]").set_target(model.frame_pose("left_gripper"), twist)
    qdot = solver.solve(_state(model, Q0)).qdot
    achieved = model.frame_jacobian("left_gripper") @ qdot
    np.testing.assert_allclose(achieved, twist, atol=2e-3)


def test_commands_respect_the_hard_limits_at_a_joint_limit(model) -> None:
    stack = standard_stack(model, q_posture=Q0)
    solver = for_baxter(stack, model)
    q = Q0.copy()
    q[0] = model.q_max[0]
    model.update(q)
    pose = model.frame_pose("left_gripper")
    column = model.frame_jacobian("left_gripper")[:, 0]
    stack.task("FramePose[left_gripper]").set_target(
        pin.SE3(pose.rotation, pose.translation + 0.05 * column[:3])
    )
    state = _state(model, q)
    qdot = solver.solve(state).qdot
    lower, upper = stack.bounds(state)
    assert np.all(qdot >= lower - 1e-7) and np.all(qdot <= upper + 1e-7)
    assert qdot[0] <= 1e-7


def test_velocity_scale_is_mapped(model) -> None:
    task = FramePose("left_gripper")
    stack = Stack(levels=[[task]], limits=[JointVelocityLimits(scale=0.2)])
    solver = for_baxter(stack, model)
    model.update(Q0)
    pose = model.frame_pose("left_gripper")
    task.set_target(pin.SE3(pose.rotation, pose.translation + [0.3, 0.0, 0.0]))
    qdot = solver.solve(_state(model, Q0)).qdot
    assert np.max(np.abs(qdot) / model.v_max) == pytest.approx(0.2, abs=1e-6)


def test_target_defaults_to_holding_the_current_pose(model) -> None:
    stack = standard_stack(model, q_posture=Q0)
    qdot = for_baxter(stack, model).solve(_state(model, Q0)).qdot
    assert np.max(np.abs(qdot)) < 1e-6


def test_stacks_without_a_mink_equivalent_are_rejected(model) -> None:
    with pytest.raises(ValueError, match="frame-tracking"):
        for_baxter(Stack(levels=[[Posture(Q0)]]), model)
    with pytest.raises(ValueError, match="more than one"):
        for_baxter(
            Stack(levels=[[FramePose("left_gripper"), FramePose("left_gripper", name="again")]]), model
        )
    mj_right = arm_model(mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)), baxter.joint_names("right"))
    with pytest.raises(ValueError, match="differ"):
        MinkSolver(standard_stack(model), model, mj_right)


def test_a_failed_qp_is_a_failed_solution(model) -> None:
    stack = standard_stack(model, q_posture=Q0)
    solver = for_baxter(stack, model)
    state = _state(model, Q0)
    bad = State(model, np.full(7, np.nan), np.zeros(7), DT)
    solution = solver.solve(bad)
    assert solution.status is Status.FAILED and not solution.qdot.any()
    assert solver.solve(state).ok


def test_self_collision_avoidance_is_mink_collision_avoidance_on_the_same_pairs() -> None:
    """The mapped limit bounds each near pair's step like the task's plain velocity damper (no smooth entry:
    ``entry_speed = approach_speed``): ``Δd ≥ lower·dt``."""
    model = baxter.load("left")
    task = SelfCollisionAvoidance(model, entry_speed=SelfCollisionAvoidance.approach_speed)
    q = np.array([-0.36, -0.71, -0.26, 2.57, -0.48, 1.28, 0.0])  # the gripper against the torso
    model.update(q)
    state = State(model, q, np.zeros(7), 0.01)
    rows = task.rows(state)
    assert rows.m > 0
    solver = for_baxter(standard_stack(model), model)
    solver.stack.task("FramePose[left_gripper]").set_target_from_model(model)
    assert solver.solve(state).ok
    limit = next(lim for lim in solver._limits if isinstance(lim, mink.CollisionAvoidanceLimit))
    constraint = limit.compute_qp_inequalities(solver._configuration, state.dt)
    active = np.isfinite(constraint.h)
    # Same pairs in range: mink drops only the shoulder's pairs with bodies welded to the world.
    names = [task.pair_names[k] for k in range(len(task.pair_names))]
    mink_pairs = [tuple(p) for p in np.array(limit.geom_id_pairs)[active].tolist()]
    assert rows.m >= active.sum() > 0
    # Each mink row, per unit of step Δq = qdot·dt, is the task's: G·Δq ≤ h ⇔ (−G/dt)·qdot ≥ −h/dt.
    near, distances, *_ = task.nearest(state, task.influence_distance)
    lookup = {tuple(sorted(_mujoco_geoms(limit.model, names[k]))): i for i, k in enumerate(near)}
    checked = 0
    for row, bound, pair in zip(constraint.G[active], constraint.h[active], mink_pairs, strict=True):
        i = lookup[pair]
        if distances[i] <= 0:
            continue  # (mink flips its row's sign inside; the bound below says the same)
        np.testing.assert_allclose(-row, rows.A[i], atol=5e-3)
        # Below d_s mink only stops the approach (ḋ ≥ 0); the task pushes apart (lower > 0).
        expected = rows.lower[i] if distances[i] > task.security_distance else 0.0
        assert -bound / state.dt == pytest.approx(expected, rel=1e-2, abs=1e-3)
        checked += 1
    assert checked > 0


def _mujoco_geoms(mj: mujoco.MjModel, pair: tuple[str, str]) -> tuple[int, int]:
    ids = []
    for name in pair:
        body, k = name.rsplit("Geom_", 1)
        ids.append(int(mj.body_geomadr[mj.body(body).id]) + int(k))
    return tuple(ids)
