"""robots.baxter.dh: Williams' DH model against research/sofar.md §7 and against the MJCF model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import robots.baxter as baxter
from robots.baxter import dh
from taskctl import RobotModel

R_0E_AT_ZERO = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
URDF_L2 = 0.102 + 0.26242

joint_angles = arrays(np.float64, 7, elements=st.floats(-np.pi, np.pi))


def test_fk_at_zero_matches_sofar() -> None:
    pose = dh.fk(np.zeros(7))
    np.testing.assert_allclose(pose.translation, [1.17594, 0.0, 0.19135], atol=1e-12)
    np.testing.assert_allclose(pose.rotation, R_0E_AT_ZERO, atol=1e-15)


def test_jacobian_at_zero_and_its_singular_values_match_sofar() -> None:
    expected = np.array(
        [
            [0, -0.079, 0, -0.010, 0, 0, 0],
            [1.17594, 0, 0.079, 0, 0.010, 0, 0],
            [0, -1.10694, 0, -0.74259, 0, -0.3683, 0],
            [0, 0, 1, 0, 1, 0, 1],
            [0, 1, 0, 1, 0, 1, 0],
            [1, 0, 0, 0, 0, 0, 0],
        ]
    )
    jacobian = dh.jacobian(np.zeros(7))
    np.testing.assert_allclose(jacobian, expected, atol=1e-12)
    singular_values = np.linalg.svd(jacobian, compute_uv=False)
    np.testing.assert_allclose(
        singular_values, [2.17789, 1.73451, 1.54244, 0.41825, 0.03938, 0.02435], atol=5e-6
    )


@settings(max_examples=30, deadline=None)
@given(theta=st.floats(-np.pi, np.pi))
def test_first_joint_sweeps_the_sofar_circle(theta: float) -> None:
    pose = dh.fk(np.r_[theta, np.zeros(6)])
    np.testing.assert_allclose(
        pose.translation,
        1.17594 * np.array([np.cos(theta), np.sin(theta), 0.0]) + [0, 0, 0.19135],
        atol=1e-12,
    )
    np.testing.assert_allclose(pose.rotation, pin.rpy.rpyToMatrix(0, 0, theta) @ R_0E_AT_ZERO, atol=1e-12)


def test_circle_point_and_jacobian_column_at_theta_06() -> None:
    q = np.r_[0.6, np.zeros(6)]
    np.testing.assert_allclose(dh.fk(q).translation, [0.97055, 0.66399, 0.19135], atol=5e-6)
    np.testing.assert_allclose(0.3 * dh.jacobian(q)[:, 0], [-0.1992, 0.29116, 0, 0, 0, 0.3], atol=5e-5)


@settings(max_examples=40, deadline=None)
@given(q=joint_angles, direction=arrays(np.float64, 7, elements=st.floats(-1.0, 1.0)))
def test_jacobian_is_the_derivative_of_fk(q: np.ndarray, direction: np.ndarray) -> None:
    h = 1e-6
    ahead, behind = dh.fk(q + h * direction), dh.fk(q - h * direction)
    linear = (ahead.translation - behind.translation) / (2 * h)
    angular = pin.log3(ahead.rotation @ behind.rotation.T) / (2 * h)
    np.testing.assert_allclose(dh.jacobian(q) @ direction, np.r_[linear, angular], atol=1e-7)


def test_dh_base_is_the_left_s0_joint_frame_at_zero() -> None:
    robot = baxter.load("left")
    robot.update(np.zeros(7))
    shoulder = robot.data.oMf[robot.model.getFrameId("left_upper_shoulder", pin.FrameType.BODY)]
    assert shoulder.isApprox(dh.DH_BASE_IN_WORLD, 1e-12)
    np.testing.assert_allclose(dh.DH_EE_IN_GRIPPER.translation, [0, 0, -0.018925], atol=1e-12)


def _dh_against_mjcf(dh_robot: RobotModel, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per random q: DH-vs-MJCF end-effector position error [m], angle [rad] and max Jacobian difference."""
    robot = baxter.load("left")
    positions, angles, jacobians = [], [], []
    for q in np.random.default_rng(11).uniform(robot.q_min, robot.q_max, size=(count, 7)):
        robot.update(q)
        dh_robot.update(q)
        gripper = robot.frame_pose("left_gripper")
        ee = gripper * dh.DH_EE_IN_GRIPPER
        ours = dh.to_world(dh_robot.frame_pose(dh.EE_FRAME))
        gripper_jacobian = robot.frame_jacobian("left_gripper")
        ee_jacobian = gripper_jacobian.copy()
        ee_jacobian[:3] -= pin.skew(ee.translation - gripper.translation) @ gripper_jacobian[3:]
        positions.append(np.linalg.norm(ours.translation - ee.translation))
        angles.append(np.linalg.norm(pin.log3(ours.rotation.T @ ee.rotation)))
        jacobians.append(
            np.abs(dh.jacobian_to_world(dh_robot.frame_jacobian(dh.EE_FRAME)) - ee_jacobian).max()
        )
    return np.array(positions), np.array(angles), np.array(jacobians)


def test_dh_agrees_with_the_mjcf_up_to_the_upper_arm_length_difference() -> None:
    """Williams' L2 is 7e-5 m shorter than the URDF's: a constant-length position offset, no angle error."""
    positions, angles, jacobians = _dh_against_mjcf(dh.robot_model(), 200)
    np.testing.assert_allclose(positions, URDF_L2 - dh.LINK_LENGTHS[2], atol=1e-9)
    assert angles.max() <= 1e-9
    assert jacobians.max() <= 1e-4


def test_dh_with_the_urdf_upper_arm_length_matches_the_mjcf_exactly() -> None:
    table = dh.DH_TABLE.copy()
    table[2, 2] = URDF_L2
    positions, angles, jacobians = _dh_against_mjcf(dh.robot_model(table=table), 200)
    assert positions.max() <= 1e-9 and angles.max() <= 1e-9 and jacobians.max() <= 1e-9


def test_fk_and_jacobian_are_those_of_the_dh_robot_model() -> None:
    robot = dh.robot_model("urdf")
    assert robot.joint_names == baxter.joint_names("left") and robot.end_effectors == (dh.EE_FRAME,)
    np.testing.assert_array_equal(robot.v_max, baxter.load("left").v_max)
    q = np.linspace(-1.0, 1.0, 7)
    robot.update(q)
    assert dh.fk(q).isApprox(robot.frame_pose(dh.EE_FRAME), 1e-15)
    np.testing.assert_array_equal(dh.jacobian(q), robot.frame_jacobian(dh.EE_FRAME))
    assert dh.robot_model().q_min[3] == -0.3  # the 2020 system's limits by default


@settings(max_examples=25, deadline=None)
@given(q=joint_angles)
def test_world_conversions_are_inverse(q: np.ndarray) -> None:
    pose = dh.fk(q)
    assert dh.from_world(dh.to_world(pose)).isApprox(pose, 1e-12)
    rotation = dh.DH_BASE_IN_WORLD.rotation
    jacobian = dh.jacobian(q)
    world = dh.jacobian_to_world(jacobian)
    np.testing.assert_allclose(
        np.vstack([rotation.T @ world[:3], rotation.T @ world[3:]]), jacobian, atol=1e-14
    )


@pytest.mark.parametrize("q", [np.zeros(6), np.r_[np.zeros(6), np.nan], np.zeros((1, 7))], ids=str)
def test_bad_configurations_raise(q: np.ndarray) -> None:
    with pytest.raises(ValueError, match="q must"):
        dh.fk(q)
    with pytest.raises(ValueError, match="q must"):
        dh.jacobian(q)
