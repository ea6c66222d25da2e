"""The session state machine, driven through ``Session.command`` (what the prompt calls) and ``tick``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import baxter
from taskctl.model import RobotModel
from taskctl.reference import Reference
from taskctl.teleop.joint_log import JointLogWriter, read_joint_log
from taskctl.teleop.loop import RateLoop
from taskctl.teleop.session import HELP, Command, Session, SessionState
from taskctl.teleop.sinks import CallbackSink
from taskctl.teleop.sources import HalfCircle

DT = 0.01


class RampTracker:
    """Turns joint s0 at 0.3 rad/s whatever the reference; remembers what it was given."""

    def __init__(self) -> None:
        self.resets: list[np.ndarray] = []
        self.refs: list[Reference] = []

    def reset(self, q: np.ndarray) -> None:
        self.resets.append(q.copy())

    def track(self, q: np.ndarray, t: float, ref: Reference) -> Command:
        self.refs.append(ref)
        qdot = np.zeros_like(q)
        qdot[0] = 0.3
        return Command(q + qdot * DT, qdot)


class StallingSource:
    """Holds the start pose, but has nothing for 0.095 s ≤ t < 0.195 s of its clock; can be calibrated."""

    duration = 1.0

    def __init__(self, pose: pin.SE3) -> None:
        self.pose = pose
        self.calibrations: list[pin.SE3] = []

    def at(self, t: float) -> Reference | None:
        return None if 0.095 <= t < 0.195 else Reference(t, self.pose)

    def calibrate(self, ee_pose: pin.SE3) -> str:
        self.calibrations.append(ee_pose)
        return "calibrated"


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return baxter.load()


def _session(model: RobotModel, tmp_path: Path, source: str = "halfcircle", **kwargs):  # noqa: ANN202
    published: list[np.ndarray] = []
    sink = CallbackSink(model, lambda q, qdot, t: published.append(q))
    tracker = RampTracker()

    def make(q0: np.ndarray):  # noqa: ANN202
        if source == "halfcircle":
            return HalfCircle.from_model(model, q0)
        model.update(q0)
        return StallingSource(model.frame_pose("left_gripper"))

    messages: list[str] = []
    log = JointLogWriter(tmp_path / "log.csv", model.joint_names)
    session = Session(model, tracker, sink, make, log=log, notify=messages.append, **kwargs)
    session.clock = 0.0
    return session, tracker, sink, messages


def _ticks(session: Session, n: int) -> None:
    for _ in range(n):
        session.tick(session.clock)
        session.clock += DT


def test_start_pause_start_holds_then_resumes_the_source_clock(model: RobotModel, tmp_path: Path) -> None:
    session, tracker, sink, _ = _session(model, tmp_path)
    _ticks(session, 3)
    np.testing.assert_array_equal(sink.read()[0], np.zeros(7))  # idle: nothing moves
    assert session.command("start") == "started"
    _ticks(session, 11)
    assert session.source_time == pytest.approx(0.1)
    assert "paused" in session.command("pause")
    held = sink.read()[0]
    assert held[0] == pytest.approx(0.3 * 0.11)
    _ticks(session, 20)
    np.testing.assert_array_equal(sink.read()[0], held)
    assert session.source_time == pytest.approx(0.1)
    assert session.command("start").startswith("resumed at source time 0.10")
    _ticks(session, 5)
    assert session.source_time == pytest.approx(0.15)
    assert sink.read()[0][0] == pytest.approx(held[0] + 0.3 * 0.05)
    assert [r.t for r in tracker.refs][-1] == pytest.approx(0.15)


def test_stop_after_pause_goes_home_and_resets_everything(model: RobotModel, tmp_path: Path) -> None:
    session, tracker, sink, _ = _session(model, tmp_path)
    session.command("start")
    _ticks(session, 10)
    session.command("pause")
    _ticks(session, 3)
    n_resets = len(tracker.resets)
    assert session.command("stop").startswith("stopped")
    assert session.state is SessionState.IDLE and session.source_time == 0.0
    np.testing.assert_array_equal(sink.read()[0], np.zeros(7))
    assert len(tracker.resets) == n_resets + 1
    session.command("start")
    _ticks(session, 1)
    assert tracker.refs[-1].t == 0.0  # the source clock restarted


def test_set_default_then_start_uses_it_for_sink_tracker_and_source(
    model: RobotModel, tmp_path: Path
) -> None:
    session, tracker, sink, _ = _session(model, tmp_path)
    q = baxter.neutral()
    message = session.command("set_default " + ",".join(str(v) for v in q))
    assert message.startswith("start configuration set to")
    np.testing.assert_allclose(sink.read()[0], q)
    np.testing.assert_allclose(tracker.resets[-1], q)
    session.command("start")
    _ticks(session, 1)
    model.update(q)
    np.testing.assert_allclose(tracker.refs[0].pose.translation, model.frame_pose("left_gripper").translation)
    # while running, set_default takes the current configuration and applies from the next stop
    _ticks(session, 9)
    current = sink.read()[0]
    assert "next stop" in session.command("set_default")
    session.command("stop")
    np.testing.assert_allclose(sink.read()[0], current)
    np.testing.assert_allclose(session.q_default, current)


def test_set_default_rejects_bad_configurations(model: RobotModel, tmp_path: Path) -> None:
    session, _, _, _ = _session(model, tmp_path)
    assert "outside the joint limits" in session.command("set_default 5 0 0 0 0 0 0")
    assert "shape" in session.command("set_default 0 0")
    assert "could not convert" in session.command("set_default a b c d e f g")
    np.testing.assert_array_equal(session.q_default, np.zeros(7))


def test_calibration_while_running_keeps_running(model: RobotModel, tmp_path: Path) -> None:
    session, _, sink, _ = _session(model, tmp_path, source="stalling")
    assert session.command("calibration") == "calibrated"
    session.command("start")
    _ticks(session, 5)
    assert session.command("calibration") == "calibrated"
    _ticks(session, 3)
    assert session.state is SessionState.RUNNING
    assert sink.read()[0][0] == pytest.approx(0.3 * 0.08)


def test_halfcircle_needs_no_calibration_and_has_no_clutch(model: RobotModel, tmp_path: Path) -> None:
    session, _, _, _ = _session(model, tmp_path)
    assert session.command("calibration") == "this source needs no calibration"
    assert session.command("clutch on") == "clutch already on"
    assert session.command("clutch") == "clutch: usage: clutch on|off"
    assert session.command("dance").startswith("unknown command 'dance'")
    assert session.command("help") == HELP


def test_a_stalled_source_holds_position_and_says_so(model: RobotModel, tmp_path: Path) -> None:
    session, _, sink, messages = _session(model, tmp_path, source="stalling")
    session.command("start")
    _ticks(session, 10)
    held = sink.read()[0]
    assert held[0] == pytest.approx(0.3 * 0.1)
    _ticks(session, 10)  # source clock 0.10 … 0.19: stalled
    np.testing.assert_array_equal(sink.read()[0], held)
    assert session.stalled_ticks == 10
    _ticks(session, 5)
    assert sink.read()[0][0] > held[0]
    stall_messages = [m for m in messages if "stalled" in m]
    assert len(stall_messages) == 1 and "holding position" in stall_messages[0]
    assert any("resumed" in m for m in messages)
    session.close()
    log = read_joint_log(tmp_path / "log.csv")
    assert np.count_nonzero(log.status == "stalled") == 10


def test_exit_mid_run_stops_the_loop_and_flushes_the_log(model: RobotModel, tmp_path: Path) -> None:
    session, _, _, _ = _session(model, tmp_path)
    session.command("start")
    ticks = {"n": 0}

    def tick(t: float) -> bool:
        ticks["n"] += 1
        if ticks["n"] == 50:
            session.command("exit")
        return session.tick(t)

    stats = RateLoop(100.0, realtime=False).run(tick)
    assert stats.ticks == 50 and session.state is SessionState.EXITED
    assert session.command("start") == "the session has exited"
    log = read_joint_log(tmp_path / "log.csv")
    assert len(log) == 49
    assert [text for _, text in log.events][-1] == "exit -> exiting"


def test_exit_when_done_ends_after_the_source(model: RobotModel, tmp_path: Path) -> None:
    session, _, _, _ = _session(model, tmp_path, exit_when_done=True)
    session.command("start")
    stats = RateLoop(100.0, realtime=False).run(session.tick)
    assert stats.ticks == pytest.approx(601, abs=2)  # 6 s of half-circle at 100 Hz, then the exit tick


class NanTracker(RampTracker):
    def track(self, q: np.ndarray, t: float, ref: Reference) -> Command:
        return Command(np.full_like(q, np.nan), np.zeros_like(q))


def test_a_non_finite_command_is_rejected_and_counted(model: RobotModel, tmp_path: Path) -> None:
    session, _, sink, _ = _session(model, tmp_path)
    session.tracker = NanTracker()
    session.command("start")
    _ticks(session, 5)
    np.testing.assert_array_equal(sink.read()[0], np.zeros(7))
    assert session.failures == 5


# the state after each command, from each state (None: unchanged)
TRANSITIONS = {
    "start": {"idle": "running", "paused": "running", "running": "running"},
    "pause": {"idle": "idle", "paused": "paused", "running": "paused"},
    "stop": {"idle": "idle", "paused": "idle", "running": "idle"},
}


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.sampled_from(["start", "pause", "stop", "set_default", "calibration", "help", "tick"]), max_size=25
    )
)
def test_any_command_sequence_follows_the_state_machine(
    model: RobotModel, tmp_path_factory: pytest.TempPathFactory, sequence: list[str]
) -> None:
    session, _, sink, _ = _session(model, tmp_path_factory.mktemp("seq"))
    expected = "idle"
    for word in sequence:
        before = sink.read()[0]
        if word == "tick":
            _ticks(session, 3)
            moved = not np.array_equal(sink.read()[0], before)
            assert moved == (expected == "running")  # only a running session moves the robot
        else:
            session.command(word)
            expected = TRANSITIONS.get(word, {}).get(expected, expected)
            if word == "stop":
                np.testing.assert_array_equal(sink.read()[0], session.q_default)
        assert session.state.value == expected
        q = sink.read()[0]
        assert np.all(np.isfinite(q)) and np.all(q >= model.q_min) and np.all(q <= model.q_max)


def test_set_default_and_stop_move_the_physics_simulator_too(model: RobotModel, tmp_path: Path) -> None:
    from taskctl.teleop.sinks import MujocoSim

    sim = MujocoSim(model, baxter.mujoco_model())
    session = Session(model, RampTracker(), sim, lambda q0: HalfCircle.from_model(model, q0))
    q = baxter.neutral()
    session.command("set_default " + " ".join(map(str, q)))
    np.testing.assert_allclose(sim.read()[0], q)
    session.command("start")
    for k in range(20):
        session.tick(k * DT)
    assert sim.read()[0][0] > q[0] + 0.03  # the physics followed the ramp
    session.command("stop")
    np.testing.assert_allclose(sim.read()[0], q)
    np.testing.assert_array_equal(sim.data.qvel, np.zeros(sim.mj_model.nv))
    for k in range(20, 40):
        session.tick(k * DT)  # idle: the servos hold the start configuration
    np.testing.assert_allclose(sim.read()[0], q, atol=1e-4)


def test_warm_up_takes_one_solve_of_a_controller_tracker_and_forgets_it(model, tmp_path: Path) -> None:
    from taskctl.teleop.tracker import ControllerTracker

    session, _, sink, messages = _session(model, tmp_path)
    assert session.warm_up() == 0.0  # (RampTracker cannot warm up)
    tracker = ControllerTracker(model)
    session.tracker = tracker
    assert session.warm_up() > 0.0 and not messages
    controller = tracker.controller
    assert controller.steps == 0 and controller.failures == 0 and controller._t_prev is None
    np.testing.assert_array_equal(controller._qdot_prev, np.zeros(model.nq))
    session.command("start")
    session.tick(0.0)
    assert controller.steps == 1 and controller.failures == 0
    session.close()
