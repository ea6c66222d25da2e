"""Frame-pose tracking tasks (tasks.tracking): CLIK rows, masks, targets and their validation."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
from rows_fast_path import assert_writes_its_rows, buffers_of

from robots import baxter
from taskctl import Rows, State
from taskctl.reference import Reference
from tasks import FramePose, FramePoseSecondOrder

ARM = baxter.load("left")
Q = np.array([0.2, -0.6, 0.1, 1.2, -0.2, 0.7, 0.3])
FRAME = "left_gripper"


def state(q: np.ndarray = Q, qdot_prev: np.ndarray | None = None, dt: float = 0.01) -> State:
    ARM.update(q)
    return State(ARM, q, np.zeros(7) if qdot_prev is None else qdot_prev, dt)


def offset_target(dp: np.ndarray, drot: np.ndarray) -> pin.SE3:
    ARM.update(Q)
    pose = ARM.frame_pose(FRAME)
    return pin.SE3(pin.exp3(drot) @ pose.rotation, pose.translation + dp)


def test_first_order_rows_are_twist_plus_gain_times_error() -> None:
    task = FramePose(FRAME, gain=5.0)
    twist = np.array([0.01, -0.02, 0.03, 0.1, 0.0, -0.1])
    task.set_target(offset_target(np.array([0.02, 0.0, -0.01]), np.array([0.0, 0.0, 0.05])), twist)
    rows = task.rows(state())
    np.testing.assert_allclose(rows.A, ARM.frame_jacobian(FRAME))
    np.testing.assert_allclose(rows.error, [0.02, 0.0, -0.01, 0.0, 0.0, 0.05], atol=1e-12)
    np.testing.assert_allclose(rows.lower, twist + 5.0 * rows.error)
    assert rows.is_equality and np.all(rows.activation == 1.0)
    np.testing.assert_allclose(rows.feedforward, twist)


def test_first_order_rows_feed_the_twist_averaged_over_the_period() -> None:
    task = FramePose(FRAME, gain=5.0)
    twist, accel = np.array([0.01, -0.02, 0.03, 0.1, 0.0, -0.1]), np.array([1.0, 0.0, -2.0, 0.0, 3.0, 0.0])
    task.set_target(offset_target(np.array([0.02, 0.0, -0.01]), np.zeros(3)), twist, accel)
    rows = task.rows(state(dt=0.02))
    np.testing.assert_allclose(task.mean_twist(0.02), twist + 0.01 * accel)
    np.testing.assert_allclose(rows.lower, twist + 0.01 * accel + 5.0 * rows.error)


def test_closed_loop_converges_exponentially() -> None:
    task = FramePose(FRAME, gain=10.0)
    task.set_target(offset_target(np.array([0.03, -0.02, 0.01]), np.array([0.05, -0.04, 0.02])))
    q, dt = Q.copy(), 0.001
    error0 = np.linalg.norm(task.error(ARM))
    for _ in range(100):  # 0.1 s = one time constant
        rows = task.rows(state(q, dt=dt))
        q = q + dt * np.linalg.lstsq(rows.A, rows.lower, rcond=None)[0]
    ARM.update(q)
    assert np.linalg.norm(task.error(ARM)) == pytest.approx(error0 * np.exp(-1.0), rel=0.02)


@pytest.mark.parametrize(
    ("mask", "kept"),
    [
        ("position", [0, 1, 2]),
        ("orientation", [3, 4, 5]),
        ([True, False, True, False, False, True], [0, 2, 5]),
    ],
)
def test_masks_select_rows(mask, kept: list[int]) -> None:
    full, masked = FramePose(FRAME), FramePose(FRAME, mask=mask)
    target = offset_target(np.array([0.01, 0.02, 0.03]), np.array([0.1, 0.0, 0.0]))
    full.set_target(target)
    masked.set_target(target)
    rows_full, rows = full.rows(state()), masked.rows(state())
    np.testing.assert_allclose(rows.A, rows_full.A[kept])
    np.testing.assert_allclose(rows.lower, rows_full.lower[kept])
    np.testing.assert_allclose(rows.error, rows_full.error[kept])


@pytest.mark.parametrize("mask", ["pos", [True] * 5, [False] * 6, [1, 0, 1, 0, 1, 0]])
def test_bad_masks_are_rejected(mask) -> None:
    with pytest.raises(ValueError):
        FramePose(FRAME, mask=mask)


def test_target_validation() -> None:
    task = FramePose(FRAME)
    with pytest.raises(RuntimeError, match="no target"):
        task.rows(state())
    bad = offset_target(np.zeros(3), np.zeros(3))
    bad.translation = np.array([np.nan, 0.0, 0.0])
    with pytest.raises(ValueError):
        task.set_target(bad)
    with pytest.raises(TypeError):
        task.set_target(np.eye(4))
    good = offset_target(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        task.set_target(good, twist=np.array([np.inf, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError):
        task.set_target(good, accel=np.zeros(5))
    with pytest.raises(ValueError):
        FramePose(FRAME, gain=-1.0)


def test_reference_sets_pose_twist_and_accel() -> None:
    task = FramePoseSecondOrder(FRAME)
    pose = offset_target(np.array([0.0, 0.01, 0.0]), np.zeros(3))
    twist, accel = np.arange(6.0) / 10, np.arange(6.0) / 100
    task.set_target(Reference(0.0, pose, twist, accel))
    assert np.allclose(task.target.translation, pose.translation)
    np.testing.assert_allclose(task.twist, twist)
    np.testing.assert_allclose(task.accel, accel)


def test_set_target_from_model_holds_the_pose() -> None:
    task = FramePose(FRAME)
    state()
    task.set_target_from_model(ARM)
    np.testing.assert_allclose(task.rows(state()).lower, 0.0, atol=1e-12)


def test_the_error_follows_a_new_target_and_the_model_s_updates() -> None:
    task = FramePose(FRAME)
    task.set_target(offset_target(np.array([0.02, 0.0, 0.0]), np.zeros(3)))
    np.testing.assert_allclose(task.error(state().model), [0.02, 0, 0, 0, 0, 0], atol=1e-12)
    task.set_target(offset_target(np.array([0.0, -0.01, 0.0]), np.zeros(3)))
    np.testing.assert_allclose(task.error(state().model), [0, -0.01, 0, 0, 0, 0], atol=1e-12)
    task.target = offset_target(np.zeros(3), np.array([0.0, 0.0, 0.03]))  # (assigned, not set)
    np.testing.assert_allclose(task.error(state().model), [0, 0, 0, 0, 0, 0.03], atol=1e-12)
    moved = Q + 0.1
    ARM.update(moved)
    pose, target = ARM.frame_pose(FRAME), task.target
    expected = np.concatenate(
        [target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)]
    )
    np.testing.assert_allclose(task.error(state(moved).model), expected, atol=1e-12)


def test_second_order_rows_follow_the_discretised_law() -> None:
    kp, kv, dt = 100.0, 20.0, 0.01
    task = FramePoseSecondOrder(FRAME, kp=kp, kv=kv)
    twist, accel = np.array([0.02, 0, 0, 0, 0, 0.1]), np.array([0, 0.1, 0, 0, 0, 0])
    task.set_target(offset_target(np.array([0.01, 0.0, 0.0]), np.zeros(3)), twist, accel)
    qdot_prev = np.array([0.1, -0.2, 0.3, 0.1, 0.2, -0.1, 0.05])
    rows = task.rows(state(qdot_prev=qdot_prev, dt=dt))
    J = ARM.frame_jacobian(FRAME)
    # J̇·q̇ by central differences of the Jacobian along q̇ (LOCAL_WORLD_ALIGNED, base frame).
    h = 1e-6
    ARM.update(Q + h * qdot_prev)
    J_plus = ARM.frame_jacobian(FRAME).copy()
    ARM.update(Q - h * qdot_prev)
    J_minus = ARM.frame_jacobian(FRAME).copy()
    bias = (J_plus - J_minus) / (2 * h) @ qdot_prev
    twist_prev = J @ qdot_prev
    lagged = twist - 0.5 * dt * accel  # the reference's twist at the middle of the last period
    expected = twist_prev + dt * (accel - bias + kv * (lagged - twist_prev) + kp * rows.error)
    np.testing.assert_allclose(rows.lower, expected, atol=1e-7)
    np.testing.assert_allclose(rows.error, [0.01, 0, 0, 0, 0, 0], atol=1e-12)


@pytest.mark.parametrize("mask", [None, "position", [True, False, True, False, False, True]])
def test_fast_path_writes_the_masked_rows(mask) -> None:
    task = FramePose(FRAME, mask=mask, gain=3.0)
    task.set_target(offset_target(np.array([0.01, 0.02, 0.03]), np.array([0.1, 0.0, 0.0])))
    task.twist = np.array([0.1, 0.0, -0.1, 0.0, 0.2, 0.0])
    earlier = task.rows(state())
    assert_writes_its_rows(task, earlier, state(Q + 0.05))


def test_fast_path_declines_another_model_and_an_identity_matrix() -> None:
    task = FramePose(FRAME)
    task.set_target_from_model(state().model)
    out = buffers_of(task.rows(state()))
    wrong_width = Rows(np.zeros((6, 5)), out.lower, out.lower, out.lower, out.lower)
    assert not task.write_rows(state(), wrong_width)
    out.A.flags.writeable = False  # (as the HQP gives a block holding the identity)
    assert not task.write_rows(state(), out)


def test_a_copied_task_reads_its_own_target() -> None:
    task = FramePose(FRAME)
    task.set_target(offset_target(np.array([0.02, 0.0, 0.0]), np.zeros(3)))
    before = task.error(state().model)  # (the target's views are made)
    twin = copy.deepcopy(task)
    twin.target.translation[1] += 0.01  # (in place: the copy's own target)
    np.testing.assert_allclose(twin.error(state().model), before + [0, 0.01, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(task.error(state().model), before, atol=1e-12)


def test_fast_path_follows_another_model_with_the_same_buffers() -> None:
    task = FramePose(FRAME)
    task.set_target(offset_target(np.array([0.02, -0.01, 0.0]), np.array([0.0, 0.05, 0.0])))
    out = buffers_of(task.rows(state()))
    assert task.write_rows(state(), out)  # (the first model's views are kept)
    other = copy.deepcopy(ARM)
    q = Q + 0.1
    other.update(q)
    assert task.write_rows(State(other, q, np.zeros(7), 0.01), out)
    expected = task.rows(State(other, q, np.zeros(7), 0.01))
    np.testing.assert_array_equal(out.A, expected.A)
    np.testing.assert_array_equal(out.lower, expected.lower)
    twin = copy.deepcopy(task)  # (a copy keeps no views on the model's data)
    assert twin.write_rows(state(), out)
    np.testing.assert_array_equal(out.A, task.rows(state()).A)
