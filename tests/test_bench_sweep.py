"""``taskctl bench sweep``: parameter parsing, the grid, the Pareto front, and a small sweep end to end."""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np
import pytest

from benchmarks import sweep
from benchmarks.report import CaseResult
from benchmarks.runner import Job, Rig
from benchmarks.sweep import Point
from robots import baxter
from taskctl.cli import main
from tasks.safety import JointLimitTask


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    sweep.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_params_parse_to_typed_unique_values() -> None:
    assert sweep.parse_param("damping=1e-5, 2e-5,1e-5") == ("damping", [1e-5, 2e-5])
    assert sweep.parse_param("tracking-gain=5,10") == ("tracking_gain", [5.0, 10.0])
    assert sweep.parse_param("backend=daqp,proxqp") == ("backend", ["daqp", "proxqp"])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("dampign=1", "NAME one of"),
        ("damping", "NAME one of"),
        ("damping=", "no values"),
        ("damping=fast", "--param damping"),
        ("margin=nan", "finite"),
        ("tracking_gain=-1", "≥ 0"),
        ("backend=cplex", "unknown QP backend"),
    ],
)
def test_bad_params_are_rejected(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        sweep.parse_param(text)


def test_the_grid_is_every_combination_and_the_defaults_are_known() -> None:
    points = sweep.grid([("tracking_gain", [5.0, 10.0]), ("margin", [0.05, 0.1, 0.2])])
    assert len(points) == 6 and len(set(points)) == 6
    assert points[0] == (("tracking_gain", 5.0), ("margin", 0.05))
    assert [sweep.is_default(p) for p in points].count(True) == 1
    assert sweep.is_default((("tracking_gain", 10.0), ("margin", 0.1)))
    assert sweep.grid([]) == [()] and sweep.is_default(())


def test_jobs_cover_scenarios_solvers_and_points_reach_first() -> None:
    args = _args("--scenario", "retract", "--scenario", "random-reach", "--param", "margin=0.05,0.1")
    axes, jobs = sweep.jobs_from(args)
    assert axes == {"margin": [0.05, 0.1]}
    assert [(j.scenario, j.solver, j.params) for j in jobs] == [
        ("random-reach", "hqp", (("margin", 0.05),)),
        ("random-reach", "hqp", (("margin", 0.1),)),
        ("retract", "hqp", (("margin", 0.05),)),
        ("retract", "hqp", (("margin", 0.1),)),
    ]
    assert {j.scenario for j in sweep.jobs_from(_args())[1]} == set(sweep._tracking())
    with pytest.raises(ValueError, match="hqp solvers only"):
        sweep.jobs_from(_args("--solver", "icat", "--param", "backend=osqp"))


def test_job_params_reach_the_stack_and_the_solver() -> None:
    model = baxter.load()
    rig = Rig("hqp", model.neutral(), True, (("tracking_gain", 5.0), ("margin", 0.2), ("backend", "osqp")))
    assert np.all(rig.task.gain == 5.0) and rig.solver.name == "hqp-osqp"
    (limit,) = [t for t in rig.stack.tasks() if isinstance(t, JointLimitTask)]
    assert limit.margin == 0.2


def _point(gain: float, rms: float, tick: float, violations: int = 0) -> Point:
    metrics = {"pos_err_rms_m": rms, "tick_median_us": tick, "pos_limit_violations": violations}
    return Point(
        Job("retract", "hqp", params=(("tracking_gain", gain),)), CaseResult("retract", "hqp", metrics)
    )


def test_the_pareto_front_keeps_the_clean_undominated_points() -> None:
    points = [
        _point(1, 1e-3, 50.0),
        _point(2, 2e-3, 40.0),
        _point(3, 3e-3, 45.0),  # dominated by the second
        _point(4, 5e-4, 80.0),
        _point(5, 1e-4, 10.0, violations=2),  # best of all, but it violates a limit
        Point(Job("retract", "hqp"), CaseResult("retract", "hqp", error="ValueError: boom")),
    ]
    front = sweep.pareto(points)
    assert [dict(p.job.params)["tracking_gain"] for p in front] == [4, 1, 2]
    text = sweep.summary(points, ["tracking_gain"])
    assert "6 points, 4 clean" in text and "failed tracking_gain=10: ValueError: boom" in text
    assert "One parameter at a time" in text  # a one-parameter grid: every point is one step from the default
    assert "The defaults violate a limit or fail here." in text  # the failed point is the default
    assert "| 4 | 0.500 | – | – | 80 | yes |  |" in text


def test_sweep_end_to_end(tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    argv = ["bench", "sweep", "--scenario", "retract", "--kinematic", "--out", str(out)]
    argv += ["--param", "tracking_gain=5,10", "--param", "backend=daqp,proxqp"]
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    assert "retract × hqp: 4 points, 4 clean" in stdout and "Pareto front" in stdout
    assert "The defaults: pos RMS" in stdout
    rows = list(csv.DictReader((out / "points.csv").open()))
    assert [(r["tracking_gain"], r["backend"], r["default"]) for r in rows] == [
        ("5.0", "daqp", "False"),
        ("5.0", "proxqp", "False"),
        ("10.0", "daqp", "True"),
        ("10.0", "proxqp", "False"),
    ]
    document = json.loads((out / "points.json").read_text())
    assert document["meta"]["params"] == {"tracking_gain": [5.0, 10.0], "backend": ["daqp", "proxqp"]}
    rms = [p["pos_err_rms_m"] for p in document["points"]]
    assert rms[0] == pytest.approx(rms[1], rel=1e-6) and rms[2] == pytest.approx(rms[3], rel=1e-6)
    assert rms[0] > 1.2 * rms[2]  # half the gain lags further behind the moving reference
    assert not any(p["violating"] for p in document["points"])
    assert (out / "pareto-retract.png").stat().st_size > 10_000


def test_bad_sweep_arguments(capsys) -> None:
    assert main(["bench", "sweep", "--param", "speed=1"]) == 2
    assert "NAME one of" in capsys.readouterr().err
    assert main(["bench", "sweep", "--jobs", "0"]) == 2
