"""A phone emulated by headless Chromium (Selenium + CDP): it opens the real page and feeds its motion
sensors through ``Emulation.setSensorOverrideReadings``. Used by the browser tests and ``taskctl bench
phone``; needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package (dev extra)."""

from __future__ import annotations

import shutil
import tempfile

import numpy as np
from scipy.spatial.transform import Rotation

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
