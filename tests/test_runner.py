"""The benchmark runner on real scenarios, solvers, controller and MuJoCo: limits, determinism, reaching."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.runner import Job, run_all, run_job, solver_names
from benchmarks.scenarios import ScenarioOptions
from taskctl import solvers
from taskctl.metrics import LIMIT_TOL

QUICK = ScenarioOptions(quick=True, reach_count=6, seed=1)
TIMING_KEYS = {"tick_median_us", "tick_p99_us", "converge_median_ms", "job_wall_s"}


def _errors_only(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


def test_suite_solvers_are_the_registry_plus_mink() -> None:
    assert solver_names() == [*solvers.names(), "mink"]


@pytest.mark.parametrize("solver", solver_names())
def test_joint_limit_scenario_never_violates_a_limit(solver: str) -> None:
    result = run_job(Job("joint-limit", solver, kinematic=False, options=QUICK))
    m = result.metrics
    assert m["pos_limit_violations"] == 0 and m["vel_limit_violations"] == 0
    assert m["pos_limit_excess_rad"] <= LIMIT_TOL and m["vel_limit_excess_rad_s"] <= LIMIT_TOL
    assert m["raw_bound_violations"] == 0  # the solver itself, before the controller's clamps
    assert m["sim_pos_limit_excess_rad"] < 1e-3  # the simulated servo follows the commands
    assert m["ticks"] == len(result.series["t"]) == 651
    assert np.all(np.isfinite(result.series["pos_err"]))
    # the target asks for left_s0 0.5 rad past its limit: the error must grow while it is out of reach
    assert m["pos_err_max_m"] > 0.03


@pytest.mark.parametrize("kinematic", [True, False], ids=["kinematic", "physics"])
def test_two_runs_give_identical_errors(kinematic: bool) -> None:
    jobs = [Job("halfcircle", "hqp", kinematic, QUICK), Job("halfcircle", "mink", kinematic, QUICK)]
    first, second = run_all(jobs), run_all(jobs, workers=2)
    for a, b in zip(first, second, strict=True):
        assert (a.scenario, a.solver) == (b.scenario, b.solver)
        assert _errors_only(a.metrics) == _errors_only(b.metrics)
        assert a.series["pos_err"] == b.series["pos_err"]


def test_kinematic_and_physics_differ_but_both_track_the_halfcircle() -> None:
    kinematic = run_job(Job("halfcircle", "hqp", True, QUICK)).metrics
    physics = run_job(Job("halfcircle", "hqp", False, QUICK)).metrics
    assert kinematic["pos_err_max_m"] != physics["pos_err_max_m"]
    for m in (kinematic, physics):
        assert m["pos_err_max_m"] < 0.02 and m["pos_err_rms_m"] < 0.005  # 2020 report: ≈ 7 mm onset peak
        assert m["failures"] == 0


def test_random_reach_reports_success_and_convergence() -> None:
    result = run_job(Job("random-reach", "hqp", options=QUICK))
    m = result.metrics
    assert m["goals"] == 6 and len(result.series["converge_s"]) == 6
    converged = [s for s in result.series["converge_s"] if np.isfinite(s)]
    assert m["success_rate"] == pytest.approx(len(converged) / 6)
    assert converged, "no goal reached: the loop or the solver is broken"
    assert m["converge_median_s"] == pytest.approx(float(np.median(converged)))
    assert m["converge_median_ms"] > 0
    assert m["pos_limit_violations"] == 0 and m["vel_limit_violations"] == 0


def test_unknown_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown solver"):
        run_job(Job("halfcircle", "newton", options=QUICK))


def test_a_scenario_without_its_data_is_a_noted_skip(tmp_path) -> None:
    result = run_job(Job("phone", "hqp", options=ScenarioOptions(data_dir=str(tmp_path))))
    assert result.skipped and "absent" in result.note and not result.series
