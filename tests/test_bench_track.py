"""``taskctl bench track`` end to end: arguments, report on stdout and on disk, JSON keys, plots."""

from __future__ import annotations

import argparse
import json

import pytest

from benchmarks import track
from benchmarks.runner import solver_names
from taskctl.cli import main

BRIEF_KEYS = {
    "scenario",
    "solver",
    "pos_err_max_m",
    "pos_err_rms_m",
    "ori_err_max_rad",
    "ori_err_rms_rad",
    "pos_limit_violations",
    "vel_limit_violations",
    "failures",
    "tick_median_us",
    "tick_p99_us",
}


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    track.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_default_selection_is_every_scenario_and_solver_reach_first() -> None:
    jobs = track.jobs_from(_args())
    assert len(jobs) == len(track.scenarios.names()) * len(solver_names())
    assert jobs[0].scenario == "random-reach"
    assert {j.solver for j in jobs} == set(solver_names())
    assert not jobs[0].kinematic and jobs[0].options.reach_count is None


def test_selection_and_options_reach_the_jobs() -> None:
    args = _args(
        "--scenario", "retract", "--scenario", "retract", "--solver", "mink", "--kinematic", "--quick"
    )
    jobs = track.jobs_from(args)
    assert [(j.scenario, j.solver, j.kinematic) for j in jobs] == [("retract", "mink", True)]
    assert jobs[0].options.quick


def test_the_integration_rule_reaches_the_jobs_and_the_controller() -> None:
    from benchmarks.runner import Rig
    from robots import baxter

    assert {j.integration for j in track.jobs_from(_args())} == {"euler"}
    jobs = track.jobs_from(_args("--scenario", "retract", "--solver", "hqp", "--integration", "trapezoid"))
    assert [j.integration for j in jobs] == ["trapezoid"]
    rig = Rig("hqp", baxter.load().neutral(), kinematic=True, integration=jobs[0].integration)
    assert rig.controller.integration == "trapezoid"
    with pytest.raises(SystemExit):
        _args("--integration", "rk4")


def test_bad_arguments(capsys) -> None:
    assert main(["bench", "track", "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bench", "track", "--solver", "newton"])


def test_run_writes_report_json_and_plots(tmp_path, capsys) -> None:
    out, json_path = tmp_path / "bench", tmp_path / "r.json"
    argv = ["bench", "track", "--scenario", "retract", "--scenario", "random-reach", "--solver", "jtranspose"]
    argv += ["--solver", "mink", "--quick", "--reach-count", "3", "--out", str(out), "--json", str(json_path)]
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    assert "| retract | jtranspose |" in stdout and "| retract | mink |" in stdout
    assert (out / "report.md").read_text() == stdout
    records = json.loads(json_path.read_text())["results"]
    assert [(r["scenario"], r["solver"]) for r in records] == [
        ("retract", "jtranspose"),
        ("retract", "mink"),
        ("random-reach", "jtranspose"),
        ("random-reach", "mink"),
    ]
    for record in records:
        assert set(record) >= BRIEF_KEYS
    for record in records[2:]:
        assert 0.0 <= record["success_rate"] <= 1.0 and "converge_median_ms" in record
    assert json.loads((out / "results.json").read_text())["results"] == records
    assert (out / "retract.png").stat().st_size > 10_000 and (out / "random-reach.png").is_file()
