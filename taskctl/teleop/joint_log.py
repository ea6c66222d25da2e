"""Joint log: one CSV row per control tick, written line-buffered so a crash loses at most the line being
written; plus its reader.

Columns: ``t`` [s], ``state``, ``status`` (the solve's outcome or why the robot was held), ``tick_us``
[µs], ``q_cmd.<joint>`` [rad], ``qdot_cmd.<joint>`` [rad/s], ``q_sim.<joint>`` [rad] (the configuration read
back from the robot/simulator), the reference ``ref_x…ref_z`` [m], ``ref_qw…ref_qz``, ``ref_vx…ref_wz``
[m/s, rad/s], the measured end effector ``ee_x…ee_qz`` and the error ``err_x…err_z`` [m],
``err_rx…err_rz`` [rad] (``[p_ref − p; log(R_ref·Rᵀ)]``, base frame). A log of several end effectors (both
arms) has those of the first one unprefixed and, after them, the same 26 columns of each other one prefixed
``<frame>.`` (e.g. ``right_gripper.ref_x``). Lines starting with ``#`` are events (``# <t> <text>``:
commands, stalls).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from taskctl.geometry import matrix_to_quat, pose_error
from taskctl.metrics import summarize

_POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")
_TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
_ERROR = ("x", "y", "z", "rx", "ry", "rz")
RUNNING = "running"


def _pose_columns(prefix: str = "") -> list[str]:
    return [
        *(f"{prefix}ref_{c}" for c in _POSE),
        *(f"{prefix}ref_{c}" for c in _TWIST),
        *(f"{prefix}ee_{c}" for c in _POSE),
        *(f"{prefix}err_{c}" for c in _ERROR),
    ]


def log_columns(joint_names: Sequence[str], frames: Sequence[str] = ()) -> list[str]:
    """The header of a joint log for these joints (and the other end effectors ``frames``)."""
    return [
        "t",
        "state",
        "status",
        "tick_us",
        *(f"q_cmd.{j}" for j in joint_names),
        *(f"qdot_cmd.{j}" for j in joint_names),
        *(f"q_sim.{j}" for j in joint_names),
        *_pose_columns(),
        *(c for frame in frames for c in _pose_columns(f"{frame}.")),
    ]


@dataclass(frozen=True)
class LogRow:
    """One tick: what was commanded, what the robot did, and the reference it was tracking.

    Attributes:
        t: tick time [s] since the session started.
        state: the session state (``running``, ``paused``, ``idle``).
        status: ``ok``, or why the command was not a normal solve (``failed: …``, ``stalled``, ``held``).
        tick_us: compute time of the command (source + tracker) [µs].
        q_cmd, qdot_cmd: commanded joint positions [rad] and velocities [rad/s].
        q_sim: joint positions read back from the sink [rad].
        ref_pose, ref_twist: the reference tracked at this tick (base frame).
        ee_pose: the end-effector pose read back from the sink (base frame).
        others: ``(ref_pose, ref_twist, ee_pose)`` of each other end effector of the log.
    """

    t: float
    state: str
    status: str
    tick_us: float
    q_cmd: np.ndarray
    qdot_cmd: np.ndarray
    q_sim: np.ndarray
    ref_pose: pin.SE3
    ref_twist: np.ndarray
    ee_pose: pin.SE3
    others: tuple[tuple[pin.SE3, np.ndarray, pin.SE3], ...] = ()


class JointLogWriter:
    """Writes a joint log (see the module docstring). Line-buffered: every row and event reaches the OS as
    soon as it is written. Use as a context manager or call ``close``."""

    def __init__(self, path: str | Path, joint_names: Sequence[str], frames: Sequence[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.n = len(joint_names)
        self.frames = tuple(frames)
        self._file = self.path.open("w", buffering=1, newline="")
        self._file.write(",".join(log_columns(joint_names, self.frames)) + "\n")

    def write(self, row: LogRow) -> None:
        """Append one tick (``ValueError`` when its other end effectors are not the log's)."""
        if len(row.others) != len(self.frames):
            raise ValueError(f"a row of {len(row.others)} other end effectors for a log of {self.frames}")
        values = np.concatenate(
            [
                [row.tick_us],
                _joint_vector(row.q_cmd, self.n),
                _joint_vector(row.qdot_cmd, self.n),
                _joint_vector(row.q_sim, self.n),
                *_tracking_values(row.ref_pose, row.ref_twist, row.ee_pose),
                *(v for other in row.others for v in _tracking_values(*other)),
            ]
        )
        numbers = ",".join(f"{v:.10g}" for v in values)
        self._file.write(f"{row.t:.6f},{row.state},{_clean(row.status)},{numbers}\n")

    def event(self, t: float, text: str) -> None:
        """Append an event line ``# <t> <text>`` (a command, a stall) and flush."""
        self._file.write(f"# {t:.6f} {_clean(text)}\n")
        self._file.flush()

    @property
    def closed(self) -> bool:
        """True once ``close`` has run."""
        return self._file.closed

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if not self._file.closed:
            self._file.flush()
            self._file.close()

    def __enter__(self) -> JointLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class JointLog:
    """A joint log read back. Arrays have one row per tick; ``events`` are ``(t, text)`` pairs."""

    joint_names: tuple[str, ...]
    t: np.ndarray
    state: np.ndarray
    status: np.ndarray
    tick_us: np.ndarray
    q_cmd: np.ndarray
    qdot_cmd: np.ndarray
    q_sim: np.ndarray
    ref_pos: np.ndarray
    ref_quat: np.ndarray
    ref_twist: np.ndarray
    ee_pos: np.ndarray
    ee_quat: np.ndarray
    pos_err: np.ndarray
    ori_err: np.ndarray
    events: list[tuple[float, str]]
    others: dict[str, JointLog] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def frames(self) -> tuple[str, ...]:
        """The other end effectors of the log (each one's log: ``others[frame]``)."""
        return tuple(self.others)

    def running(self) -> JointLog:
        """Only the ticks during which the session was running."""
        keep = self.state == RUNNING
        fields = {name: getattr(self, name) for name in self.__dataclass_fields__}
        arrays = {k: v[keep] for k, v in fields.items() if isinstance(v, np.ndarray)}
        others = {frame: log.running() for frame, log in self.others.items()}
        return JointLog(**{**fields, **arrays, "others": others})

    def summary(
        self, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray
    ) -> dict[str, float | int | None]:
        """``taskctl.metrics.summarize`` of the running ticks; failures: ticks whose status is not ok."""
        run = self.running()
        return summarize(
            t=run.t,
            pos_err=run.pos_err,
            ori_err=run.ori_err,
            ref_twist=run.ref_twist,
            q=run.q_cmd,
            qdot=run.qdot_cmd,
            q_min=q_min,
            q_max=q_max,
            v_max=v_max,
            tick_us=run.tick_us,
            failures=int(np.count_nonzero(run.status != "ok")),
        )


def read_joint_log(path: str | Path) -> JointLog:
    """Read a joint log. A truncated last line (a crash mid-write) is dropped; any other malformed line raises
    ``ValueError`` naming it."""
    path = Path(path)
    text = path.read_text()
    lines = text.splitlines()
    if not lines:
        raise ValueError(f"{path}: empty joint log (no header)")
    header = lines[0].split(",")
    joints = tuple(c.split(".", 1)[1] for c in header if c.startswith("q_cmd."))
    frames = tuple(c.split(".", 1)[0] for c in header if c.endswith(".ref_x"))
    if header != log_columns(joints, frames):
        raise ValueError(f"{path}: not a joint log header")
    complete = text.endswith("\n")
    events: list[tuple[float, str]] = []
    rows: list[list[str]] = []
    for number, line in enumerate(lines[1:], start=2):
        last = number == len(lines)
        if line.startswith("#"):
            stamp, _, event = line[2:].partition(" ")
            events.append((float(stamp), event))
            continue
        fields = next(csv.reader(io.StringIO(line)))
        if len(fields) != len(header) or (last and not complete):
            if last:
                break
            raise ValueError(f"{path}:{number}: {len(fields)} fields, expected {len(header)}")
        rows.append(fields)
    return _columns_to_log(joints, frames, rows, events)


_TRACKING = (3, 4, 6, 3, 4, 3, 3)  # widths of ref_pos, ref_quat, ref_twist, ee_pos, ee_quat, pos_err, ori_err


def _columns_to_log(
    joints: tuple[str, ...], frames: tuple[str, ...], rows: list[list[str]], events: list[tuple[float, str]]
) -> JointLog:
    n, width = len(joints), sum(_TRACKING)
    text = np.array([r[:3] for r in rows], dtype=str).reshape(-1, 3)
    num = np.array([r[3:] for r in rows], dtype=float).reshape(-1, 1 + 3 * n + width * (1 + len(frames)))
    t = np.array([float(r[0]) for r in rows])
    cut = np.cumsum([1, n, n, n, *_TRACKING])
    parts = np.split(num[:, : cut[-1]], cut, axis=1)
    log = JointLog(
        joint_names=joints,
        t=t,
        state=text[:, 1],
        status=text[:, 2],
        tick_us=parts[0][:, 0],
        q_cmd=parts[1],
        qdot_cmd=parts[2],
        q_sim=parts[3],
        ref_pos=parts[4],
        ref_quat=parts[5],
        ref_twist=parts[6],
        ee_pos=parts[7],
        ee_quat=parts[8],
        pos_err=parts[9],
        ori_err=parts[10],
        events=events,
    )
    others = {}
    for k, frame in enumerate(frames):
        start = cut[-1] + k * width
        block = np.split(num[:, start : start + width], np.cumsum(_TRACKING)[:-1], axis=1)
        others[frame] = replace(log, **dict(zip(_TRACKING_FIELDS, block, strict=True)))
    return replace(log, others=others)


_TRACKING_FIELDS = ("ref_pos", "ref_quat", "ref_twist", "ee_pos", "ee_quat", "pos_err", "ori_err")


def _tracking_values(ref_pose: pin.SE3, ref_twist: np.ndarray, ee_pose: pin.SE3) -> list[np.ndarray]:
    return [_pose_values(ref_pose), ref_twist, _pose_values(ee_pose), pose_error(ref_pose, ee_pose)]


def _pose_values(pose: pin.SE3) -> np.ndarray:
    return np.concatenate([pose.translation, matrix_to_quat(pose.rotation)])


def _joint_vector(values: np.ndarray, n: int) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.shape != (n,):
        raise ValueError(f"expected a joint vector of length {n}, got shape {values.shape}")
    return values


def _clean(text: str) -> str:
    """Text safe inside one CSV field / one event line."""
    return " ".join(str(text).replace(",", ";").split())
