"""The benchmark runner on real scenarios, solvers, controller and MuJoCo: limits, determinism, reaching."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from benchmarks.runner import Job, ReachOutcome, Rig, reach_result, run_all, run_job, run_reach, solver_names
from benchmarks.scenarios import ScenarioOptions, build
from robots import baxter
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
    assert 0 < m["first_attempt_rate"] <= m["success_rate"]
    assert 1.0 <= m["attempts_mean"] <= m["attempts_max"]
    assert m["pos_limit_violations"] == 0 and m["vel_limit_violations"] == 0


def test_reach_parts_give_the_outcomes_of_one_run() -> None:
    model = baxter.load()
    scenario = build("random-reach", model, QUICK)
    whole = run_reach(scenario, Rig("hqp", model.neutral(), kinematic=True), range(6))
    expected = reach_result("random-reach", "hqp", whole)
    for parted in (
        run_job(Job("random-reach", "hqp", options=QUICK)),
        run_all([Job("random-reach", "hqp", options=QUICK)], 2)[0],
    ):
        assert _errors_only(parted.metrics) == _errors_only(expected.metrics)
        assert parted.series == expected.series


def test_an_unreachable_goal_restarts_until_the_budget_is_spent() -> None:
    model = baxter.load()
    scenario = build("random-reach", model, QUICK)
    far = pin.SE3(np.eye(3), np.array([3.0, 0.0, 0.0]))  # beyond the arm's reach: every attempt stalls
    scenario = replace(scenario, goals=[far], starts=scenario.starts[:1], time_budget=3.0)
    (outcome,) = run_reach(scenario, Rig("hqp", model.neutral(), kinematic=True), [0])
    assert not outcome.converged and outcome.converge_s == float("inf")
    assert outcome.attempts > 1 and outcome.sim_s == pytest.approx(3.0)
    assert len(outcome.tick_us) == 300  # one command per tick of the budget, over every attempt
    assert np.linalg.norm(outcome.final_error[:3]) > 1.5


def test_attempts_combine_times_and_keep_the_best_error() -> None:
    def attempt(converged: bool, sim_s: float, score: float) -> ReachOutcome:
        ticks = int(round(sim_s / 0.01))
        return ReachOutcome(
            goal=4, attempts=1, converged=converged, sim_s=sim_s, controller_ms=0.1 * ticks, score=score,
            final_error=np.full(6, score), tick_us=np.full(ticks, 100.0), pos_violations=1, vel_violations=0,
            pos_excess=0.2, vel_excess=0.0, failures=0, fallbacks=ticks, raw_excess=np.zeros(ticks),
        )  # fmt: skip

    both = attempt(False, 1.5, 40.0).then(attempt(False, 0.5, 70.0)).then(attempt(True, 2.0, 0.9))
    assert both.goal == 4 and both.attempts == 3 and both.converged
    assert both.converge_s == pytest.approx(4.0) and both.controller_ms == pytest.approx(40.0)
    assert both.score == 0.9 and both.final_error[0] == 0.9
    assert len(both.tick_us) == 400 and both.pos_violations == 3 and both.fallbacks == 400
    stuck = attempt(False, 1.5, 40.0).then(attempt(False, 0.5, 70.0))
    assert stuck.converge_s == float("inf") and stuck.score == 40.0 and stuck.final_error[0] == 40.0


def test_unknown_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown solver"):
        run_job(Job("halfcircle", "newton", options=QUICK))


def test_a_scenario_without_its_data_is_a_noted_skip(tmp_path) -> None:
    result = run_job(Job("phone", "hqp", options=ScenarioOptions(data_dir=str(tmp_path))))
    assert result.skipped and "absent" in result.note and not result.series


@pytest.mark.slow
def test_self_collision_keeps_the_hqp_and_the_pose_followers_out() -> None:
    """The HQP keeps d_s (kinematic, where the command is the state) and tracks the free part of the
    reference; the pose followers keep the collision rows too (Constraints: the command projected onto
    them), also where several nearly parallel rows hold at once (a finger against two of the torso's
    boxes), and go in without them."""
    hqp = run_job(Job("self-collision", "hqp", kinematic=True)).metrics
    assert hqp["penetrations"] == 0 and hqp["min_distance_m"] >= 0.01 - 1e-5
    assert hqp["pos_err_free_rms_m"] < 2e-3 < hqp["pos_err_max_m"]  # (the torso stops it)
    for solver in ("jtranspose", "analytic6"):
        kept = run_job(Job("self-collision", solver, kinematic=True)).metrics
        assert kept["penetrations"] == 0 and kept["min_distance_m"] >= 0.01 - 1e-5, solver
    free = run_job(
        Job("self-collision", "jtranspose", kinematic=True, params=(("collision", False),))
    ).metrics
    assert free["penetrations"] > 0 and free["min_distance_m"] < 0.0
