"""Sinks: the MuJoCo Baxter in kinematic and physics mode against Pinocchio's kinematics, the callback sink,
the viewer's error without a display and the offscreen video (in a subprocess: MUJOCO_GL must be set before
mujoco is imported)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robots import baxter
from taskctl.model import RobotModel
from taskctl.teleop.sinks import CallbackSink, MujocoSim

DT = 0.01


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return baxter.load()


def _fk(model: RobotModel, q: np.ndarray):  # noqa: ANN202
    model.update(q)
    return model.frame_pose("left_gripper")


def test_kinematic_mode_writes_q_and_reports_the_gripper_site(model: RobotModel) -> None:
    sim = MujocoSim(model, baxter.mujoco_model(), kinematic=True)
    q = np.array([0.3, -0.5, 0.4, 1.0, -0.6, 0.8, 0.2])
    sim.apply(q, np.zeros(7), 0.0)
    q_read, ee = sim.read()
    np.testing.assert_allclose(q_read, q)
    fk = _fk(model, q)
    np.testing.assert_allclose(ee.translation, fk.translation, atol=1e-9)
    np.testing.assert_allclose(ee.rotation, fk.rotation, atol=1e-9)


def test_physics_holds_a_pose_against_gravity(model: RobotModel) -> None:
    sim = MujocoSim(model, baxter.mujoco_model())
    q0 = baxter.neutral()
    sim.reset(q0)
    for k in range(200):
        sim.apply(q0, np.zeros(7), k * DT)
    assert sim.data.time == pytest.approx(2.0)
    np.testing.assert_allclose(sim.read()[0], q0, atol=1e-4)


def test_physics_follows_a_ramp_without_lag(model: RobotModel) -> None:
    sim = MujocoSim(model, baxter.mujoco_model())
    q0 = baxter.neutral()
    sim.reset(q0)
    qdot = np.array([0.3, 0.0, -0.4, 0.2, 0.5, 0.0, -0.5])
    errors = []
    for k in range(150):
        q_next = q0 + qdot * (k + 1) * DT  # the command for the end of this period
        sim.apply(q_next, qdot, k * DT)
        errors.append(sim.read()[0] - q_next)
    assert np.abs(errors[-1]).max() < 2e-4  # rad, after the start transient
    assert np.abs(errors[0]).max() > 1e-3  # the start transient is real (the servo accelerates the arm)


def test_a_restarted_clock_rewinds_the_simulation(model: RobotModel) -> None:
    sim = MujocoSim(model, baxter.mujoco_model())
    for k in range(50):
        sim.apply(np.zeros(7), np.zeros(7), k * DT)
    sim.reset(np.zeros(7))
    sim.apply(np.full(7, 0.01), np.zeros(7), 0.0)
    assert sim.data.time == pytest.approx(DT)


def test_bad_commands_and_names_are_rejected(model: RobotModel) -> None:
    sim = MujocoSim(model, baxter.mujoco_model())
    with pytest.raises(ValueError, match="finite"):
        sim.apply(np.full(7, np.nan), np.zeros(7), 0.0)
    with pytest.raises(KeyError, match="no site named 'nose'"):
        MujocoSim(model, baxter.mujoco_model(), ee_site="nose")


def test_viewer_without_display_fails_clearly(model: RobotModel, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="needs a display"):
        MujocoSim(model, baxter.mujoco_model(), viewer=True)


def test_callback_sink_publishes_copies_and_reads_back_by_kinematics(model: RobotModel) -> None:
    sent: list[tuple[np.ndarray, np.ndarray, float]] = []
    sink = CallbackSink(model, lambda q, qdot, t: sent.append((q, qdot, t)))
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])
    sink.apply(q, np.ones(7), 1.5)
    q[:] = 0
    np.testing.assert_allclose(sent[0][0], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])
    assert sent[0][2] == 1.5
    q_read, ee = sink.read()
    np.testing.assert_allclose(ee.translation, _fk(model, q_read).translation)
    sink.reset(np.zeros(7))
    np.testing.assert_array_equal(sent[-1][1], np.zeros(7))


VIDEO = """
import sys, numpy as np
from robots import baxter
from taskctl.teleop.sinks import MujocoSim
model = baxter.load()
sim = MujocoSim(model, baxter.mujoco_model(), video=sys.argv[1])
for k in range(30):
    sim.apply(np.full(7, 0.01 * k), np.full(7, 1.0), k * 0.01)
sim.close()
"""


def test_video_is_an_mp4_with_frames(tmp_path: Path) -> None:
    imageio = pytest.importorskip("imageio.v2")
    path = tmp_path / "run.mp4"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    subprocess.run([sys.executable, "-c", VIDEO, str(path)], check=True, env=env, timeout=120)
    frames = imageio.mimread(path)
    assert len(frames) == 10  # 100 Hz control, a frame every 3rd tick
    assert frames[0].shape == (480, 640, 3)
    assert frames[0].std() > 10  # not a blank image
