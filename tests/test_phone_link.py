"""The live phone source: hold-to-move, the deadman, the IMU CSV that replays to the same references, and
the WebXR pose mapping with its jump protection."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from estimators import ImuSample, simulate_imu
from estimators.rotations import quat_about_z
from robots import baxter
from taskctl.teleop.hold import LIVE_SAMPLE_PERIOD
from taskctl.teleop.phone.link import ImuRecorder, LivePhone, PhoneLink
from taskctl.teleop.phone.protocol import PoseSample
from taskctl.teleop.phone.webxr import XR_TO_BASE, XrMapping
from taskctl.teleop.sources import EE_FRAME, Replay

START = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.7, 0.3, 0.2]))


def _turning(duration: float = 3.0, rate: float = 0.5) -> list[ImuSample]:
    """A phone lying flat turning about its z axis at ``rate`` rad/s, at the live period."""
    sim = simulate_imu(duration, rate=1 / LIVE_SAMPLE_PERIOD, body_rate=lambda t: np.array([0.0, 0.0, rate]))
    return list(sim.recording.samples())


def _live(link: PhoneLink, deadman: float = 0.25) -> LivePhone:
    link.set_connected(True)
    return LivePhone(link, START, deadman=deadman)


def _feed(source: LivePhone, link: PhoneLink, samples: list[ImuSample], hold: bool) -> list:
    refs = []
    for sample in samples:
        link.push(sample, hold, time.monotonic())
        refs.append(source.at(0.0))
    return refs


def test_reference_moves_only_while_held_and_each_press_reanchors() -> None:
    link = PhoneLink()
    source = _live(link)
    samples = _turning()
    assert source.at(0.0) is None  # no sample yet
    idle = _feed(source, link, samples[:60], hold=False)
    for ref in idle:  # released: the start pose at rest, whatever the phone does
        np.testing.assert_allclose(ref.pose.homogeneous, START.homogeneous, atol=1e-12)
    held = _feed(source, link, samples[60:120], hold=True)  # one second at 0.5 rad/s about z
    turn = held[-1].pose.rotation @ START.rotation.T  # about the end effector's z (aligned with the phone's)
    expected = (0.5 - 0.5 / 60) * START.rotation[:, 2]  # 59 steps held: no jump at the press
    np.testing.assert_allclose(pin.log3(turn), expected, atol=0.01)
    after = _feed(source, link, samples[120:150], hold=False)
    for ref in after:
        np.testing.assert_allclose(ref.pose.homogeneous, held[-1].pose.homogeneous, atol=1e-12)
    again = _feed(source, link, samples[150:151], hold=True)[0]  # re-anchored where it was held
    np.testing.assert_allclose(pin.log3(again.pose.rotation @ held[-1].pose.rotation.T), 0.0, atol=0.01)


def test_deadman_holds_until_a_new_press() -> None:
    link = PhoneLink()
    source = _live(link, deadman=0.25)
    samples = _turning()
    assert _feed(source, link, samples[:30], hold=True)[-1] is not None
    link.last_arrival = time.monotonic() - 0.3  # no row for 300 ms
    assert source.at(0.0) is None and link.stalled
    assert all(r is None for r in _feed(source, link, samples[30:60], hold=True))  # hold kept pressed
    assert all(r is None for r in _feed(source, link, samples[60:70], hold=False))  # released
    resumed = _feed(source, link, samples[70:80], hold=True)  # pressed again
    assert resumed[-1] is not None and not link.stalled
    link.set_connected(False)  # a disconnect holds at once
    assert source.at(0.0) is None and link.stalled


def test_the_recorded_imu_csv_replays_to_the_same_references(tmp_path: Path) -> None:
    path = tmp_path / "log.imu.csv"
    link = PhoneLink(ImuRecorder(path))
    source = _live(link)
    samples = _turning(4.0)
    pattern = [False] * 30 + [True] * 70 + [False] * 40 + [True] * 100
    live = [_feed(source, link, [s], h)[0] for s, h in zip(samples, pattern, strict=False)]
    link.last_arrival = time.monotonic() - 1.0  # the deadman fires while held
    assert source.at(0.0) is None
    live += _feed(source, link, samples[240:], hold=True)  # recorded as released (the stall's release)
    link.recorder.close()
    replay = Replay.from_file(path, START)
    t0 = samples[0].t
    for sample, ref in zip(samples, live, strict=True):
        replayed = replay.at(sample.t - t0)
        if ref is not None:
            np.testing.assert_allclose(replayed.pose.homogeneous, ref.pose.homogeneous, atol=1e-12)


def test_recorder_writes_a_readable_project_csv(tmp_path: Path) -> None:
    path = tmp_path / "x.imu.csv"
    recorder = ImuRecorder(path)
    q = quat_about_z(0.3)
    recorder.write(ImuSample(1.0 / 3.0, np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.0, 9.81]), q), True)
    recorder.write(ImuSample(0.5, np.zeros(3), np.array([0.0, 0.0, 9.81]), q), False)
    recorder.close()
    header, first, _ = path.read_text().splitlines()
    assert header == "t,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,hold"
    assert float(first.split(",")[0]) == 1.0 / 3.0  # round-trip precision


def test_live_source_starts_at_the_arm_pose() -> None:
    model = baxter.load()
    q = baxter.neutral()
    model.update(q)
    pose = model.frame_pose(EE_FRAME)
    link = PhoneLink()
    source = LivePhone(link, pose)
    link.set_connected(True)
    ref = _feed(source, link, _turning(0.2), hold=False)[-1]
    np.testing.assert_allclose(ref.pose.homogeneous, pose.homogeneous, atol=1e-12)
    with pytest.raises(ValueError, match="deadman"):
        LivePhone(link, pose, deadman=0.0)


def _xr(t: float, position: list[float], turn_y: float = 0.0) -> PoseSample:
    # a turn about WebXR's y (up) axis: quaternion (cos, 0, sin, 0) of half the angle
    return PoseSample(t, np.array(position), np.array([math.cos(turn_y / 2), 0, math.sin(turn_y / 2), 0]))


def test_webxr_frame_conversion() -> None:
    # WebXR: x right, y up, z toward the viewer; base: x forward, y left, z up
    np.testing.assert_array_equal(XR_TO_BASE @ [0, 0, -1], [1, 0, 0])  # forward
    np.testing.assert_array_equal(XR_TO_BASE @ [-1, 0, 0], [0, 1, 0])  # left
    np.testing.assert_array_equal(XR_TO_BASE @ [0, 1, 0], [0, 0, 1])  # up
    assert np.isclose(np.linalg.det(XR_TO_BASE), 1.0)  # a rotation: handedness kept
    xr = XrMapping(START)
    xr.update(_xr(0.0, [0.2, 1.0, -0.3]), hold=True)  # press anywhere: the anchor
    ref = xr.update(_xr(0.02, [0.2 - 0.01, 1.0 + 0.02, -0.3 - 0.03], turn_y=0.1), hold=True)
    np.testing.assert_allclose(ref.pose.translation - START.translation, [0.03, 0.01, 0.02], atol=1e-12)
    turn = ref.pose.rotation @ START.rotation.T  # a left turn about up is a turn about base z
    np.testing.assert_allclose(pin.log3(turn), [0, 0, 0.1], atol=1e-12)


def test_webxr_jump_reanchors_instead_of_moving() -> None:
    xr = XrMapping(START, max_jump=0.05, max_turn=math.radians(30))
    xr.update(_xr(0.0, [0, 0, 0]), hold=True)
    before = xr.update(_xr(0.02, [0.01, 0, 0]), hold=True).pose
    jumped = xr.update(_xr(0.04, [0.5, 0, 0]), hold=True).pose  # 49 cm in one frame: relocalisation
    np.testing.assert_allclose(jumped.homogeneous, before.homogeneous, atol=1e-12)
    assert xr.jumps == 1
    after = xr.update(_xr(0.06, [0.51, 0, 0]), hold=True).pose  # then it moves on from there
    np.testing.assert_allclose(after.translation - before.translation, [0, -0.01, 0], atol=1e-12)
    xr.update(_xr(0.08, [0.51, 0, 0], turn_y=1.0), hold=True)  # 57° in one frame
    assert xr.jumps == 2
    released = xr.update(_xr(0.1, [0.8, 0, 0]), hold=False).pose
    np.testing.assert_allclose(released.translation, after.translation, atol=1e-12)
