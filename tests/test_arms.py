"""Arms nobody here wrote: the Franka Panda and the UR5 (URDF, example-robot-data) and the Menagerie UR5e
(MJCF): the loaded kinematics against MuJoCo's, and the standard stack tracking a circle in MuJoCo physics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots import catalog
from taskctl import HQP, Controller
from taskctl.geometry import pose_error
from taskctl.teleop.sinks import MujocoSim
from tasks import standard_stack

DT = 0.01


def _arm(name: str) -> catalog.Arm:
    try:
        return catalog.load(name)
    except FileNotFoundError as error:
        pytest.skip(str(error))


@pytest.mark.parametrize("name", catalog.NAMES)
def test_kinematics_match_mujoco(name: str) -> None:
    arm = _arm(name)
    sim = MujocoSim(arm.model, arm.mujoco_model(), kinematic=True, ee_site=arm.ee)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(arm.model.q_min, arm.model.q_max)
        sim.apply(q, np.zeros(arm.model.nq), 0.0)
        _, pose = sim.read()
        arm.model.update(q)
        fk = arm.model.frame_pose(arm.ee)
        np.testing.assert_allclose(fk.translation, pose.translation, atol=1e-9)
        np.testing.assert_allclose(fk.rotation, pose.rotation, atol=1e-9)


def _circle(start: pin.SE3, t: float, radius: float = 0.05, hz: float = 0.5) -> tuple[pin.SE3, np.ndarray]:
    w = 2 * np.pi * hz
    offset = radius * np.array([0.0, np.sin(w * t), 1.0 - np.cos(w * t)])
    velocity = radius * w * np.array([0.0, np.cos(w * t), np.sin(w * t)])
    return pin.SE3(start.rotation, start.translation + offset), np.r_[velocity, np.zeros(3)]


@pytest.mark.parametrize("name", catalog.NAMES)
def test_standard_stack_tracks_a_circle_in_mujoco_physics(name: str) -> None:
    arm = _arm(name)
    model = arm.model
    stack = standard_stack(model, arm.ee, arm.home)
    controller = Controller(stack, HQP(stack), model, dt_nominal=DT)
    sim = MujocoSim(model, arm.mujoco_model(), period=DT, ee_site=arm.ee)
    sim.reset(arm.home)
    model.update(arm.home)
    start = model.frame_pose(arm.ee)
    tracker = stack.task(f"FramePose[{arm.ee}]")
    errors, commands = [], []
    for k in range(200):  # 2 s: one full circle of 5 cm radius
        t = k * DT
        q, measured = sim.read()
        target, twist = _circle(start, t)
        errors.append(pose_error(target, measured))
        tracker.set_target(target, twist)
        step = controller.step(q, t)
        assert step.ok, step.solution.message
        commands.append(step.q_next)
        sim.apply(step.q_next, step.qdot, t)
    errors = np.array(errors)
    position, rotation = np.linalg.norm(errors[:, :3], axis=1), np.linalg.norm(errors[:, 3:], axis=1)
    assert position.max() < 1e-2 and rotation.max() < 1e-2  # (m, rad) on the simulated robot, onset
    assert position[50:].max() < 3e-3 and rotation[50:].max() < 3e-3  # after 0.5 s
    commands = np.array(commands)
    assert np.all(commands >= model.q_min) and np.all(commands <= model.q_max)
    assert controller.failures == 0
