"""taskctl.model.RobotModel on the Baxter arm: validation, caching, Jacobians against finite differences."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import robots.baxter as baxter
import taskctl.model
from robots import catalog
from taskctl import RobotModel
from taskctl.geometry import point_jacobian_into

GRIPPER = "left_gripper"


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return baxter.load("left")


def _configuration(seed: int) -> np.ndarray:
    robot = baxter.load("left")
    return np.random.default_rng(seed).uniform(robot.q_min, robot.q_max)


unit_vectors = arrays(np.float64, 7, elements=st.floats(-1.0, 1.0))


def test_update_is_cached_per_configuration(robot: RobotModel, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    compute = pin.computeJointJacobians
    monkeypatch.setattr(taskctl.model.pin, "computeJointJacobians", lambda *a: calls.append(1) or compute(*a))
    q = _configuration(1)
    robot.update(q)
    robot.update(q.copy())
    assert len(calls) == 1
    robot.update(q + 1e-9)
    assert len(calls) == 2
    np.testing.assert_array_equal(robot.q, q + 1e-9)


def test_q_property_is_a_copy(robot: RobotModel) -> None:
    robot.update(np.zeros(7))
    robot.q[:] = 1.0
    np.testing.assert_array_equal(robot.q, np.zeros(7))


def test_frame_pose_is_a_copy_of_the_last_update(robot: RobotModel) -> None:
    robot.update(np.zeros(7))
    pose = robot.frame_pose(GRIPPER)
    robot.update(_configuration(2))
    np.testing.assert_allclose(pose.translation, [0.908972, 1.103976, 0.320976], atol=1e-6)


def test_frame_placement_views_follow_every_update(robot: RobotModel) -> None:
    robot.update(robot.neutral())
    R, p = robot.frame_placement("left_gripper")
    assert not (R.flags.writeable or p.flags.writeable)
    assert robot.frame_placement("left_gripper")[0] is R  # (the same views at every call)
    q = robot.neutral() + 0.3
    robot.update(q)
    pose = robot.frame_pose("left_gripper")
    np.testing.assert_array_equal(R, pose.rotation)
    np.testing.assert_array_equal(p, pose.translation)
    with pytest.raises(KeyError, match="unknown frame"):
        robot.frame_placement("no_such_frame")


@settings(max_examples=40, deadline=None)
@given(q=arrays(np.float64, 7, elements=st.floats(-1.5, 1.5)), direction=unit_vectors)
def test_frame_jacobian_is_the_derivative_of_the_pose(q: np.ndarray, direction: np.ndarray) -> None:
    robot = baxter.load("left")
    h = 1e-6
    robot.update(q)
    jacobian = robot.frame_jacobian(GRIPPER)
    robot.update(q + h * direction)
    ahead = robot.frame_pose(GRIPPER)
    robot.update(q - h * direction)
    behind = robot.frame_pose(GRIPPER)
    linear = (ahead.translation - behind.translation) / (2 * h)
    angular = pin.log3(ahead.rotation @ behind.rotation.T) / (2 * h)  # world-frame angular velocity
    np.testing.assert_allclose(jacobian @ direction, np.r_[linear, angular], atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(q=arrays(np.float64, 7, elements=st.floats(-1.5, 1.5)), qdot=unit_vectors)
def test_jacobian_dot_qdot_is_the_time_derivative_of_jacobian_times_qdot(
    q: np.ndarray, qdot: np.ndarray
) -> None:
    robot = baxter.load("left")
    h = 1e-6

    def twist(at: np.ndarray) -> np.ndarray:
        robot.update(at)
        return robot.frame_jacobian(GRIPPER) @ qdot

    expected = (twist(q + h * qdot) - twist(q - h * qdot)) / (2 * h)
    np.testing.assert_allclose(robot.frame_jacobian_dot_qdot(GRIPPER, q, qdot), expected, atol=1e-6)


def test_jacobian_dot_qdot_is_zero_at_rest_and_quadratic_in_speed(robot: RobotModel) -> None:
    q = _configuration(3)
    qdot = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_allclose(
        robot.frame_jacobian_dot_qdot(GRIPPER, q, np.zeros(7)), np.zeros(6), atol=1e-15
    )
    np.testing.assert_allclose(
        robot.frame_jacobian_dot_qdot(GRIPPER, q, 2 * qdot),
        4 * robot.frame_jacobian_dot_qdot(GRIPPER, q, qdot),
    )


def test_jacobian_dot_qdot_leaves_the_cached_kinematics_alone(robot: RobotModel) -> None:
    q = _configuration(4)
    robot.update(q)
    before = robot.frame_jacobian(GRIPPER).copy()
    robot.frame_jacobian_dot_qdot(GRIPPER, np.zeros(7), np.ones(7))
    np.testing.assert_array_equal(robot.frame_jacobian(GRIPPER), before)
    np.testing.assert_array_equal(robot.q, q)


@pytest.mark.parametrize("qdot", [np.zeros(6), np.r_[np.zeros(6), np.nan]], ids=["shape", "nan"])
def test_jacobian_dot_qdot_rejects_bad_velocities(robot: RobotModel, qdot: np.ndarray) -> None:
    with pytest.raises(ValueError, match="qdot"):
        robot.frame_jacobian_dot_qdot(GRIPPER, np.zeros(7), qdot)


def test_unknown_frame_raises_key_error_listing_frames(robot: RobotModel) -> None:
    with pytest.raises(KeyError, match="left_wrist"):
        robot.frame_id("left_hand")


def test_neutral_clips_zero_into_the_limits() -> None:
    model = baxter.load("left").model
    q_min = np.full(7, -1.0)
    q_min[3] = 0.2
    robot = RobotModel(model, q_min, np.full(7, 1.0), np.ones(7), [GRIPPER])
    np.testing.assert_array_equal(robot.neutral(), [0, 0, 0, 0.2, 0, 0, 0])


@pytest.mark.parametrize(
    ("q_min", "q_max", "v_max", "message"),
    [
        (np.zeros(7), np.zeros(7), np.ones(7), "below"),
        (-np.ones(7), np.ones(7), np.zeros(7), "positive"),
        (-np.ones(6), np.ones(7), np.ones(7), "length 7"),
        (np.r_[-np.ones(6), np.nan], np.ones(7), np.ones(7), "finite"),
    ],
)
def test_constructor_validates_limits(
    q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        RobotModel(baxter.load("left").model, q_min, q_max, v_max, [GRIPPER])


def test_constructor_rejects_unknown_end_effectors_and_non_revolute_models() -> None:
    model = baxter.load("left").model
    with pytest.raises(KeyError, match="tool0"):
        RobotModel(model, -np.ones(7), np.ones(7), np.ones(7), ["tool0"])
    floating = pin.Model()
    floating.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    with pytest.raises(ValueError, match="revolute"):
        RobotModel(floating, [], [], [], [])


def test_limits_are_read_only_copies() -> None:
    q_max = np.full(7, 1.0)
    robot = RobotModel(baxter.load("left").model, -q_max, q_max, np.ones(7), [GRIPPER])
    q_max[0] = 5.0  # the caller's array stays its own, and writeable
    assert robot.q_max[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        robot.q_min[0] = 0.0


def test_update_returns_the_validated_q_and_never_caches_a_bad_one(robot: RobotModel) -> None:
    q = _configuration(5)
    np.testing.assert_array_equal(robot.update(list(q)), q)
    np.testing.assert_array_equal(robot.update(q), q)  # cached
    with pytest.raises(ValueError, match="shape"):
        robot.update(q.reshape(1, 7))  # the same bytes in another shape
    with pytest.raises(ValueError, match="finite"):
        robot.update(np.full(7, np.nan))


@pytest.mark.parametrize("name", ["baxter", *catalog.NAMES])
def test_the_compiled_frame_jacobian_is_pinocchio_s_to_the_bit(name: str) -> None:
    """``point_jacobian_into`` on the model's joint Jacobians and a frame's columns and origin is
    ``getFrameJacobian`` (LOCAL_WORLD_ALIGNED), value for value."""
    model = baxter.load("both") if name == "baxter" else catalog.load(name).model
    rng = np.random.default_rng(5)
    frames = [*model.end_effectors, model.model.frames[model.model.nframes - 1].name]
    for _ in range(20):
        model.update(rng.uniform(model.q_min, model.q_max))
        for frame in frames:
            out = np.full((6, model.nq), np.nan)
            _, p = model.frame_placement(frame)
            point_jacobian_into(model.joint_jacobians, model.frame_columns(frame), p, out)
            np.testing.assert_array_equal(out, model.frame_jacobian(frame))


@pytest.mark.parametrize("duplicate", [copy.copy, copy.deepcopy, lambda m: pickle.loads(pickle.dumps(m))])
def test_a_copy_s_views_follow_its_own_updates(duplicate) -> None:  # noqa: ANN001
    robot = baxter.load("left")
    robot.update(robot.neutral())
    robot.frame_placement(GRIPPER)  # (views made before the copy)
    twin = duplicate(robot)
    q = robot.neutral() + 0.2
    twin.update(q)
    R, p = twin.frame_placement(GRIPPER)
    np.testing.assert_array_equal(p, twin.frame_pose(GRIPPER).translation)
    np.testing.assert_array_equal(R, twin.frame_pose(GRIPPER).rotation)
    np.testing.assert_array_equal(twin.joint_jacobians, twin.data.J)
    robot.update(robot.neutral() - 0.2)
    np.testing.assert_array_equal(robot.joint_jacobians, robot.data.J)
