"""Joint log: round trip, events, truncated last line, SIGKILL mid-run leaves a parseable log, summary."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from taskctl.teleop.joint_log import JointLogWriter, LogRow, log_columns, read_joint_log

JOINTS = ("a", "b", "c")


def _row(k: int, state: str = "running") -> LogRow:
    q = np.array([0.1, -0.2, 0.3]) * k
    ref = pin.SE3(pin.exp3(np.array([0, 0, 0.01 * k])), np.array([1.0, 0.01 * k, 0.5]))
    ee = pin.SE3(np.eye(3), np.array([1.0, 0.0, 0.5]))
    return LogRow(
        0.01 * k,
        state,
        "ok" if k % 5 else "failed: qp, infeasible",
        12.5 + k,
        q,
        q / 10,
        q + 1e-3,
        ref,
        np.arange(6.0),
        ee,
    )


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    with JointLogWriter(path, JOINTS) as log:
        for k in range(1, 11):
            log.write(_row(k, "running" if k < 8 else "paused"))
            if k == 3:
                log.event(0.03, "pause")
    assert path.read_text().splitlines()[0].split(",") == log_columns(JOINTS)
    back = read_joint_log(path)
    assert back.joint_names == JOINTS and len(back) == 10
    np.testing.assert_allclose(back.q_cmd[4], [0.5, -1.0, 1.5])
    np.testing.assert_allclose(back.qdot_cmd[4], [0.05, -0.1, 0.15])
    np.testing.assert_allclose(back.ref_twist[2], np.arange(6.0))
    np.testing.assert_allclose(back.pos_err[3], [0, 0.04, 0], atol=1e-12)
    np.testing.assert_allclose(back.ori_err[3], [0, 0, 0.04], atol=1e-12)
    np.testing.assert_allclose(back.ref_quat[0], [np.cos(0.005), 0, 0, np.sin(0.005)], atol=1e-10)
    assert back.events == [(0.03, "pause")]
    assert back.status[4] == "failed: qp; infeasible"  # commas never split a field
    assert len(back.running()) == 7


def test_truncated_last_line_is_dropped_but_a_broken_middle_line_raises(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    with JointLogWriter(path, JOINTS) as log:
        for k in range(3):
            log.write(_row(k))
    text = path.read_text()
    path.write_text(text[:-40])
    assert len(read_joint_log(path)) == 2
    lines = text.splitlines()
    path.write_text("\n".join([lines[0], lines[1][:30], lines[2]]) + "\n")
    with pytest.raises(ValueError, match=":2:"):
        read_joint_log(path)


def test_wrong_joint_vector_is_rejected(tmp_path: Path) -> None:
    with JointLogWriter(tmp_path / "log.csv", JOINTS) as log:
        row = _row(1)
        with pytest.raises(ValueError, match="length 3"):
            log.write(LogRow(**{**row.__dict__, "q_cmd": np.zeros(2)}))


def test_summary_counts_failed_ticks_and_limits(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    with JointLogWriter(path, JOINTS) as log:
        for k in range(1, 21):
            log.write(_row(k))
    summary = read_joint_log(path).summary(np.full(3, -2.0), np.full(3, 2.0), np.full(3, 10.0))
    assert summary["failures"] == 4  # k = 5, 10, 15, 20
    assert summary["pos_limit_violations"] == 14  # |0.3 k| > 2 from k = 7
    assert summary["vel_limit_violations"] == 0
    assert summary["pos_err_max_m"] == pytest.approx(0.2)


WRITER = """
import sys, numpy as np, pinocchio as pin
from taskctl.teleop.joint_log import JointLogWriter, LogRow
log = JointLogWriter(sys.argv[1], ("a", "b", "c"))
k = 0
while True:
    k += 1
    q = np.full(3, 1e-3 * k)
    pose = pin.SE3.Identity()
    log.write(LogRow(0.01 * k, "running", "ok", 10.0, q, q, q, pose, np.zeros(6), pose))
"""


def test_sigkill_mid_run_leaves_a_parseable_log(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)])
    deadline = time.monotonic() + 30
    while (not path.exists() or path.stat().st_size < 200_000) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    log = read_joint_log(path)
    assert len(log) > 100
    np.testing.assert_allclose(log.q_cmd[:, 0], 1e-3 * np.arange(1, len(log) + 1))
