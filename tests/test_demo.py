"""``taskctl demo``: the half-circle on the MuJoCo Baxter, kinematic and physics, with its outputs (the MP4
writer is tested in test_sim.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from taskctl.cli import main
from taskctl.metrics import SELF_DISTANCE_KEYS, SUMMARY_KEYS
from taskctl.teleop.joint_log import read_joint_log
from taskctl.teleop.logplot import FIGURES


def _demo(out: Path, *extra: str) -> dict:
    assert main(["demo", "--out", str(out), *extra]) == 0
    return json.loads((out / "summary.json").read_text())


def test_kinematic_demo_tracks_the_half_circle(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    summary = _demo(tmp_path, "--kinematic")
    assert tuple(summary) == SUMMARY_KEYS + SELF_DISTANCE_KEYS
    assert summary["pos_err_steady_max_m"] < 1e-4
    assert summary["ori_err_steady_max_rad"] < 1e-4
    assert summary["pos_limit_violations"] == 0 and summary["vel_limit_violations"] == 0
    assert summary["failures"] == 0 and summary["tick_median_us"] > 0
    log = read_joint_log(tmp_path / "log.csv")
    assert log.t[-1] == pytest.approx(6.0, abs=0.02)
    assert log.q_sim[-1, 0] == pytest.approx(1.2, abs=1e-3)  # only s0 turns, by the 1.2 rad of the sweep
    assert all((tmp_path / name).is_file() for name in FIGURES)
    out = capsys.readouterr().out
    assert "position error" in out and "tick time" in out


def test_physics_demo_meets_the_2_mm_goal(tmp_path: Path) -> None:
    summary = _demo(tmp_path)
    assert summary["pos_err_steady_max_m"] < 2e-3
    assert summary["ori_err_steady_max_rad"] < 2e-3
    assert (
        summary["pos_err_max_m"] > summary["pos_err_steady_max_m"]
    )  # the onset transient is real and excluded
    assert summary["pos_limit_violations"] == 0 and summary["vel_limit_violations"] == 0
    assert summary["penetrations"] == 0 and summary["min_distance_m"] > 0.01  # (the shoulder over the torso)


def test_unknown_solver_fails_clearly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--out", str(tmp_path), "--kinematic", "--solver", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
