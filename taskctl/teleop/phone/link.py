"""The hand-over between the phone server (its own thread) and the control loop, the IMU CSV recorder, and
``LivePhone``, the reference source the session ticks (deadman included)."""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from pathlib import Path
from typing import TextIO

import pinocchio as pin

from estimators import ImuSample, Pipeline, PipelineConfig, SampleValidator
from taskctl.reference import Reference
from taskctl.teleop.hold import LIVE_SAMPLE_PERIOD, HoldClutch
from taskctl.teleop.phone.protocol import Drops, PoseSample
from taskctl.teleop.phone.webxr import XrMapping

DEADMAN = 0.25  # s without a sample before the robot is held
INBOX_FULL = "inbox_full"


class ImuRecorder:
    """Writes samples as the project's IMU CSV (``estimators.read_imu_csv``) plus a ``hold`` column, line by
    line, with round-trip float precision. Quaternion columns: if the first sample has one."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO | None = None
        self._quat = False
        self.rows = 0

    def write(self, sample: ImuSample, hold: bool) -> None:
        if self._file is None:
            self._quat = sample.quat is not None
            self._file = self.path.open("w", newline="")
            self._file.write("t,gx,gy,gz,ax,ay,az," + ("qw,qx,qy,qz," if self._quat else "") + "hold\n")
        values = [sample.t, *sample.gyro, *sample.accel]
        if self._quat:
            values += [math.nan] * 4 if sample.quat is None else list(sample.quat)
        self._file.write(",".join(repr(float(v)) for v in values) + f",{int(hold)}\n")
        self.rows += 1

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


class PhoneLink:
    """Thread-safe inbox of samples from the server, and what the page is shown.

    The server ``push``es rows (server-clock samples with their hold state); the source ``drain``s them each
    tick. A full inbox drops the oldest rows and counts them (``inbox_full``).

    Attributes:
        received: rows accepted into the inbox; drops: rejected messages/rows per reason (all clients).
        connected: an operator is connected; last_arrival: server time [s] of the last accepted row.
        stalled: the deadman holds the robot; message: the session's last message.
        hold: the session's ``clutch on|off``, the hold of sources without a hold button (Sensor Logger).
    """

    def __init__(self, recorder: ImuRecorder | None = None, capacity: int = 4096) -> None:
        self.recorder = recorder
        self.received = 0
        self.drops = Drops()
        self.connected = False
        self.last_arrival: float | None = None
        self.stalled = False
        self.message = ""
        self.hold = False
        self._lock = threading.Lock()
        self._inbox: deque[tuple[ImuSample | PoseSample, bool, float]] = deque()
        self._capacity = capacity
        self._consumed: deque[tuple[float, float]] = deque(maxlen=capacity)  # (bounded: nobody may take it)

    def push(self, sample: ImuSample | PoseSample, hold: bool, arrival: float) -> None:
        with self._lock:
            if len(self._inbox) >= self._capacity:
                self._inbox.popleft()
                self.drops[INBOX_FULL] += 1
            self._inbox.append((sample, hold, arrival))
            self.received += 1
            self.last_arrival = arrival

    def set_connected(self, connected: bool) -> None:
        with self._lock:
            self.connected = connected

    def drain(self) -> list[tuple[ImuSample | PoseSample, bool]]:
        with self._lock:
            rows = [(sample, hold) for sample, hold, _ in self._inbox]
            self._consumed.extend((sample.t, arrival) for sample, _, arrival in self._inbox)
            self._inbox.clear()
            return rows

    def take_consumed(self) -> list[tuple[float, float]]:
        """(sample time, arrival time) on the server clock [s] of the rows drained since the last call (the
        bench's latency probe)."""
        with self._lock:
            consumed = list(self._consumed)
            self._consumed.clear()
            return consumed


class LivePhone:
    """The live phone as a ``ReferenceSource`` (``Calibratable``; the page's hold button is the clutch, the
    ``clutch`` command that of Sensor Logger's rows).

    IMU rows that pass the pipeline's sample checks (the others are counted in the link's drops as
    ``sample_<reason>``) go through ``HoldClutch`` (the same ``estimators.Pipeline`` as ``replay:``) and are
    recorded with the hold state the clutch saw, so the recording replays to the same references; WebXR
    poses go through ``XrMapping``. Before the first sample, and after the deadman fired (no row for
    ``deadman`` seconds, or the operator disconnected), ``at`` returns None so the session holds the robot
    and says it stalled; motion resumes only at the next press of hold (a hold kept pressed through the
    stall must be released first).
    """

    duration = math.inf

    def __init__(
        self, link: PhoneLink, start: pin.SE3, deadman: float = DEADMAN, pipeline: Pipeline | None = None
    ) -> None:
        if not deadman > 0:
            raise ValueError(f"deadman must be positive, got {deadman}")
        self.link = link
        self.deadman = deadman
        pipeline = pipeline or Pipeline(PipelineConfig(sample_period=LIVE_SAMPLE_PERIOD))
        self.imu = HoldClutch(pipeline, start)
        self._validator = SampleValidator(pipeline.config.limits)
        self.xr = XrMapping(start)
        self._last: Reference | None = None
        self._stalled = False
        self._need_release = False

    def at(self, t: float) -> Reference | None:
        rows = self.link.drain()
        for sample, hold in rows:
            if self._need_release:
                self._need_release = hold
                hold = False
            if isinstance(sample, ImuSample):
                reason = self._validator.check(sample)
                if reason is not None:  # never fed nor recorded: live and replay see the same samples
                    self.link.drops[f"sample_{reason}"] += 1
                    continue
                if not self.imu.holding and self._last is not None:  # after WebXR poses: from there
                    self.imu.held_pose = self._last.pose
                reference = self.imu.update(sample, hold)
                if self.link.recorder is not None:
                    self.link.recorder.write(sample, hold)
            else:
                if not self.xr.holding and self._last is not None:  # a press moves from the reference
                    self.xr.held_pose = self._last.pose
                reference = self.xr.update(sample, hold)
            if reference is not None:
                self._last = reference
            if self._stalled and (self.imu.holding or self.xr.holding):
                self._stalled = self.link.stalled = False
        if rows and self.link.recorder is not None:
            self.link.recorder.flush()
        if self._last is None:
            return None
        last = self.link.last_arrival
        if not self._stalled and (
            not self.link.connected or last is None or time.monotonic() - last > self.deadman
        ):
            self._stalled = self.link.stalled = self._need_release = True
            self.imu.release()
            self.xr.release()
        return None if self._stalled else self._last

    def clutch(self, engaged: bool) -> str:
        self.link.hold = engaged
        state = "engaged" if engaged else "released"
        return f"hold {state} for Sensor Logger pushes (the page has its own hold button)"

    def calibrate(self, ee_pose: pin.SE3) -> str:
        self.imu.release()
        self.imu.anchor(ee_pose)
        self.xr.anchor(ee_pose)
        if self._last is not None:
            self._last = Reference(self._last.t, pin.SE3(ee_pose))
        return "calibrated: press hold to move from the end effector's pose"
