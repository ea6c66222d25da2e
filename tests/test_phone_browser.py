"""The phone page in a real browser (headless Chromium, sensors emulated through CDP) driving the live
session with the MuJoCo Baxter over TLS on 127.0.0.1. One browser and one session for the module."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest
from phone_cases import wait_for
from scipy.spatial.transform import Rotation

from robots import baxter
from taskctl.teleop.joint_log import read_joint_log
from taskctl.teleop.phone.browser import EmulatedPhone, PhoneRig, browser_missing
from taskctl.teleop.sources import EE_FRAME, Replay

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(browser_missing() is not None, reason=str(browser_missing())),
    pytest.mark.xdist_group("browser"),  # (one worker: the tests share one session and browser, in order)
]

FLAT = np.array([1.0, 0.0, 0.0, 0.0])  # lying flat, screen up
GRAVITY_UP = np.array([0.0, 0.0, 9.80665])


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[PhoneRig]:
    rig = PhoneRig(tmp_path_factory.mktemp("phone"))
    yield rig
    rig.close()


@pytest.fixture(scope="module")
def phone(rig: PhoneRig) -> Iterator[EmulatedPhone]:
    phone = EmulatedPhone()
    phone.set_motion(GRAVITY_UP, np.zeros(3), FLAT)
    phone.open(rig.url)
    yield phone
    phone.close()


def _imu_rows(rig: PhoneRig) -> np.ndarray:
    lines = rig.imu_path.read_text().splitlines()[1:] if rig.imu_path.exists() else []
    rows = [[float(v) for v in line.split(",")] for line in lines if line.count(",") == 11]
    return np.array(rows).reshape(len(rows), 12)


def _ee(q: np.ndarray) -> pin.SE3:
    model = baxter.load()
    model.update(q)
    return model.frame_pose(EE_FRAME)


def test_emulated_motion_reaches_the_estimator_in_project_units_and_axes(
    rig: PhoneRig, phone: EmulatedPhone
) -> None:
    gyro = np.array([0.2, -0.3, 0.5])  # rad/s, device x, y, z
    accel = np.array([0.1, -0.1, 9.8])  # m/s², device frame, gravity included (0.1 steps, nearly flat)
    quat = Rotation.from_euler("z", 30, degrees=True).as_quat()[[3, 0, 1, 2]]
    phone.set_motion(accel, gyro, quat)
    phone.click("start")
    wait_for(lambda: rig.session.state.value == "running" and len(_imu_rows(rig)) > 30)
    last = _imu_rows(rig)[-10:]  # t, gx, gy, gz, ax, ay, az, qw, qx, qy, qz, hold: what the pipeline got
    np.testing.assert_allclose(last[:, 1:4], np.tile(gyro, (10, 1)), atol=np.radians(0.1))  # 0.1 deg/s steps
    np.testing.assert_allclose(last[:, 4:7], np.tile(accel, (10, 1)), atol=1e-9)
    np.testing.assert_allclose(np.abs(last[:, 7:11] @ quat), 1.0, atol=1e-6)
    assert np.all(np.diff(_imu_rows(rig)[:, 0]) > 0)  # server-clock sample times, strictly increasing
    assert np.all(last[:, 0] <= time.monotonic())
    assert "running" in phone.status() and "operator" in phone.status()


def test_deviceorientation_fallback_quaternion_is_intrinsic_zxy(phone: EmulatedPhone) -> None:
    for alpha, beta, gamma in ((30.0, 0.0, 0.0), (10.0, 50.0, -20.0), (200.0, -80.0, 60.0)):
        q = np.array(phone.script("return taskctlPhone.eulerToQuat(...arguments)", alpha, beta, gamma))
        expected = Rotation.from_euler("ZXY", [alpha, beta, gamma], degrees=True).as_quat()[[3, 0, 1, 2]]
        assert abs(q @ expected) == pytest.approx(1.0, abs=1e-12)


def test_malformed_flood_is_counted_and_moves_nothing(rig: PhoneRig, phone: EmulatedPhone) -> None:
    dropped = sum(rig.teleop.link.drops.values())
    since = time.monotonic()
    phone.script(
        "const bad = arguments[0];"
        "for (let i = 0; i < 300; i++) taskctlPhone.state.ws.send(bad[i % bad.length]);",
        ["{", "[1]", '{"type": "imu", "s": [[1e99, NaN]]}', '{"type": "cmd", "cmd": 1}'],
    )
    wait_for(lambda: sum(rig.teleop.link.drops.values()) >= dropped + 300)
    time.sleep(0.3)
    assert np.ptp(rig.probe.q_at(since), axis=0).max() < 1e-12  # not held and never moved: held exactly
    wait_for(lambda: "dropped 300" in phone.status() or "dropped 3" in phone.status())  # shown on the page


def test_missing_or_wrong_token_gets_403_and_the_robot_stays(rig: PhoneRig, phone: EmulatedPhone) -> None:
    main = phone.driver.current_window_handle
    received = rig.teleop.link.received
    forbidden = rig.teleop.server.forbidden
    phone.driver.switch_to.new_window("tab")
    base = rig.url.split("?")[0]
    for url in (base, base + "?token=wrong", base + "ws?token="):
        phone.open(url)
        assert "forbidden" in phone.driver.find_element("tag name", "body").text
    phone.driver.close()
    phone.driver.switch_to.window(main)
    assert rig.teleop.server.forbidden == forbidden + 3
    assert rig.teleop.link.received >= received  # the real page kept streaming; the others sent nothing


def test_robot_follows_the_phone_while_held_and_stops_on_release(rig: PhoneRig, phone: EmulatedPhone) -> None:
    phone.set_motion(GRAVITY_UP, np.array([0.0, 0.0, 0.5]), FLAT)  # turning about the screen normal
    time.sleep(0.5)
    idle_since = time.monotonic()
    time.sleep(0.5)
    idle = rig.probe.q_at(idle_since)
    assert np.ptp(idle, axis=0).max() < 1e-9  # not held: the arm stays put whatever the phone does
    before = _ee(idle[-1])
    phone.hold(True)
    time.sleep(1.0)
    phone.hold(False)
    released = time.monotonic()
    time.sleep(1.0)  # the arm settles on the reference held at the release
    settled = time.monotonic()
    time.sleep(0.5)
    still = rig.probe.q_at(settled)
    first, last = _ee(still[0]), _ee(still[-1])
    drift = pin.log6(first.actInv(last)).vector / 0.5  # m/s, rad/s over the last 0.5 s
    assert np.linalg.norm(drift[3:]) < 0.05 and np.linalg.norm(drift[:3]) < 0.01  # settled (held: 0.5 rad/s)
    turn = pin.log3(_ee(still[-1]).rotation @ before.rotation.T)
    axis = before.rotation[:, 2]  # the device is aligned with the end effector: about the gripper's z
    assert 0.25 < turn @ axis < 0.7  # ≈ 0.5 rad in the 1 s held
    held_ref = Rotation.from_quat(read_joint_log(rig.log_path).ref_quat[-1][[1, 2, 3, 0]]).as_matrix()
    ref_turn = pin.log3(held_ref @ before.rotation.T)  # the reference turned about the gripper's z …
    # (off the axis: VQF's tilt settling from the first test's slightly tilted specific force)
    assert 0.3 < ref_turn @ axis < 0.7 and np.linalg.norm(ref_turn - (ref_turn @ axis) * axis) < 0.1
    # … and the arm followed it (within the standard stack's steady orientation error here, ≈ 0.1 rad)
    assert np.linalg.norm(turn - (turn @ axis) * axis) < 0.15
    assert released < settled


def test_closing_the_page_holds_the_robot_within_the_deadman(rig: PhoneRig, phone: EmulatedPhone) -> None:
    phone.set_motion(GRAVITY_UP, np.array([0.0, 0.0, 0.5]), FLAT)
    phone.hold(True)
    time.sleep(0.6)
    moving = rig.probe.q_at(time.monotonic() - 0.2)
    assert np.ptp(moving, axis=0).max() > 1e-3  # moving while held
    phone.screenshot(os.environ.get("TASKCTL_PHONE_SCREENSHOT", str(rig.log_path.with_name("phone.png"))))
    phone.open("about:blank")  # the page is gone (hold still "pressed" when it went)
    closed = time.monotonic()
    wait_for(lambda: rig.teleop.link.stalled, timeout=2.0)
    time.sleep(0.5)
    held = rig.probe.q_at(closed + rig.teleop.deadman + 0.05)  # from one tick after the deadman on
    assert len(held) > 5 and np.ptp(held, axis=0).max() < 1e-12  # held exactly, position and all
    assert any("stalled" in m for m in rig.messages)
    phone.open(rig.url)  # back: motion resumes only at the next press
    phone.set_motion(GRAVITY_UP, np.array([0.0, 0.0, 0.5]), FLAT)
    since = time.monotonic()
    phone.click("start")  # streams again ("already running")
    wait_for(lambda: "operator" in phone.status())
    time.sleep(0.5)
    assert rig.teleop.link.stalled and np.ptp(rig.probe.q_at(since), axis=0).max() < 1e-12
    phone.hold(True)
    wait_for(lambda: not rig.teleop.link.stalled, timeout=3.0)
    time.sleep(0.3)
    phone.hold(False)
    assert np.ptp(rig.probe.q_at(since), axis=0).max() > 1e-3


def test_the_recorded_imu_csv_replays_to_the_logged_references(rig: PhoneRig) -> None:
    log = read_joint_log(rig.log_path)  # first the log, then the recording (which is then ahead of it)
    rows = _imu_rows(rig)
    assert len(rows) > 100 and set(rows[:, -1]) == {0.0, 1.0}
    replay = Replay.from_file(rig.imu_path, _ee(baxter.neutral()))
    t0 = rows[0, 0]
    refs = [replay.at(t - t0) for t in rows[:, 0]]
    poses = np.array(
        [np.concatenate([r.pose.translation, Rotation.from_matrix(r.pose.rotation).as_quat()]) for r in refs]
    )
    ok = (log.status == "ok") & (log.state == "running")
    # every IMU reference the live session tracked is one the replay produces (the log's 10 digits)
    for position, quat in zip(log.ref_pos[ok], log.ref_quat[ok], strict=True):
        xyzw = quat[[1, 2, 3, 0]]
        distance = np.linalg.norm(poses[:, :3] - position, axis=1) + 1 - np.abs(poses[:, 3:] @ xyzw)
        assert distance.min() < 1e-7


def test_webxr_poses_injected_in_the_page_move_the_robot(rig: PhoneRig, phone: EmulatedPhone) -> None:
    time.sleep(1.5)  # the arm settles from the previous test
    since = time.monotonic()
    before = _ee(rig.probe.q_at(since - 0.5)[-1])
    ref_before = read_joint_log(rig.log_path).ref_pos[-1]
    phone.hold(True)
    phone.script(  # 5 cm up (WebXR +y) in 50 frames of 10 ms, each stamped when it is made, as rAF does
        "let k = 0;"
        "const frame = () => {"
        "  const up = {x: 0, y: 1.2 + 0.001 * k, z: 0};"
        "  taskctlPhone.injectXrPose(performance.now(), up, {x: 0, y: 0, z: 0, w: 1});"
        "  if (++k <= 50) setTimeout(frame, 10);"
        "};"
        "frame();"
    )
    time.sleep(1.5)
    phone.hold(False)
    after = _ee(rig.probe.q_at(since)[-1])
    ref_moved = read_joint_log(rig.log_path).ref_pos[-1] - ref_before
    np.testing.assert_allclose(ref_moved, [0.0, 0.0, 0.05], atol=2e-3)  # WebXR up is base +z, no jump
    moved = after.translation - before.translation
    assert moved[2] > 0.025 and np.linalg.norm(moved[:2]) < 0.015  # the arm went up with it
