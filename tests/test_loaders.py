"""RobotModel.from_urdf / from_mjcf on small files written here: limits from the file or the user, clear
errors where neither gives one, locked joints, continuous joints, and the MJCF tree against MuJoCo's FK."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from taskctl.model import RobotModel

INERTIA = (
    '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
    + "</inertial>"
)
URDF = """<robot name="two">
  <link name="base"/>
  <link name="l1">{INERTIA}</link>
  <link name="l2">{INERTIA}</link>
  <link name="l3">{INERTIA}</link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="1.5" effort="10"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3" rpy="0.3 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.2 0 0"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.1" velocity="0.2" effort="10"/></joint>
  <joint name="fixed" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.05 0 0"/></joint>
</robot>""".replace("{INERTIA}", INERTIA)

MJCF = """<mujoco model="m">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0.1 0.2 0.3" quat="0 0 0 1">
      <body name="a" pos="0 0 0.1" euler="0.2 0.1 0">
        <joint name="ja" type="hinge" axis="0 0 1" range="-1 1" pos="0.01 0 0"/>
        <geom size="0.05" mass="1"/>
        <body name="b" pos="0.3 0 0">
          <joint name="jb" type="hinge" axis="0 1 1" range="-2 2"/>
          <geom size="0.05" mass="1"/>
          <body name="c" pos="0.2 0 0">
            <joint name="jc" type="slide" axis="1 0 0" range="0 0.2"/>
            <geom size="0.05" mass="1"/>
            <site name="tool" pos="0.05 0 0.02" euler="0 0.5 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


@pytest.fixture
def urdf(tmp_path):  # noqa: ANN001, ANN201
    path = tmp_path / "two.urdf"
    path.write_text(URDF)
    return path


@pytest.fixture
def mjcf(tmp_path):  # noqa: ANN001, ANN201
    path = tmp_path / "m.xml"
    path.write_text(MJCF)
    return path


def test_urdf_limits_come_from_the_file_and_the_user(urdf) -> None:  # noqa: ANN001
    model = RobotModel.from_urdf(
        urdf, ["j1", "j2", "slide"], ["tip"], q_min={"j2": -1.0}, q_max={"j2": 1.0}, v_max={"j2": 2.0}
    )
    assert model.joint_names == ("j1", "j2", "slide") and model.name == "two"
    np.testing.assert_array_equal(model.q_min, [-2, -1, 0])
    np.testing.assert_array_equal(model.q_max, [2, 1, 0.1])
    np.testing.assert_array_equal(model.v_max, [1.5, 2.0, 0.2])


def test_a_continuous_joint_without_user_limits_is_a_clear_error(urdf) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=r"no q_min for joints \['j2'\]"):
        RobotModel.from_urdf(urdf)
    with pytest.raises(ValueError, match=r"no v_max for joints \['j2'\]"):
        RobotModel.from_urdf(urdf, q_min={"j2": -1}, q_max={"j2": 1})


def test_locked_joints_move_the_frames_like_the_full_model(urdf) -> None:  # noqa: ANN001
    full = RobotModel.from_urdf(urdf, q_min={"j2": -3}, q_max={"j2": 3}, v_max={"j2": 1})
    arm = RobotModel.from_urdf(urdf, ["j1", "slide"], ["tip"], locked={"j2": 0.7})
    for q in ([0.3, 0.05], [-1.2, 0.0]):
        full.update(np.array([q[0], 0.7, q[1]]))
        arm.update(np.array(q))
        np.testing.assert_allclose(
            arm.frame_pose("tip").homogeneous, full.frame_pose("tip").homogeneous, atol=1e-12
        )
    with pytest.raises(ValueError, match="both controlled and locked"):
        RobotModel.from_urdf(urdf, ["j1", "slide"], locked={"j1": 0.0})
    with pytest.raises(KeyError, match="nope"):
        RobotModel.from_urdf(urdf, ["j1", "slide"], locked={"nope": 0.0})


def test_bad_joint_names_and_limit_shapes_are_refused(urdf) -> None:  # noqa: ANN001
    with pytest.raises(KeyError, match="fixed"):
        RobotModel.from_urdf(urdf, ["j1", "fixed"])
    with pytest.raises(ValueError, match="one value per joint"):
        RobotModel.from_urdf(urdf, ["j1", "slide"], v_max=[1.0])
    with pytest.raises(KeyError, match="unknown frame"):
        RobotModel.from_urdf(urdf, ["j1", "slide"], ["no_such_link"])


def test_mjcf_tree_matches_mujoco_kinematics(mjcf) -> None:  # noqa: ANN001
    model = RobotModel.from_mjcf(mjcf, end_effectors=["tool"], v_max=[1.0, 1.0, 0.5])
    np.testing.assert_array_equal(model.q_min, [-1, -2, 0])
    np.testing.assert_array_equal(model.q_max, [1, 2, 0.2])
    mj = mujoco.MjModel.from_xml_path(str(mjcf))
    data = mujoco.MjData(mj)
    site = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, "tool")
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(model.q_min, model.q_max)
        data.qpos[:] = q
        mujoco.mj_kinematics(mj, data)
        model.update(q)
        pose = model.frame_pose("tool")
        np.testing.assert_allclose(pose.translation, data.site_xpos[site], atol=1e-12)
        np.testing.assert_allclose(pose.rotation, data.site_xmat[site].reshape(3, 3), atol=1e-12)
        np.testing.assert_allclose(model.frame_pose("b").translation, data.xpos[2 + 1], atol=1e-12)


def test_mjcf_locked_joint_and_missing_velocity_limits(mjcf) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=r"no v_max for joints \['ja', 'jb', 'jc'\]"):
        RobotModel.from_mjcf(mjcf)
    arm = RobotModel.from_mjcf(mjcf, ["ja", "jc"], ["tool"], locked={"jb": 0.4}, v_max=[1.0, 1.0])
    mj = mujoco.MjModel.from_xml_path(str(mjcf))
    data = mujoco.MjData(mj)
    data.qpos[:] = [0.5, 0.4, 0.1]
    mujoco.mj_kinematics(mj, data)
    arm.update(np.array([0.5, 0.1]))
    np.testing.assert_allclose(arm.frame_pose("tool").translation, data.site_xpos[0], atol=1e-12)


def test_mjcf_jacobian_matches_finite_differences(mjcf) -> None:  # noqa: ANN001
    model = RobotModel.from_mjcf(mjcf, end_effectors=["tool"], v_max=[1.0, 1.0, 0.5])
    q = np.array([0.2, -0.4, 0.05])
    model.update(q)
    J = model.frame_jacobian("tool").copy()
    p0 = model.frame_pose("tool").translation.copy()
    eps = 1e-7
    for i in range(3):
        dq = np.zeros(3)
        dq[i] = eps
        model.update(q + dq)
        np.testing.assert_allclose((model.frame_pose("tool").translation - p0) / eps, J[:3, i], atol=1e-6)


def test_mjcf_free_joint_is_held_at_its_reference_pose_and_a_ball_joint_is_refused(tmp_path) -> None:  # noqa: ANN001
    free = MJCF.replace(
        '<body name="base" pos="0.1 0.2 0.3" quat="0 0 0 1">',
        '<body name="base" pos="0.1 0.2 0.3" quat="0 0 0 1">\n      <freejoint/><geom size="0.05" mass="1"/>',
    )
    path = tmp_path / "free.xml"
    path.write_text(free)
    model = RobotModel.from_mjcf(path, ["ja", "jb", "jc"], ["tool"], v_max=[1.0, 1.0, 0.5])
    mj = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(mj)
    data.qpos[7:] = [0.3, -0.2, 0.1]
    mujoco.mj_kinematics(mj, data)
    model.update(np.array([0.3, -0.2, 0.1]))
    np.testing.assert_allclose(model.frame_pose("tool").translation, data.site_xpos[0], atol=1e-12)
    ball = MJCF.replace('type="hinge" axis="0 1 1" range="-2 2"', 'type="ball"')
    path.write_text(ball)
    with pytest.raises(ValueError, match="only hinge and slide"):
        RobotModel.from_mjcf(path, ["ja", "jc"], v_max=[1.0, 1.0])
