"""The Baxter MJCF in MuJoCo: agreement with the Pinocchio model, the name-based JointMap, physics sanity."""

from __future__ import annotations

import mujoco
import numpy as np

import robots.baxter as baxter
from robots.baxter import JointMap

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
