"""robots.baxter: load(), limit sets, the neutral pose, and agreement with the official URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robots.baxter as baxter
from robots.baxter import LIMIT_SETS, limit_vectors
from taskctl import RobotModel

LEFT = tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
RIGHT = tuple(f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))


@pytest.fixture(scope="module")
def urdf_path(shared_data: Path) -> Path:
    return shared_data / "baxter" / "baxter.urdf"


@pytest.mark.parametrize(
    ("arm", "joints", "grippers"),
    [
        ("left", LEFT, ("left_gripper",)),
        ("right", RIGHT, ("right_gripper",)),
        ("both", LEFT + RIGHT, ("left_gripper", "right_gripper")),
    ],
)
def test_load_selects_the_arm_joints_and_grippers(arm: str, joints: tuple, grippers: tuple) -> None:
    robot = baxter.load(arm)
    assert isinstance(robot, RobotModel)
    assert robot.joint_names == joints == baxter.joint_names(arm)
    assert robot.end_effectors == grippers
    assert robot.nq == len(joints)


@pytest.mark.parametrize("limits", ["urdf", "sofar"])
def test_load_takes_limits_in_joint_order_from_the_named_set(limits: str) -> None:
    robot = baxter.load("both", limits=limits)
    table = LIMIT_SETS[limits]
    np.testing.assert_array_equal(robot.q_min, [table[j].lower for j in robot.joint_names])
    np.testing.assert_array_equal(robot.q_max, [table[j].upper for j in robot.joint_names])
    np.testing.assert_array_equal(robot.v_max, [table[j].velocity for j in robot.joint_names])


def test_documented_limit_values() -> None:
    q_min, q_max, v_max = limit_vectors("urdf", LEFT)
    np.testing.assert_allclose(q_min, [-1.70168, -2.147, -3.05418, -0.05, -3.059, -1.5708, -3.059], atol=1e-5)
    np.testing.assert_allclose(q_max, [1.70168, 1.047, 3.05418, 2.618, 3.059, 2.094, 3.059], atol=1e-5)
    np.testing.assert_array_equal(v_max, [1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0])
    q_min, q_max, v_max = limit_vectors("sofar", RIGHT)
    np.testing.assert_array_equal(q_min, [-1.6817, -2.1268, -3.0343, -0.3, -3.0396, -1.5508, -3.0396])
    np.testing.assert_array_equal(q_max, [1.6817, 1.0272, 3.0343, 2.5829, 3.0378, 2.0744, 3.0378])
    np.testing.assert_array_equal(v_max, np.ones(7))


def test_urdf_limit_set_matches_the_official_urdf(urdf_path: Path) -> None:
    table = LIMIT_SETS["urdf"]
    found = {}
    for joint in ET.parse(urdf_path).getroot().iter("joint"):
        if joint.get("name") in table:
            limit = joint.find("limit")
            found[joint.get("name")] = tuple(
                float(limit.get(k)) for k in ("lower", "upper", "velocity", "effort")
            )
    assert set(found) == set(table)
    for name, values in found.items():
        assert tuple(table[name]) == values, name


@pytest.mark.parametrize(("kwargs", "choices"), [({"arm": "middle"}, "both"), ({"limits": "vrep"}, "sofar")])
def test_bad_arm_or_limit_set_names_raise_value_error_naming_the_choices(kwargs: dict, choices: str) -> None:
    with pytest.raises(ValueError, match=choices):
        baxter.load(**kwargs)


def test_unknown_joint_in_a_limit_set_raises() -> None:
    with pytest.raises(KeyError, match="head_pan"):
        limit_vectors("urdf", ["left_s0", "head_pan"])


def test_load_returns_a_fresh_model_and_reuses_the_parsed_mjcf() -> None:
    baxter.load("left")
    parsed = baxter._full_model.cache_info().misses, baxter._arm_model.cache_info().misses
    first, second = baxter.load("left"), baxter.load("left")
    assert (baxter._full_model.cache_info().misses, baxter._arm_model.cache_info().misses) == parsed
    assert first is not second and first.model is not second.model and first.data is not second.data
    first.update(np.full(7, 0.3))
    second.update(np.zeros(7))
    assert not np.allclose(
        first.frame_pose("left_gripper").translation, second.frame_pose("left_gripper").translation
    )


def test_zero_pose_gripper_position_matches_design_numbers() -> None:
    robot = baxter.load("both")
    robot.update(np.zeros(14))
    np.testing.assert_allclose(
        robot.frame_pose("left_gripper").translation, [0.908972, 1.103976, 0.320976], atol=1e-6
    )
    np.testing.assert_allclose(
        robot.frame_pose("right_gripper").translation, [0.908972, -1.103976, 0.320976], atol=1e-6
    )


@pytest.mark.parametrize("arm", ["left", "right", "both"])
@pytest.mark.parametrize("limits", ["urdf", "sofar"])
def test_neutral_pose_is_inside_every_limit_set(arm: str, limits: str) -> None:
    robot = baxter.load(arm, limits)
    q = baxter.neutral(arm)
    assert q.shape == (robot.nq,)
    assert np.all(q > robot.q_min) and np.all(q < robot.q_max)
    assert np.all(robot.neutral() == 0.0)


@pytest.mark.parametrize(
    "q", [np.zeros(6), np.zeros((7, 1)), np.r_[np.zeros(6), np.nan], np.r_[np.inf, np.zeros(6)]], ids=str
)
def test_update_rejects_wrong_shape_and_non_finite_configurations(q: np.ndarray) -> None:
    robot = baxter.load("left")
    with pytest.raises(ValueError, match="q must"):
        robot.update(q)


def _urdf_configuration(model: pin.Model, q_by_name: dict[str, float]) -> np.ndarray:
    """A configuration of ``model`` with the named joints set and every other joint (head, fingers) at 0."""
    q = pin.neutral(model)
    for name, value in q_by_name.items():
        q[model.idx_qs[model.getJointId(name)]] = value
    return q


def test_link_frames_agree_with_the_official_urdf(urdf_path: Path) -> None:
    urdf = pin.buildModelFromUrdf(str(urdf_path))
    urdf_data = urdf.createData()
    robot = baxter.load("both")
    body = pin.FrameType.BODY
    links = [
        f.name
        for f in robot.model.frames
        if f.type == body and f.name.startswith(("left_", "right_", "l_gripper", "r_gripper"))
    ]
    assert len(links) == 2 * 15  # arm mount, 7 arm links, hand, gripper base, tip, 2 fingers, 2 finger tips
    rng = np.random.default_rng(7)
    worst_position, worst_angle = 0.0, 0.0
    for q in rng.uniform(robot.q_min, robot.q_max, size=(200, robot.nq)):
        robot.update(q)
        pin.framesForwardKinematics(
            urdf, urdf_data, _urdf_configuration(urdf, dict(zip(robot.joint_names, q, strict=True)))
        )
        for link in links:
            ours = robot.data.oMf[robot.model.getFrameId(link, body)]
            official = urdf_data.oMf[urdf.getFrameId(link, body)]
            worst_position = max(worst_position, np.abs(ours.translation - official.translation).max())
            worst_angle = max(worst_angle, np.linalg.norm(pin.log3(official.rotation.T @ ours.rotation)))
    assert worst_position <= 1e-6
    assert worst_angle <= 1e-6
