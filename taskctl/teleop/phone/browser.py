"""A phone emulated by headless Chromium (Selenium + CDP): it opens the real page and feeds its motion
sensors through ``Emulation.setSensorOverrideReadings``. Used by the browser tests and ``taskctl bench
phone``; needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package (dev extra).
Also the loopback rig they run against: the live session with the simulator (``PhoneRig``), its probe sink."""

from __future__ import annotations

import secrets
import shutil
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from taskctl.teleop.bimanual import PairSource
from taskctl.teleop.joint_log import JointLogWriter
from taskctl.teleop.loop import RateLoop
from taskctl.teleop.phone.certs import ensure_certificate
from taskctl.teleop.phone.link import DEADMAN, PhoneLink
from taskctl.teleop.phone.teleop import PhoneTeleop, imu_csv_path
from taskctl.teleop.session import Session, Sink
from taskctl.teleop.sinks import MujocoSim
from taskctl.teleop.tracker import ControllerTracker

CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--ignore-certificate-errors",
    "--window-size=420,760",
)
MOTION_SENSORS = ("accelerometer", "linear-acceleration", "gravity", "gyroscope")


def browser_missing() -> str | None:
    """Why no emulated phone can run here, or None."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[dev]')"
    if shutil.which("chromium") is None or shutil.which("chromedriver") is None:
        return "no chromium/chromedriver (apt-get install -y chromium chromium-driver)"
    return None


class EmulatedPhone:
    """Headless Chromium on the page at ``url`` with overridable motion sensors (a fresh profile)."""

    def __init__(self) -> None:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self._profile = tempfile.TemporaryDirectory(prefix="taskctl-chromium-")
        options = webdriver.ChromeOptions()
        options.binary_location = shutil.which("chromium") or "chromium"
        for flag in CHROMIUM_FLAGS:
            options.add_argument(flag)
        options.add_argument(f"--user-data-dir={self._profile.name}")
        options.accept_insecure_certs = True
        self.driver = webdriver.Chrome(options=options, service=Service(shutil.which("chromedriver")))
        for sensor in (*MOTION_SENSORS, "absolute-orientation", "relative-orientation"):
            self.cdp("Emulation.setSensorOverrideEnabled", enabled=True, type=sensor)

    def cdp(self, method: str, **params: object) -> dict:
        return self.driver.execute_cdp_cmd(method, params)

    def open(self, url: str) -> None:
        self.driver.get(url)

    def set_motion(self, accel: np.ndarray, gyro: np.ndarray, quat: np.ndarray) -> None:
        """The device's specific force (3,) [m/s², device frame, gravity included], angular rate (3,) [rad/s,
        device frame] and orientation ``(w, x, y, z)`` device→earth; gravity is the earth's z axis."""
        quat = np.asarray(quat, dtype=float)
        gravity = Rotation.from_quat(quat[[1, 2, 3, 0]]).inv().apply([0.0, 0.0, 9.80665])
        readings = {
            "accelerometer": accel,
            "linear-acceleration": np.asarray(accel) - gravity,
            "gravity": gravity,
            "gyroscope": gyro,
        }
        for sensor, (x, y, z) in readings.items():
            self.cdp(
                "Emulation.setSensorOverrideReadings",
                type=sensor,
                reading={"xyz": {"x": float(x), "y": float(y), "z": float(z)}},
            )
        w, x, y, z = (float(v) for v in quat)
        for sensor in ("absolute-orientation", "relative-orientation"):
            self.cdp(
                "Emulation.setSensorOverrideReadings",
                type=sensor,
                reading={"quaternion": {"x": x, "y": y, "z": z, "w": w}},
            )

    def click(self, element_id: str) -> None:
        self.driver.find_element("id", element_id).click()

    def hold(self, pressed: bool) -> None:
        """Press or release the hold button with real pointer events."""
        from selenium.webdriver.common.action_chains import ActionChains

        actions = ActionChains(self.driver)
        if pressed:
            actions.move_to_element(self.driver.find_element("id", "hold")).click_and_hold()
        else:
            actions.release()
        actions.perform()

    def status(self) -> str:
        return self.driver.find_element("id", "status").text

    def script(self, code: str, *args: object) -> object:
        return self.driver.execute_script(code, *args)

    def screenshot(self, path: str) -> None:
        self.driver.save_screenshot(path)

    def close(self) -> None:
        try:
            self.driver.quit()
        finally:
            self._profile.cleanup()


class ProbeSink:
    """A sink wrapper that records every command it passes on, with the server times of the samples the
    source consumed since the previous command (the end-to-end latency probe of ``taskctl bench phone``).

    Attributes:
        commands: (monotonic time [s], q_cmd) of each command applied, in order.
        latencies: per consumed sample, command time − the sample's server time, and command time − its
            arrival at the server [s].
    """

    def __init__(self, sink: Sink, link: PhoneLink) -> None:
        self.sink, self.link = sink, link
        self.commands: list[tuple[float, np.ndarray]] = []
        self.latencies: list[tuple[float, float]] = []
        self._lock = threading.Lock()

    def apply(self, q_cmd: np.ndarray, qdot_cmd: np.ndarray, t: float) -> None:
        self.sink.apply(q_cmd, qdot_cmd, t)
        now = time.monotonic()
        consumed = self.link.take_consumed()
        with self._lock:
            self.commands.append((now, q_cmd.copy()))
            self.latencies.extend((now - t_sample, now - arrival) for t_sample, arrival in consumed)

    def read(self) -> tuple[np.ndarray, pin.SE3]:
        return self.sink.read()

    def reset(self, q: np.ndarray) -> None:
        self.sink.reset(q)

    def q_at(self, since: float) -> np.ndarray:
        """The commanded configurations [rad] applied after monotonic time ``since``, (k, n)."""
        with self._lock:
            return np.array([q for t, q in self.commands if t > since])


class PhoneRig:
    """A live phone session on loopback: the MuJoCo Baxter (kinematic), the standard stack and ``solver``, the
    session ticking in real time in a thread, the phone server on a free port, and its joint log and IMU CSV
    in ``folder``.

    Args:
        folder: where the certificate, the joint log ``log.csv`` and ``log.imu.csv`` go.
        rate: control rate [Hz]; deadman: the phone deadman [s].
        arms: ``("left", "right")`` for both arms, each driven by its own phone page (``url_for(arm)``; the
            bimanual stack on the 14-joint model; recordings ``log.<arm>.imu.csv``); empty: the left arm.
    """

    def __init__(
        self,
        folder: Path,
        solver: str = "hqp",
        rate: float = 100.0,
        deadman: float = DEADMAN,
        arms: tuple[str, ...] = (),
    ) -> None:
        from robots import baxter
        from tasks.bimanual import GRIPPERS, bimanual_stack

        folder.mkdir(parents=True, exist_ok=True)
        which = "both" if arms else "left"
        self.model = baxter.load(which)
        cert, key = ensure_certificate(folder / "cert", addresses=["127.0.0.1"])
        self.log_path = folder / "log.csv"
        self.imu_path = imu_csv_path(self.log_path)
        imu = {arm: imu_csv_path(self.log_path, arm) for arm in arms} if arms else self.imu_path
        self.teleop = PhoneTeleop(
            self.model, secrets.token_urlsafe(16), cert, key, port=0, deadman=deadman, imu_csv=imu, arms=arms
        )
        frames = GRIPPERS if arms else "left_gripper"
        self.sim = MujocoSim(self.model, baxter.mujoco_model(), 1.0 / rate, True, frames)
        self.probe = ProbeSink(self.sim, self.teleop.link)
        self.log = JointLogWriter(self.log_path, self.model.joint_names, GRIPPERS[1:] if arms else ())
        tracked = baxter.load(which)
        stack = bimanual_stack(tracked) if arms else None
        tracker = ControllerTracker(tracked, solver, 1.0 / rate, frames, stack)
        self.messages: list[str] = []
        sources = self.teleop.make_source if not arms else self._pair
        self.session = Session(
            self.model, tracker, self.probe, sources, baxter.neutral(which), self.log, self._notify
        )
        self.session.warm_up()  # (the kernels compile here, as at the prompt, not in the first ticks)
        self.teleop.start(self.session)
        self.loop = RateLoop(rate, realtime=True)
        self._thread = threading.Thread(target=self.loop.run, args=(self.session.tick,), daemon=True)
        self._thread.start()

    def _pair(self, q: np.ndarray) -> PairSource:
        left, right = (self.teleop.arm_source(arm, q) for arm in ("left", "right"))
        return PairSource(left, right, independent=True)

    def _notify(self, message: str) -> None:
        self.messages.append(message)
        self.teleop.notify(message)

    @property
    def url(self) -> str:
        return self.teleop.url

    def close(self) -> str:
        """Exit the session, stop the loop and the server; returns the server's counts line."""
        self.session.command("exit")
        self._thread.join(timeout=10)
        self.session.close()
        self.sim.close()
        return self.teleop.stop()
