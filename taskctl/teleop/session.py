"""The teleoperation session: the 2020 command set as a state machine around a tracker, a sink and a source.

States: ``idle`` (at the start configuration) → ``running`` ⇄ ``paused`` → ``exited``. Commands: ``start``,
``pause`` (hold the last commanded configuration; the source clock stops), ``stop`` (back to the start
configuration; tracker, tasks and source clock reset), ``set_default [Q1 … Qn]`` (the current or given
configuration becomes the start one, for the tracker, the sink and the source alike), ``calibration
[left|right]`` (capture the IMU↔end-effector alignment; with a side, of that arm only), ``clutch on|off``
(engage/disengage translation: an IMU source's own clutch, else a :class:`~taskctl.teleop.gate.PoseGate`),
``orientation on|off`` (the same for the orientation), ``exit``, ``help``. Each engage/release ramps in
over ``transition`` seconds (:class:`~taskctl.transition.ReferenceBlend`), so the command has no velocity
step. With several end effectors, one whose source has nothing (None in the tuple) is held alone, and said.
``Session.command(line)`` is what the interactive prompt calls; ``Session.tick(t)`` is what the fixed-rate
loop calls. Both are thread-safe.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from taskctl.model import RobotModel
from taskctl.reference import Reference, ReferenceSource
from taskctl.teleop.gate import PoseGate
from taskctl.teleop.joint_log import JointLogWriter, LogRow
from taskctl.transition import DEFAULT_DURATION, ReferenceBlend

References = Reference | tuple[Reference | None, ...]
"""One reference per end effector: a tuple for several (both arms), in the order of the tracker's frames; in a
tuple, None holds that end effector (its source stalled: zero velocity, its joints where they are)."""
SIDES = ("left", "right")
"""The arms of a two-arm session, in the order of its references."""

HELP = """commands:
  start              start (or resume) tracking the source
  pause              hold the last configuration; the source clock stops
  stop               go back to the start configuration and reset controller, tasks and source clock
  set_default [Q..]  make the current (or the given) configuration the start one
  calibration [SIDE] capture the IMU <-> end-effector alignment (IMU sources; SIDE left|right: one arm)
  clutch on|off      engage / disengage translation (released: the position holds)
  orientation on|off engage / disengage orientation tracking (released: the orientation holds)
  exit               shut down (the log is flushed)
  help               this text"""


class SessionState(str, Enum):
    """Where the session is."""

    IDLE = "idle"
    RUNNING = "running"
    PAUSED = "paused"
    EXITED = "exited"


@dataclass(frozen=True)
class Command:
    """A joint command: positions [rad], velocities [rad/s], and ``ok`` or why it is not a normal solve."""

    q: np.ndarray
    qdot: np.ndarray
    status: str = "ok"


class Tracker(Protocol):
    """Turns a reference into a joint command (e.g. ``ControllerTracker`` around the HQP controller)."""

    def reset(self, q: np.ndarray) -> None:
        """Forget all history; the robot is at ``q`` [rad], at rest."""

    def track(self, q: np.ndarray, t: float, ref: References) -> Command:
        """The command for this tick at time ``t`` [s]; ``q`` [rad] is the last commanded configuration (the
        integration state of a position-controlled robot). ``ref``: one reference per end effector (a tuple
        for several; a None in it: hold that end effector's joints at ``q`` with zero velocity)."""


class Sink(Protocol):
    """Where commands go: the MuJoCo simulator, or a user's robot / ROS node (see ``CallbackSink``)."""

    def apply(self, q_cmd: np.ndarray, qdot_cmd: np.ndarray, t: float) -> None:
        """Send a command for time ``t`` [s]: joint positions [rad] and velocities [rad/s]."""

    def read(self) -> tuple[np.ndarray, pin.SE3 | tuple[pin.SE3, ...]]:
        """The measured joint positions [rad] and end-effector pose (base frame; a tuple for several)."""

    def reset(self, q: np.ndarray) -> None:
        """Bring the robot to rest at ``q`` [rad] (a simulator puts it there, a real robot moves there)."""


@runtime_checkable
class WarmStartable(Protocol):
    """A tracker that can take a solve before the loop starts (compiling or loading its kernels)."""

    def warm_up(self, q: np.ndarray) -> bool: ...


@runtime_checkable
class Calibratable(Protocol):
    """A source that can align the operator's device with the end effector."""

    def calibrate(self, ee_pose: pin.SE3) -> str: ...


@runtime_checkable
class Clutchable(Protocol):
    """A source whose translation can be engaged and disengaged."""

    def clutch(self, engaged: bool) -> str: ...


class Session:
    """The session state machine (see the module docstring).

    Args:
        model: the robot model (joint names, limits).
        tracker: turns references into joint commands.
        sink: receives the commands and reports the measured robot.
        make_source: builds the reference source for a start configuration (rebuilt on stop/set_default, so
            sources defined relative to the start pose follow it).
        q_default: the start configuration [rad] (default: the model's neutral one).
        log: joint log writer; every tick and every command is logged.
        notify: where messages go (e.g. ``print``).
        exit_when_done: exit on its own once a finite source has been played to its end.
        transition: ramp time of a clutch or orientation engage/release [s] (0: a hard switch).
    """

    def __init__(
        self,
        model: RobotModel,
        tracker: Tracker,
        sink: Sink,
        make_source: Callable[[np.ndarray], ReferenceSource],
        q_default: np.ndarray | None = None,
        log: JointLogWriter | None = None,
        notify: Callable[[str], None] = lambda _: None,
        exit_when_done: bool = False,
        transition: float = DEFAULT_DURATION,
    ) -> None:
        self.model = model
        self.tracker = tracker
        self.sink = sink
        self.make_source = make_source
        self.log = log
        self.notify = notify
        self.exit_when_done = exit_when_done
        self.transition = float(transition)
        self._gates: list[PoseGate] = []
        self._blends: list[ReferenceBlend] = []
        self.state = SessionState.IDLE
        self.failures = 0
        self.stalled_ticks = 0
        self._lock = threading.RLock()
        self._t = 0.0
        self._t_last: float | None = None
        self._stalled = False
        self._handlers: dict[str, Callable[[list[str]], str]] = {
            "start": self._start,
            "pause": self._pause,
            "stop": self._stop,
            "set_default": self._set_default,
            "calibration": self._calibration,
            "clutch": self._clutch,
            "orientation": self._orientation,
            "exit": self._exit,
            "help": lambda _: HELP,
        }
        self._go_home(self._check_default(model.neutral() if q_default is None else q_default))

    @property
    def q_default(self) -> np.ndarray:
        """The start configuration [rad] (a copy)."""
        return self._q_default.copy()

    @property
    def source_time(self) -> float:
        """Time on the source's clock [s]."""
        return self._source_t

    def warm_up(self) -> float:
        """Before the loop starts: let the tracker take one solve at the start configuration (numba kernels
        compiled on a first run, loaded from their cache otherwise), so that the first tick runs at its normal
        speed. Returns the time taken [s] (0 for a tracker that cannot warm up); a failed solve is said."""
        if not isinstance(self.tracker, WarmStartable):
            return 0.0
        began = time.perf_counter()
        with self._lock:
            solved = self.tracker.warm_up(self._q_default.copy())
        if not solved:
            self._say("warm-up: the solver failed at the start configuration (see the log)")
        return time.perf_counter() - began

    # -- commands -------------------------------------------------------------------------------------------

    def command(self, line: str) -> str:
        """Run one command line (see ``HELP``); returns the message (also sent to ``notify`` and the log)."""
        words = line.split()
        if not words:
            return ""
        with self._lock:
            handler = self._handlers.get(words[0])
            if self.state is SessionState.EXITED:
                message = "the session has exited"
            elif handler is None:
                message = f"unknown command {words[0]!r}; type help"
            else:
                try:
                    message = handler(words[1:])
                except ValueError as exc:
                    message = f"{words[0]}: {exc}"
            self._event(f"{line.strip()} -> {message.splitlines()[0] if message else ''}")
        self.notify(message)
        return message

    def _start(self, _: list[str]) -> str:
        if self.state is SessionState.RUNNING:
            return "already running"
        resumed = self.state is SessionState.PAUSED
        self.tracker.reset(self._q_hold)
        self.state = SessionState.RUNNING
        return f"resumed at source time {self._source_t:.2f} s" if resumed else "started"

    def _pause(self, _: list[str]) -> str:
        if self.state is not SessionState.RUNNING:
            return f"not running ({self.state.value})"
        self.state = SessionState.PAUSED
        return f"paused at source time {self._source_t:.2f} s, holding the last configuration"

    def _stop(self, _: list[str]) -> str:
        self._go_home(self._q_default)
        return "stopped: back at the start configuration, controller and source reset"

    def _set_default(self, args: list[str]) -> str:
        values = " ".join(args).replace(",", " ").split()
        q = np.array([float(v) for v in values]) if values else self.sink.read()[0]
        self._q_default = self._check_default(q)
        if self.state is SessionState.IDLE:
            self._go_home(self._q_default)
            return f"start configuration set to {np.round(q, 4).tolist()}"
        return f"start configuration set to {np.round(q, 4).tolist()} (used from the next stop)"

    def _calibration(self, args: list[str]) -> str:
        if len(args) > 1 or (args and args[0] not in SIDES):
            raise ValueError("usage: calibration [left|right]")
        if not isinstance(self._source, Calibratable):
            return "this source needs no calibration"
        pose = self.sink.read()[1]
        if not args:
            return self._source.calibrate(pose)
        if isinstance(pose, pin.SE3):
            raise ValueError("one arm: calibration takes no side")
        return self._source.calibrate(pose, tuple(args))  # type: ignore[call-arg]  (a PairSource)

    def _clutch(self, args: list[str]) -> str:
        if args not in (["on"], ["off"]):
            raise ValueError("usage: clutch on|off")
        engaged = args[0] == "on"
        if isinstance(self._source, Clutchable):
            message = self._source.clutch(engaged)
        elif self._set_gates("translation", engaged):
            message = "clutch engaged: translation follows the source" if engaged else "clutch released"
        else:
            return f"clutch already {args[0]}"
        self._begin_blends()
        return message

    def _orientation(self, args: list[str]) -> str:
        if args not in (["on"], ["off"]):
            raise ValueError("usage: orientation on|off")
        if not self._set_gates("orientation", args[0] == "on"):
            return f"orientation already {args[0]}"
        self._begin_blends()
        return "orientation follows the source" if args[0] == "on" else "orientation holds"

    def _exit(self, _: list[str]) -> str:
        self.state = SessionState.EXITED
        return "exiting"

    def _set_gates(self, part: str, engaged: bool) -> bool:
        if not self._gates:
            self._gates.append(PoseGate())  # (before the first reference: one end effector, so far)
        return any([gate.set(part, engaged) for gate in self._gates])

    def _begin_blends(self) -> None:
        for blend, ref in zip(self._blends, self._last_ref or (), strict=False):
            blend.begin(ref, self.transition)

    # -- the loop -------------------------------------------------------------------------------------------

    def tick(self, t: float) -> bool:
        """One control tick at time ``t`` [s] (non-decreasing); returns False once the session has exited.

        Reads the sink, computes the command (the logged ``tick_us`` times this part: source + tracker) and
        applies it. The tracker integrates from the last commanded configuration, as a position-controlled
        robot's controller does; errors are logged against the pose read back from the sink.
        """
        with self._lock:
            if self.state is SessionState.EXITED:
                self._close()
                return False
            dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
            self._t_last = self._t = t
            q, ee = self.sink.read()
            began = time.perf_counter()
            running = self.state is SessionState.RUNNING
            command = self._running_command(dt, ee) if running else self._hold("held")
            tick_us = (time.perf_counter() - began) * 1e6
            self.sink.apply(command.q, command.qdot, t)
            self._q_hold = command.q
            if self.log is not None:
                ees = (ee,) if isinstance(ee, pin.SE3) else ee
                refs = self._last_ref or tuple(Reference(t, pose) for pose in ees)
                others = tuple((r.pose, r.twist, pose) for r, pose in zip(refs[1:], ees[1:], strict=True))
                row = LogRow(
                    t,
                    self.state.value,
                    command.status,
                    tick_us,
                    command.q,
                    command.qdot,
                    q,
                    refs[0].pose,
                    refs[0].twist,
                    ees[0],
                    others,
                )
                self.log.write(row)
            if self.exit_when_done and self._source_t >= self._source.duration:
                self.command("exit")
            return True

    def _running_command(self, dt: float, ee: pin.SE3 | tuple[pin.SE3, ...]) -> Command:
        if self._fresh:  # the first tick after a start from idle tracks the source at time 0
            self._fresh = False
        else:
            self._source_t += dt
        ref = self._source.at(self._source_t)
        if ref is None:
            self.stalled_ticks += 1
            if not self._stalled:
                self._stalled = True
                self._say(f"source stalled at source time {self._source_t:.2f} s: holding position")
            return self._hold("stalled")
        if self._stalled:
            self._stalled = False
            self._say(f"source resumed at source time {self._source_t:.2f} s")
        raw = (ref,) if isinstance(ref, Reference) else tuple(ref)
        self._say_held(raw)
        refs = self._filtered(raw)
        ees = (ee,) if isinstance(ee, pin.SE3) else ee
        self._last_ref = tuple(  # (a held end effector's: where it is, at rest)
            Reference(self._t, pose) if r is None else r for r, pose in zip(refs, ees, strict=True)
        )
        command = self.tracker.track(self._q_hold, self._t, refs[0] if len(refs) == 1 else refs)
        if not (np.all(np.isfinite(command.q)) and np.all(np.isfinite(command.qdot))):
            command = self._hold("rejected: non-finite command")
        if command.status != "ok":
            self.failures += 1
        return command

    def _filtered(self, refs: tuple[Reference | None, ...]) -> tuple[Reference | None, ...]:
        """Each end effector's reference through its gate and its blend (None: held, passed as it is)."""
        while len(self._gates) < len(refs):
            self._gates.append(PoseGate())
        while len(self._blends) < len(refs):
            self._blends.append(ReferenceBlend())
        return tuple(
            None if r is None else b.apply(g.apply(r))
            for r, g, b in zip(refs, self._gates, self._blends, strict=False)
        )

    def _say_held(self, refs: tuple[Reference | None, ...]) -> None:
        """Say when one arm's source stalls (that arm is held, the others go on) or resumes; a resumed arm
        blends in from where it was held."""
        held = tuple(r is None for r in refs)
        if len(held) == 1 or held == self._held:
            return
        for k, (now, before) in enumerate(zip(held, self._held or (False,) * len(held), strict=True)):
            if now == before:
                continue
            name = SIDES[k] if len(held) == len(SIDES) else f"end effector {k}"
            if now:
                self._say(f"{name} arm stalled at source time {self._source_t:.2f} s: holding that arm")
            else:
                if self._last_ref is not None:  # from the held pose at rest (on the source's clock)
                    self._blends[k].begin(Reference(refs[k].t, self._last_ref[k].pose), self.transition)
                self._say(f"{name} arm resumed at source time {self._source_t:.2f} s")
        self._held = held

    def _hold(self, status: str) -> Command:
        return Command(self._q_hold, np.zeros_like(self._q_hold), status)

    def _go_home(self, q: np.ndarray) -> None:
        self._q_default = q.copy()
        self._q_hold = q.copy()
        self.sink.reset(q)
        self.tracker.reset(q)
        self._source = self.make_source(q)
        self._gates, self._blends = [], []
        self._source_t = 0.0
        self._fresh = True
        self._last_ref: tuple[Reference, ...] | None = None
        self._held: tuple[bool, ...] | None = None
        self._stalled = False
        if self.state is not SessionState.EXITED:
            self.state = SessionState.IDLE

    def _check_default(self, q: np.ndarray) -> np.ndarray:
        q = self.model.check_q(q)
        if np.any(q < self.model.q_min) or np.any(q > self.model.q_max):
            raise ValueError(f"configuration outside the joint limits: {np.round(q, 4).tolist()}")
        return q.copy()

    def _say(self, message: str) -> None:
        self._event(message)
        self.notify(message)

    def _event(self, text: str) -> None:
        if self.log is not None and not self.log.closed:
            self.log.event(self._t, text)

    def _close(self) -> None:
        if self.log is not None:
            self.log.close()

    def close(self) -> None:
        """Exit (if not yet) and flush and close the log."""
        with self._lock:
            self.state = SessionState.EXITED
            self._close()
