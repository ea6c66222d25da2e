"""The Baxter MJCF in MuJoCo: agreement with the Pinocchio model, the name-based JointMap, physics sanity."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robots.baxter as baxter
from robots.baxter import LIMIT_SETS, JointMap

GRIPPERS = ("left_gripper", "right_gripper")


def _random_configurations(robot, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.q_min, robot.q_max, size=(count, robot.nq))


def _mujoco_site(mj_model, data, site: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, rotation and ``[jacp; jacr]`` (6×nv) of a site after ``mj_kinematics``/``mj_comPos``."""
    site_id = mj_model.site(site).id
    jacp = np.zeros((3, mj_model.nv))
    jacr = np.zeros((3, mj_model.nv))
    mujoco.mj_jacSite(mj_model, data, jacp, jacr, site_id)
    rotation = data.site_xmat[site_id].reshape(3, 3).copy()
    return data.site_xpos[site_id].copy(), rotation, np.vstack([jacp, jacr])


def test_mujoco_and_pinocchio_agree_on_gripper_poses_and_jacobians() -> None:
    robot = baxter.load("both")
    mj_model = baxter.mujoco_model()
    data = mujoco.MjData(mj_model)
    joints = JointMap(mj_model, robot.joint_names)
    worst_pose, worst_jacobian = 0.0, 0.0
    for q in _random_configurations(robot, 200, seed=1):
        joints.set_qpos(data, q)
        mujoco.mj_kinematics(mj_model, data)
        mujoco.mj_comPos(mj_model, data)
        robot.update(q)
        for site in GRIPPERS:
            position, rotation, jacobian = _mujoco_site(mj_model, data, site)
            pose = robot.frame_pose(site)
            worst_pose = max(
                worst_pose,
                np.abs(pose.translation - position).max(),
                np.abs(pose.rotation - rotation).max(),
            )
            worst_jacobian = max(
                worst_jacobian, np.abs(robot.frame_jacobian(site) - jacobian[:, joints.dof_indices]).max()
            )
    assert worst_pose <= 1e-9
    assert worst_jacobian <= 1e-9


def test_zero_pose_gripper_positions_match_the_urdf_numbers() -> None:
    mj_model = baxter.mujoco_model()
    data = mujoco.MjData(mj_model)
    mujoco.mj_kinematics(mj_model, data)
    np.testing.assert_allclose(data.site("left_gripper").xpos, [0.908972, 1.103976, 0.320976], atol=1e-6)
    np.testing.assert_allclose(data.site("right_gripper").xpos, [0.908972, -1.103976, 0.320976], atol=1e-6)


def _urdf_links(urdf_path: Path) -> dict[str, ET.Element]:
    return {link.get("name"): link for link in ET.parse(urdf_path).getroot().iter("link")}


def _rotation_rpy(element: ET.Element | None) -> np.ndarray:
    rpy = [float(v) for v in element.get("rpy", "0 0 0").split()] if element is not None else [0.0] * 3
    return pin.rpy.rpyToMatrix(*rpy)


def test_masses_and_inertias_match_the_urdf_in_the_body_frame(shared_data: Path) -> None:
    mj_model = baxter.mujoco_model()
    links = _urdf_links(shared_data / "baxter" / "baxter.urdf")
    compared = 0
    for body_id in range(1, mj_model.nbody):
        name = mj_model.body(body_id).name
        inertial = links[name].find("inertial")
        tensor = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        if not any(tensor.values()):
            continue  # the URDF's zero-inertia placeholder links (left_gripper, right_gripper)
        rotation = _rotation_rpy(inertial.find("origin"))
        urdf_inertia = (
            rotation
            @ np.array(
                [
                    [tensor["ixx"], tensor["ixy"], tensor["ixz"]],
                    [tensor["ixy"], tensor["iyy"], tensor["iyz"]],
                    [tensor["ixz"], tensor["iyz"], tensor["izz"]],
                ]
            )
            @ rotation.T
        )
        principal = np.zeros(9)
        mujoco.mju_quat2Mat(principal, mj_model.body_iquat[body_id])
        principal = principal.reshape(3, 3)
        mj_inertia = principal @ np.diag(mj_model.body_inertia[body_id]) @ principal.T
        com = [float(v) for v in inertial.find("origin").get("xyz").split()]
        assert mj_model.body_mass[body_id] == pytest.approx(
            float(inertial.find("mass").get("value")), rel=1e-12
        )
        np.testing.assert_allclose(mj_model.body_ipos[body_id], com, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(mj_inertia, urdf_inertia, atol=1e-12, err_msg=name)
        compared += 1
    assert compared >= 2 * 14 + 4  # both arms' links and gripper parts, plus torso, head, screen, pedestal


def test_joints_actuators_and_options_follow_the_urdf() -> None:
    mj_model = baxter.mujoco_model()
    names = baxter.joint_names("both")
    assert tuple(mj_model.joint(j).name for j in range(mj_model.njnt)) == names  # head and fingers are fixed
    assert mj_model.nu == 14 and mj_model.opt.timestep == 0.002
    table = LIMIT_SETS["urdf"]
    joints = JointMap(mj_model, names)
    for name, dof, actuator in zip(names, joints.dof_indices, joints.actuator_indices, strict=True):
        limit = table[name]
        np.testing.assert_array_equal(mj_model.joint(name).range, [limit.lower, limit.upper])
        np.testing.assert_array_equal(mj_model.actuator_ctrlrange[actuator], [limit.lower, limit.upper])
        np.testing.assert_array_equal(mj_model.actuator_forcerange[actuator], [-limit.effort, limit.effort])
        assert mj_model.dof_damping[dof] == 0.7
        assert mj_model.actuator_gainprm[actuator, 0] > 0 and mj_model.actuator_biasprm[actuator, 2] < 0
    arm_bodies = mj_model.jnt_bodyid[[mj_model.joint(name).id for name in names]]
    for body_id in range(mj_model.nbody):
        subtree_of_arm = any(_is_descendant(mj_model, body_id, root) for root in arm_bodies)
        assert mj_model.body_gravcomp[body_id] == (1.0 if subtree_of_arm else 0.0), mj_model.body(
            body_id
        ).name


def _is_descendant(mj_model: mujoco.MjModel, body_id: int, ancestor: int) -> bool:
    while body_id > 0:
        if body_id == ancestor:
            return True
        body_id = mj_model.body_parentid[body_id]
    return False


def test_scene_has_a_floor_093_m_below_the_base_lights_and_a_camera() -> None:
    scene = baxter.mujoco_model()
    assert scene.geom("floor").pos[2] == pytest.approx(-0.93)
    assert scene.nlight >= 1 and scene.ncam >= 1
    robot_only = baxter.mujoco_model(scene=False)
    assert robot_only.nlight == 0 and robot_only.ncam == 0
    assert robot_only.ngeom == scene.ngeom - 1 and robot_only.nu == scene.nu


def test_joint_map_follows_names_not_positions() -> None:
    mj_model = baxter.mujoco_model()
    data = mujoco.MjData(mj_model)
    names = ["right_w2", "left_s1", "right_s0"]
    joints = JointMap(mj_model, names)
    q = np.array([0.3, -0.4, 0.5])
    joints.set_qpos(data, q)
    for name, value in zip(names, q, strict=True):
        assert data.joint(name).qpos[0] == value
    np.testing.assert_array_equal(joints.qpos(data), q)
    joints.set_ctrl(data, q)
    for name, value in zip(names, q, strict=True):
        assert data.actuator(name).ctrl[0] == value
    data.qvel[:] = np.arange(mj_model.nv)
    np.testing.assert_array_equal(joints.qvel(data), [data.joint(n).qvel[0] for n in names])


def test_joint_map_lead_is_the_servo_lag_time_constant() -> None:
    mj_model = baxter.mujoco_model()
    joints = JointMap(mj_model, ["left_s0", "left_w2"])
    kp = mj_model.actuator_gainprm[joints.actuator_indices, 0]
    kv = -mj_model.actuator_biasprm[joints.actuator_indices, 2]
    np.testing.assert_allclose(joints.ctrl_lead, (kv + 0.7) / kp)
    data = mujoco.MjData(mj_model)
    joints.set_ctrl(data, np.array([0.1, 0.2]), np.array([1.0, -1.0]), hold=0.01)
    expected = [0.1 + joints.ctrl_lead[0] - 0.005, 0.2 - joints.ctrl_lead[1] + 0.005]
    np.testing.assert_allclose(data.ctrl[joints.actuator_indices], expected)


def test_joint_map_rejects_unknown_joints_bad_vectors_and_unactuated_joints() -> None:
    mj_model = baxter.mujoco_model()
    with pytest.raises(KeyError, match="head_pan"):
        JointMap(mj_model, ["left_s0", "head_pan"])
    joints = JointMap(mj_model, ["left_s0", "left_s1"])
    data = mujoco.MjData(mj_model)
    for bad in (np.zeros(3), np.array([0.0, np.nan])):
        with pytest.raises(ValueError, match="finite"):
            joints.set_ctrl(data, bad)
        with pytest.raises(ValueError, match="finite"):
            joints.set_qpos(data, bad)
    with pytest.raises(ValueError, match="hold"):
        joints.set_ctrl(data, np.zeros(2), np.zeros(2), hold=-0.01)
    free = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ValueError, match="0 actuators"):
        JointMap(free, ["j"])


@pytest.mark.parametrize("pose", ["zero", "neutral"])
def test_gravity_compensated_servos_hold_the_pose_for_two_seconds(pose: str) -> None:
    mj_model = baxter.mujoco_model()
    data = mujoco.MjData(mj_model)
    joints = JointMap(mj_model, baxter.joint_names("both"))
    q = np.zeros(14) if pose == "zero" else baxter.neutral("both")
    joints.set_qpos(data, q)
    joints.set_ctrl(data, q)
    worst = 0.0
    for _ in range(int(round(2.0 / mj_model.opt.timestep))):
        mujoco.mj_step(mj_model, data)
        worst = max(worst, np.abs(joints.qpos(data) - q).max())
    assert worst <= 1e-3


def test_servos_track_a_100_hz_joint_trajectory_to_about_a_millimetre() -> None:
    """Sinusoids on every left-arm joint (up to 0.6 rad/s, 0.6 rad/s²), commanded at 100 Hz with the lead."""
    mj_model = baxter.mujoco_model()
    data = mujoco.MjData(mj_model)
    robot = baxter.load("left")
    joints = JointMap(mj_model, robot.joint_names)
    center = baxter.neutral("left")
    amplitude = np.array([0.3, 0.2, 0.3, 0.3, 0.5, 0.4, 0.6])
    period, substeps = 0.01, int(round(0.01 / mj_model.opt.timestep))
    joints.set_qpos(data, center)
    errors = []
    for tick in range(1, 501):
        t = tick * period
        q_ref, qdot_ref = center + amplitude * np.sin(t), amplitude * np.cos(t)
        joints.set_ctrl(data, q_ref, qdot_ref, hold=period)
        for _ in range(substeps):
            mujoco.mj_step(mj_model, data)
        robot.update(q_ref)
        target = robot.frame_pose("left_gripper").translation
        robot.update(joints.qpos(data))
        errors.append(np.linalg.norm(robot.frame_pose("left_gripper").translation - target))
    steady = np.array(errors[100:])
    assert steady.max() < 2e-3
    assert np.sqrt(np.mean(steady**2)) < 1.2e-3


def test_joint_map_requires_position_servos() -> None:
    motor = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body></worldbody>'
        '<actuator><motor joint="j"/></actuator></mujoco>'
    )
    with pytest.raises(ValueError, match="not a position servo"):
        JointMap(motor, ["j"])


_MJ_MODEL = baxter.mujoco_model(scene=False)


@settings(max_examples=30, deadline=None)
@given(
    names=st.permutations(baxter.joint_names("both")).flatmap(
        lambda p: st.integers(1, 14).map(lambda k: p[:k])
    )
)
def test_joint_map_round_trips_any_subset_in_any_order(names: list[str]) -> None:
    joints = JointMap(_MJ_MODEL, names)
    data = mujoco.MjData(_MJ_MODEL)
    q = np.linspace(-0.5, 0.5, len(names))
    joints.set_qpos(data, q)
    joints.set_ctrl(data, -q)
    np.testing.assert_array_equal(joints.qpos(data), q)
    np.testing.assert_array_equal([data.joint(n).qpos[0] for n in names], q)
    np.testing.assert_array_equal([data.actuator(n).ctrl[0] for n in names], -q)
    untouched = np.setdiff1d(np.arange(_MJ_MODEL.nq), joints.qpos_indices)
    assert not np.any(data.qpos[untouched])
