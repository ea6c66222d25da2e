"""``taskctl teleop``: the real prompt driven through stdin (a pipe and, when available, tmux), bad sources,
and SIGKILL mid-run leaving a parseable log."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from taskctl.teleop.joint_log import read_joint_log

TELEOP = [sys.executable, "-m", "taskctl.cli", "teleop", "--kinematic"]


def _wait_for(predicate, timeout: float = 60.0) -> None:  # noqa: ANN001
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met in time")
        time.sleep(0.05)


def _started(log: Path) -> bool:
    return log.is_file() and "start -> started" in log.read_text()


def _lines(log: Path) -> int:
    return log.read_text().count("\n") if log.is_file() else 0


def _running_teleop(log: Path, stdout: int) -> subprocess.Popen:
    """A teleop process on the half-circle, started, past its 1 s rest (the arm is moving) and with at least
    150 ticks logged (a loaded machine runs fewer ticks than the wall time says)."""
    proc = subprocess.Popen(
        [*TELEOP, "--source", "halfcircle", "--log", str(log)],
        stdin=subprocess.PIPE,
        stdout=stdout,
        text=True,
    )
    assert proc.stdin is not None
    proc.stdin.write("start\n")
    proc.stdin.flush()
    _wait_for(lambda: _started(log))
    time.sleep(1.5)
    _wait_for(lambda: _lines(log) > 150)
    return proc


def test_commands_from_stdin_drive_the_session(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    proc = _running_teleop(log, subprocess.PIPE)
    assert proc.stdin is not None
    for command in ("pause", "set_default", "stop", "start"):
        proc.stdin.write(command + "\n")
        proc.stdin.flush()
        _wait_for(lambda c=command: log.read_text().count(f"{c} -> ") >= (2 if c == "start" else 1))
        ticks = _lines(log)
        _wait_for(lambda n=ticks: _lines(log) > n + 20)  # the session ran on after the command
    out, _ = proc.communicate("exit\n", timeout=60)
    assert proc.returncode == 0
    assert "paused at source time" in out and "used from the next stop" in out and "ticks in" in out
    result = read_joint_log(log)
    commands = [text.split(" -> ")[0] for _, text in result.events]
    assert commands == ["start", "pause", "set_default", "stop", "start", "exit"]
    assert {"idle", "running", "paused"} <= set(result.state)
    assert result.q_cmd[:, 0].max() > 0.05  # s0 turned during the sweep
    stop_t = next(t for t, text in result.events if text.startswith("stop"))
    after_stop = result.state[result.t > stop_t + 0.05]
    assert after_stop[0] == "idle"


def test_end_of_input_exits_in_order(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    done = subprocess.run(
        [*TELEOP, "--source", "halfcircle", "--log", str(log)],
        input="start\n",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0
    assert "warming up" in done.stdout and "ready in" in done.stdout  # said before the loop's output
    assert done.stdout.index("ready in") < done.stdout.index("ticks in")
    assert [text for _, text in read_joint_log(log).events][-1] == "exit -> exiting"


@pytest.mark.parametrize(
    ("spec", "content", "message"),
    [
        ("trajectory:{}/missing.csv", None, "trajectory file not found"),
        ("trajectory:{}/ref.csv", "t,x,y\n0,0,0\n", "header must be t,x,y,z,qw,qx,qy,qz"),
        ("replay:{}/trip.bag", "garbage" * 20, "trip.bag: File magic is invalid"),
        ("replay:{}/imu.csv", "t,gx\n0,0\n", "missing column"),
        ("spiral", None, "unknown source 'spiral'"),
    ],
)
def test_a_bad_source_fails_with_one_message(
    tmp_path: Path, spec: str, content: str | None, message: str
) -> None:
    spec = spec.format(tmp_path)
    if content is not None:
        Path(spec.split(":", 1)[1]).write_text(content)
    done = subprocess.run(
        [*TELEOP, "--source", spec], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
    )
    assert done.returncode == 2
    err = done.stderr.strip()
    assert err.startswith("taskctl teleop: error:") and message in err and len(err.splitlines()) == 1


def test_sigkill_mid_run_leaves_a_parseable_log(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    proc = _running_teleop(log, subprocess.DEVNULL)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    result = read_joint_log(log)
    assert len(result) > 50 and "running" in set(result.state)


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")
def test_the_prompt_in_a_terminal(tmp_path: Path) -> None:
    log = tmp_path / "log.csv"
    name = f"taskctl-test-{os.getpid()}"
    command = " ".join([*TELEOP, "--source", "halfcircle", "--log", str(log)])
    subprocess.run(["tmux", "new-session", "-d", "-s", name, "-x", "150", "-y", "50", command], check=True)
    try:
        _wait_for(lambda: log.is_file())

        def send(keys: str) -> None:
            subprocess.run(["tmux", "send-keys", "-t", name, keys, "Enter"], check=True)

        def screen() -> str:
            return subprocess.run(
                ["tmux", "capture-pane", "-p", "-t", name], capture_output=True, text=True
            ).stdout

        send("help")
        _wait_for(lambda: screen().count("clutch on|off") >= 2)
        send("start")
        _wait_for(lambda: "started" in screen())
        send("exit")
        _wait_for(lambda: "ticks in" in screen() or name not in _sessions(), timeout=30)
    finally:
        subprocess.run(["tmux", "kill-session", "-t", name], capture_output=True)
    assert [text.split(" -> ")[0] for _, text in read_joint_log(log).events] == ["help", "start", "exit"]


def _sessions() -> str:
    return subprocess.run(["tmux", "list-sessions"], capture_output=True, text=True).stdout
