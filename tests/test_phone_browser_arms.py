"""Two phone pages in two headless Chromiums (sensors emulated through CDP) driving both arms of the MuJoCo
Baxter through one server over TLS on 127.0.0.1: each arm moves only while its own hold is pressed, and
closing one page holds that arm while the other keeps moving."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from phone_cases import wait_for

from taskctl.teleop.phone.browser import EmulatedPhone, PhoneRig, browser_missing

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(browser_missing() is not None, reason=str(browser_missing())),
    pytest.mark.xdist_group("browser"),  # (one worker: the tests share one session and browser, in order)
]

FLAT = np.array([1.0, 0.0, 0.0, 0.0])
GRAVITY_UP = np.array([0.0, 0.0, 9.80665])
TURNING = np.array([0.0, 0.0, 0.5])  # rad/s about the screen normal
ARMS = {"left": slice(0, 7), "right": slice(7, 14)}


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[PhoneRig]:
    rig = PhoneRig(tmp_path_factory.mktemp("phones"), arms=("left", "right"), deadman=0.5)
    yield rig
    rig.close()


@pytest.fixture(scope="module")
def phones(rig: PhoneRig) -> Iterator[dict[str, EmulatedPhone]]:
    phones: dict[str, EmulatedPhone] = {}
    try:
        for arm in ARMS:
            phones[arm] = EmulatedPhone()
            phones[arm].set_motion(GRAVITY_UP, TURNING, FLAT)
            phones[arm].open(rig.teleop.url_for(arm))
        yield phones
    finally:
        for phone in phones.values():
            phone.close()


def _moved(rig: PhoneRig, since: float) -> dict[str, float]:
    """Per arm, the largest range of a commanded joint after monotonic time ``since`` [rad]."""
    q = rig.probe.q_at(since)
    assert len(q) > 10
    return {arm: float(np.ptp(q[:, joints], axis=0).max()) for arm, joints in ARMS.items()}


def _hold_for(phone: EmulatedPhone, seconds: float) -> None:
    phone.hold(True)
    time.sleep(seconds)
    phone.hold(False)


@pytest.fixture(scope="module")
def running(rig: PhoneRig, phones: dict[str, EmulatedPhone]) -> dict[str, EmulatedPhone]:
    """Both pages started: sensors on, the session running (the second Start is "already running")."""
    links = {arm: rig.teleop.arms[arm].link for arm in ARMS}
    for arm, phone in phones.items():
        phone.click("start")
        wait_for(lambda phone=phone, arm=arm: f"{arm} arm" in phone.status() and "operator" in phone.status())
    wait_for(lambda: rig.session.state.value == "running" and min(lk.received for lk in links.values()) > 30)
    return phones


def test_each_arm_moves_only_while_its_own_hold_is_pressed(rig: PhoneRig, running: dict) -> None:
    phones = running
    since = time.monotonic()
    time.sleep(0.5)
    assert max(_moved(rig, since).values()) < 1e-9  # both phones turning, neither held: both arms still
    for arm, other in (("left", "right"), ("right", "left")):
        time.sleep(1.5)  # the arm released before settles on its held reference
        since = time.monotonic()
        _hold_for(phones[arm], 0.8)
        moved = _moved(rig, since)
        assert moved[arm] > 0.05  # ≈ 0.4 rad of wrist turn in 0.8 s at 0.5 rad/s
        assert moved[other] < 1e-3 * moved[arm], moved  # the other arm stays where it settled
    for arm in ARMS:
        assert rig.teleop.arms[arm].link.recorder.rows > 60  # each phone recorded in its own CSV
        assert rig.teleop.arms[arm].link.recorder.path.name == f"log.{arm}.imu.csv"


def test_closing_one_page_holds_that_arm_and_the_other_keeps_moving(rig: PhoneRig, running: dict) -> None:
    left, right = running["left"], running["right"]
    link = rig.teleop.arms["right"].link
    left.hold(True)
    right.hold(True)
    time.sleep(0.6)
    assert min(_moved(rig, time.monotonic() - 0.3).values()) > 1e-3  # both moving
    right.open("about:blank")  # the right page goes, its hold still pressed
    wait_for(lambda: link.stalled, timeout=3.0)
    stalled = time.monotonic()
    time.sleep(0.6)
    moved = _moved(rig, stalled + 0.05)  # (from a tick after the stall)
    left.hold(False)
    assert moved["right"] == 0.0 and moved["left"] > 1e-2  # right held exactly, left still turning
    assert not rig.teleop.arms["left"].link.stalled and "stalled" not in left.status().split("\n")[0]
    assert any("right arm stalled" in m for m in rig.messages)
    assert not any("left arm stalled" in m for m in rig.messages)
    right.open(rig.teleop.url_for("right"))  # back: the page says its arm is held until a new press
    right.set_motion(GRAVITY_UP, TURNING, FLAT)
    right.click("start")
    wait_for(lambda: "right arm" in right.status() and "stalled" in right.status())
    since = time.monotonic()
    time.sleep(0.4)
    assert _moved(rig, since)["right"] == 0.0 and link.stalled
    right.hold(True)
    wait_for(lambda: not link.stalled, timeout=3.0)
    time.sleep(0.4)
    right.hold(False)
    assert _moved(rig, since)["right"] > 1e-3
