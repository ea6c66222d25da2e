"""Teleoperation driver: reference sources, the session state machine, its fixed-rate loop, the joint log,
hold-to-move (``hold``), the live phone (``taskctl.teleop.phone``) and the commands ``taskctl demo``,
``taskctl track``, ``taskctl teleop`` and ``taskctl log plot``."""

from taskctl.teleop.hold import HoldClutch
from taskctl.teleop.joint_log import JointLog, JointLogWriter, LogRow, read_joint_log
from taskctl.teleop.loop import LoopStats, RateLoop
from taskctl.teleop.session import HELP, Command, Session, SessionState, Sink, Tracker
from taskctl.teleop.sources import HalfCircle, Replay, SofarMat, SourceError, Trajectory, make_source
from taskctl.teleop.tracker import ControllerTracker

__all__ = [
    "HELP",
    "Command",
    "HalfCircle",
    "HoldClutch",
    "JointLog",
    "JointLogWriter",
    "LogRow",
    "LoopStats",
    "RateLoop",
    "Replay",
    "Session",
    "SessionState",
    "Sink",
    "SofarMat",
    "SourceError",
    "ControllerTracker",
    "Tracker",
    "Trajectory",
    "make_source",
    "read_joint_log",
]
