"""Two phones, one per arm (``taskctl teleop --arms both --source phone --source phone``): the operator
slots of one server over real TLS on 127.0.0.1, one arm held alone by the session and the tracker, per-arm
calibration, each arm's recording replayed to that arm, the command-line wiring."""

from __future__ import annotations

import argparse
import asyncio
import time
from collections.abc import Iterator
from pathlib import Path

import aiohttp
import numpy as np
import pinocchio as pin
import pytest
from phone_cases import next_status, start_server

from estimators import ImuSample, simulate_imu
from robots import baxter
from taskctl.teleop import prompt
from taskctl.teleop.bimanual import PairSource, right_arm_source
from taskctl.teleop.hold import LIVE_SAMPLE_PERIOD
from taskctl.teleop.phone.certs import ensure_certificate
from taskctl.teleop.phone.link import ImuRecorder, LivePhone, PhoneLink
from taskctl.teleop.phone.server import PhoneServer
from taskctl.teleop.phone.teleop import PhoneTeleop, imu_csv_path
from taskctl.teleop.session import Session
from taskctl.teleop.sinks import CallbackSink
from taskctl.teleop.tracker import ControllerTracker
from tasks.bimanual import GRIPPERS, bimanual_stack

TOKEN = "t0k3n-" + "b" * 20
ROW = [1.0, 0.0, 0.0, 9.81, 0.0, 0.0, 0.0, 0]


@pytest.fixture(scope="module")
def certificate(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return ensure_certificate(tmp_path_factory.mktemp("cert"), addresses=["127.0.0.1"])


@pytest.fixture(scope="module")
def both() -> object:
    return baxter.load("both")


@pytest.fixture
def served(certificate: tuple[Path, Path]) -> Iterator[tuple[PhoneServer, dict[str, PhoneLink], list[str]]]:
    links, commands = {"left": PhoneLink(), "right": PhoneLink()}, []
    server = start_server(links, TOKEN, certificate, commands)
    yield server, links, commands
    server.stop()


def _url(server: PhoneServer, path: str, arm: str | None) -> str:
    return f"https://127.0.0.1:{server.port}{path}?token={TOKEN}" + ("" if arm is None else f"&arm={arm}")


def test_one_writer_per_arm_rows_reach_their_own_arm_only(served: tuple) -> None:
    server, links, commands = served

    async def go() -> dict[str, dict]:
        async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as http:
            for arm in (None, "", "both", "LEFT"):  # an arm must be named, and be one of the session's
                async with http.get(_url(server, "/", arm)) as response:
                    assert response.status == 400 and "&arm=left or &arm=right" in await response.text()
                with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                    await http.ws_connect(_url(server, "/ws", arm))
                assert info.value.status == 400
            async with http.get(_url(server, "/", "right")) as response:
                assert response.status == 200 and 'id="hold"' in await response.text()
            left = await http.ws_connect(_url(server, "/ws", "left"))
            right = await http.ws_connect(_url(server, "/ws", "right"))
            second = await http.ws_connect(_url(server, "/ws", "left"))  # the left arm is taken: read-only
            await second.send_json({"type": "imu", "s": [ROW]})
            await second.send_json({"type": "cmd", "cmd": "stop"})
            viewer = await next_status(second, lambda s: sum(s["drops"].values()) >= 2)
            await left.send_json({"type": "imu", "s": [ROW, [2.0, *ROW[1:]]]})
            await right.send_json({"type": "imu", "s": [[7.0, *ROW[1:]]]})
            await right.send_json({"type": "cmd", "cmd": "calibrate"})
            await left.send_json({"type": "cmd", "cmd": "start"})
            statuses = {
                "left": await next_status(left, lambda s: s["received"] == 2),
                "right": await next_status(right, lambda s: s["received"] == 1 and len(commands) == 2),
                "viewer": viewer,
            }
            await left.close()  # the left phone goes: only the left arm loses its operator
            await next_status(right, lambda s: not links["left"].connected)
            statuses["right_after"] = await next_status(right)
            third = await http.ws_connect(_url(server, "/ws", "left"))  # free again: a new left operator
            statuses["third"] = await next_status(third)
            for ws in (right, second, third):
                await ws.close()
        return statuses

    statuses = asyncio.run(go())
    assert statuses["viewer"]["role"].startswith("viewer") and statuses["viewer"]["arm"] == "left"
    assert statuses["viewer"]["drops"] == {"not_operator": 2}
    for arm in ("left", "right"):
        assert statuses[arm]["role"] == "operator" and statuses[arm]["arm"] == arm
    assert statuses["right_after"]["role"] == "operator" and statuses["third"]["role"] == "operator"
    assert links["left"].received == 2 and links["right"].received == 1  # each arm's rows, none crossed
    assert [sample.t for sample, _ in links["right"].drain()] != []
    assert links["left"].drops == {"not_operator": 2} and not links["right"].drops
    assert sorted(commands) == ["calibration right", "start"]  # that arm's calibration; the session's start
    assert server.bad_arm == 8 and server.forbidden == 0


def _turning(duration: float, rate: float = 0.5) -> list[ImuSample]:
    sim = simulate_imu(duration, rate=1 / LIVE_SAMPLE_PERIOD, body_rate=lambda t: np.array([0.0, 0.0, rate]))
    return list(sim.recording.samples())


def test_a_stalled_phone_holds_its_arm_alone_and_the_other_keeps_moving(both, tmp_path: Path) -> None:  # noqa: ANN001
    links = {arm: PhoneLink() for arm in ("left", "right")}
    q0 = baxter.neutral("both")

    def sources(q: np.ndarray) -> PairSource:
        both.update(q)
        return PairSource(
            *(LivePhone(links[arm], both.frame_pose(f"{arm}_gripper"), deadman=0.25) for arm in links),
            independent=True,
        )

    commands: list[np.ndarray] = []
    sink = CallbackSink(both, lambda q, qdot, t: commands.append(q.copy()), GRIPPERS)
    tracked = baxter.load("both")
    tracker = ControllerTracker(tracked, "hqp", 0.01, GRIPPERS, bimanual_stack(tracked))
    messages: list[str] = []
    session = Session(both, tracker, sink, sources, q0, notify=messages.append)
    for link in links.values():
        link.set_connected(True)
    session.command("start")
    samples = _turning(3.0)
    left, right = slice(0, 7), slice(7, 14)
    for k, sample in enumerate(samples[:120]):  # both held: both turn
        for link in links.values():
            link.push(sample, True, time.monotonic())
        session.tick(100.0 + k / 60)
    moving = np.array(commands[-30:])
    assert np.ptp(moving[:, left], axis=0).max() > 1e-3 and np.ptp(moving[:, right], axis=0).max() > 1e-3
    links["right"].last_arrival = time.monotonic() - 1.0  # the right phone stops sending
    stalled_at = len(commands)
    for k, sample in enumerate(samples[120:150], start=120):
        links["left"].push(sample, True, time.monotonic())
        session.tick(100.0 + k / 60)
    held = np.array(commands[stalled_at:])
    assert np.ptp(held[:, right], axis=0).max() == 0.0  # the right arm held exactly …
    assert np.ptp(held[:, left], axis=0).max() > 1e-3  # … the left one goes on
    assert links["right"].stalled and not links["left"].stalled
    assert any("right arm stalled" in m for m in messages) and not any(
        "left arm stalled" in m for m in messages
    )
    assert session.stalled_ticks == 0  # (the session never held as a whole)
    resumed_at = len(commands)
    for k, sample in enumerate(samples[150:210], start=150):  # the right phone is back, pressed again
        links["right"].push(sample, k >= 155, time.monotonic())
        links["left"].push(sample, True, time.monotonic())
        session.tick(100.0 + k / 60)
    resumed = np.array(commands[resumed_at:])
    assert "right arm resumed" in " | ".join(messages) and not links["right"].stalled
    assert np.ptp(resumed[:, right], axis=0).max() > 1e-3  # it moves again (blended in from where it was)
    steps = np.abs(np.diff(resumed[:, right], axis=0)).max(axis=1)
    assert steps.max() < 3 * steps[-10:].max()  # no jump at the resume (the steady turn's steps: ≈ 0.008)
    links["left"].set_connected(False)  # now the left phone goes: it is held, the right one goes on …
    links["right"].set_connected(False)  # … and with both gone the whole session holds
    for k in range(210, 220):
        session.tick(100.0 + k / 60)
    assert session.stalled_ticks > 0 and np.ptp(np.array(commands[-5:]), axis=0).max() == 0.0


def test_calibration_of_one_arm(both) -> None:  # noqa: ANN001
    calibrated: list[tuple[str, pin.SE3]] = []

    class Device:
        duration = 1.0

        def __init__(self, side: str) -> None:
            self.side = side

        def at(self, t: float) -> None:
            return None

        def calibrate(self, pose: pin.SE3) -> str:
            calibrated.append((self.side, pose))
            return "calibrated"

    sink = CallbackSink(both, lambda *_: None, GRIPPERS)
    tracker = ControllerTracker(both, "hqp", 0.01, GRIPPERS, bimanual_stack(both))
    pair = lambda q: PairSource(Device("left"), Device("right"), independent=True)  # noqa: E731
    session = Session(both, tracker, sink, pair, baxter.neutral("both"))
    assert session.command("calibration right") == "right: calibrated"
    both.update(baxter.neutral("both"))
    assert calibrated[0][0] == "right" and calibrated[0][1].isApprox(both.frame_pose("right_gripper"))
    assert session.command("calibration") == "left: calibrated; right: calibrated"
    assert session.command("calibration up") == "calibration: usage: calibration [left|right]"
    assert len(calibrated) == 3


def test_each_arms_recording_replays_to_that_arms_references(both, tmp_path: Path) -> None:  # noqa: ANN001
    """The right phone's ``log.right.imu.csv`` given as the right arm's ``replay:`` gives the references the
    live right arm had (re-anchored from the left gripper's start to the right one's, as every replay)."""
    q0 = baxter.neutral("both")
    both.update(q0)
    path = imu_csv_path(tmp_path / "log.csv", "right")
    assert path.name == "log.right.imu.csv"
    link = PhoneLink(ImuRecorder(path))
    link.set_connected(True)
    source = LivePhone(link, both.frame_pose("right_gripper"))
    samples = _turning(3.0)
    pattern = [False] * 30 + [True] * 80 + [False] * 30 + [True] * 40
    live = []
    for sample, hold in zip(samples, pattern, strict=False):
        link.push(sample, hold, time.monotonic())
        live.append(source.at(0.0))
    link.recorder.close()
    replay = right_arm_source(f"replay:{path}", both, q0)
    t0 = samples[0].t
    for sample, ref in zip(samples, live, strict=False):
        replayed = replay.at(sample.t - t0)
        np.testing.assert_allclose(replayed.pose.homogeneous, ref.pose.homogeneous, atol=1e-9)
    assert not np.allclose(live[-1].pose.rotation, live[0].pose.rotation)  # (it did turn)


def _args(tmp_path: Path, *sources: str, mirror: bool = False) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    prompt.add_arguments(parser)
    argv = ["--arms", "both", "--log", str(tmp_path / "log.csv")]
    for spec in sources:
        argv += ["--source", spec]
    return parser.parse_args(argv + (["--mirror"] if mirror else []))


def test_command_line_two_phones_and_a_phone_with_a_recording(
    both,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,  # noqa: ANN001
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    q0 = baxter.neutral("both")
    live = prompt._live_source(_args(tmp_path, "phone", "phone"), both)
    assert isinstance(live, PhoneTeleop) and set(live.arms) == {"left", "right"}
    assert live.url_for("right").endswith("&arm=right") and live.url_for("left").split("?")[0].endswith(
        ":8443/"
    )
    assert live.arms["right"].link.recorder.path == tmp_path / "log.right.imu.csv"
    pair = prompt._source_maker(_args(tmp_path, "phone", "phone"), both, live)(q0)
    assert isinstance(pair, PairSource) and pair.independent
    both.update(q0)
    for member, frame, arm in zip(pair.members, GRIPPERS, ("left", "right"), strict=True):
        assert member.link is live.arms[arm].link and member.imu.held_pose.isApprox(both.frame_pose(frame))
    args = _args(tmp_path, "halfcircle", "phone")  # a recorded left arm, the right one from a phone
    live = prompt._live_source(args, both)
    assert set(live.arms) == {"right"}
    pair = prompt._source_maker(args, both, live)(q0)
    assert isinstance(pair.members[1], LivePhone) and pair.at(0.0)[1] is None  # (no sample yet: held)
    mirrored = prompt._live_source(_args(tmp_path, "phone", mirror=True), both)
    assert set(mirrored.arms) == {""}  # one phone drives both arms: one slot, the single-arm URL
    with pytest.raises(ValueError, match="Sensor Logger has no hold button"):
        prompt._live_source(_args(tmp_path, "phone", "sensorlogger"), both)


@pytest.mark.parametrize("solver", ["hqp", "icat"])
def test_the_solver_plans_with_a_held_arm_standing_still(solver: str) -> None:
    """A held arm is a hard bound of the solve (collision avoidance then works around it), not only zeroed
    after it; the other arm's command is not scaled down for it."""
    from taskctl.reference import Reference
    from taskctl.teleop.tracker import HOLD_RATE

    model = baxter.load("both")
    tracker = ControllerTracker(model, solver, 0.01, GRIPPERS, bimanual_stack(model))
    steps = []
    step = tracker.controller.step
    tracker.controller.step = lambda q, t: steps.append(step(q, t)) or steps[-1]
    q = baxter.neutral("both")
    model.update(q)
    left, right = (model.frame_pose(frame) for frame in GRIPPERS)
    moved = pin.SE3(left.rotation, left.translation + [0.0, 0.0, 0.05])
    bent = pin.SE3(right.rotation, right.translation + [0.05, 0.0, 0.0])
    command = tracker.track(q, 0.0, (Reference(0.0, moved), None))
    solved = steps[-1].solution.qdot
    assert np.abs(solved[7:]).max() <= HOLD_RATE * (1 + 1e-6) and steps[-1].scale == pytest.approx(1.0)
    assert np.abs(solved[:7]).max() > 0.05 and np.array_equal(command.qdot[:7], steps[-1].qdot[:7])
    assert np.all(command.qdot[7:] == 0.0) and np.array_equal(command.q[7:], q[7:])
    free = tracker.track(q, 0.01, (Reference(0.01, moved), Reference(0.01, bent)))  # released again
    assert np.abs(free.qdot[7:]).max() > 0.05
