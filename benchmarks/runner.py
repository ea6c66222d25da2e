"""Run benchmark cases: one (scenario, solver) pair per job, in parallel processes, deterministically.

A job runs as one part, or, for ``random-reach``, as ``REACH_PARTS`` parts that share its goals out (every
``REACH_PARTS``-th goal each), so that the long reach cases spread over the processes. Each part builds its
own Baxter model, standard stack (posture = the scenario's start configuration; q = 0 for ``random-reach``),
solver, controller and MuJoCo simulation, so that parts share nothing, and a goal's outcome does not depend
on the goals run before it (the controller, solver and tasks are reset before each attempt). The loop runs
on a virtual clock at 100 Hz: at every tick ``t_k = k·dt`` the simulated robot is read, the error of its
gripper (MuJoCo site pose) against the reference at ``t_k`` is recorded, and the controller computes the
command, which the simulation applies over the next period (physics by default, or kinematic;
``random-reach`` always runs kinematic: convergence of the IK to 1 mm / 1 mrad is a property of the solver,
servo settling would only add time). Nothing depends on the wall clock: errors and violations are identical
run to run; only the tick times (wall clock of the controller step: model update, task rows, solve,
saturation and integration) vary.

Metric keys (SI units in the names) of a tracking case: those of ``taskctl.metrics.summarize`` plus
``pos_err_onset_m``, ``ori_err_onset_rad`` (peak in the 0.5 s after motion onset), ``lag_s``,
``pos_limit_excess_rad``, ``vel_limit_excess_rad_s`` (worst excess of the commands),
``sim_pos_limit_excess_rad`` (of the simulated joints), ``jerk_rms_rad_s3``, ``jerk_max_rad_s3``,
``fallbacks``, ``raw_bound_violations`` and ``raw_bound_excess_rad_s`` (ticks whose raw solver output,
before the controller's saturation and clamp, left the stack's hard bounds, and by how much), ``ticks``,
``min_distance_m`` and ``penetrations`` (the simulated robot's distance to itself, see
``taskctl.metrics.SelfDistance``) and, where the scenario knows where its reference is free,
``pos_err_free_max_m`` and ``pos_err_free_rms_m`` (over those ticks; else None).
A ``random-reach`` case (attempts and restarts as ``ReachScenario`` describes) has the error keys over the
goals' final errors (of the converged attempt, or of the best one), ``success_rate`` in [0, 1] (within the
budget, restarts included), ``first_attempt_rate`` (converged on the first attempt), ``attempts_mean`` and
``attempts_max`` (attempts used per goal), ``converge_median_ms`` (controller time until converged, every
attempt counted, over the converged goals), ``converge_median_s`` (simulated time, likewise),
``final_pos_err_median_m``, ``final_ori_err_median_rad``, ``goals``, and the violation, failure and
tick-time keys over every tick of every attempt. Every case also has ``job_wall_s`` (summed over its parts).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Sequence
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import measures
from benchmarks.engine import Engine, LocalEngine
from benchmarks.mink_solver import for_baxter
from benchmarks.report import CaseResult, Value
from benchmarks.scenarios import (
    REACH,
    BimanualScenario,
    ReachScenario,
    ScenarioOptions,
    ScenarioUnavailableError,
    TrackingScenario,
    build,
)
from robots import baxter
from taskctl import solvers
from taskctl.controller import DEFAULT_INTEGRATION, Controller, Integration, Step
from taskctl.geometry import pose_error
from taskctl.metrics import SelfDistance, limit_violations, summarize
from taskctl.model import RobotModel
from taskctl.reference import Reference
from taskctl.solution import Solver
from taskctl.solvers import Weighter
from taskctl.stack import Stack
from taskctl.task import State
from taskctl.teleop.joint_log import read_joint_log
from taskctl.teleop.sinks import MujocoSim
from taskctl.teleop.track import run_headless
from tasks.bimanual import GRIPPERS, bimanual_stack
from tasks.standard import standard_stack

DT = 0.01
MINK = "mink"
RAW_TOL = 1e-6
REACH_PARTS = 5


def solver_names() -> list[str]:
    """Every solver of the suite: the registry's, then mink."""
    return [*solvers.names(), MINK]


SOLVER_PARAMS = frozenset({"backend"})
"""Job parameters that go to the solver (the HQP's QP backend); the others go to ``standard_stack``."""

Params = tuple[tuple[str, Any], ...]


def _make_solver(name: str, stack: Stack, model: RobotModel, **options: Any) -> Solver:
    if name != MINK:
        return solvers.make(name, stack, **options)
    if options:
        raise ValueError(f"mink takes no solver options, got {', '.join(options)}")
    return for_baxter(stack, model)


@dataclass(frozen=True)
class Job:
    """One case to run: names only, so that it pickles into a worker process.

    Attributes:
        scenario, solver: names (see ``benchmarks.scenarios.names`` and ``solver_names``).
        kinematic: kinematic instead of physics simulation.
        options: scenario options (quick, random-reach count and seed, data folder).
        params: (name, value) pairs: ``SOLVER_PARAMS`` for the solver, keyword arguments of
            ``tasks.standard.standard_stack`` otherwise (defaults where absent).
        integration: the controller's integration rule (``taskctl.controller.INTEGRATIONS``).
    """

    scenario: str
    solver: str
    kinematic: bool = False
    options: ScenarioOptions = field(default_factory=ScenarioOptions)
    params: Params = ()
    integration: Integration = DEFAULT_INTEGRATION


class Rig:
    """One solver driving the simulated Baxter's left arm through the controller.

    Args:
        solver: a name of ``solver_names()``.
        q_posture: the posture task's preferred configuration [rad].
        kinematic: kinematic instead of physics simulation.
        params: stack and solver parameters (see ``Job``).
        integration: the controller's integration rule.
    """

    def __init__(
        self,
        solver: str,
        q_posture: np.ndarray,
        kinematic: bool,
        params: Params = (),
        integration: Integration = DEFAULT_INTEGRATION,
    ) -> None:
        self.model = baxter.load()
        stack_options = {k: v for k, v in params if k not in SOLVER_PARAMS}
        self.stack = standard_stack(self.model, q_posture=q_posture, **stack_options)
        self.task = self.stack.task("FramePose[left_gripper]")
        solver_options = {k: v for k, v in params if k in SOLVER_PARAMS}
        self.solver = _make_solver(solver, self.stack, self.model, **solver_options)
        self.controller = Controller(
            self.stack, self.solver, self.model, dt_nominal=DT, integration=integration
        )
        self.sim = MujocoSim(self.model, baxter.mujoco_model(scene=False), period=DT, kinematic=kinematic)

    def reset(self, q0: np.ndarray) -> None:
        """Put robot and controller at rest at ``q0`` [rad]."""
        self.sim.reset(q0)
        self.controller.reset()

    def measure(self, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        """The simulated joints [rad] and the gripper's pose error against ``ref`` (6,) [m; rad]."""
        q, pose = self.sim.read()
        return q, pose_error(ref.pose, pose)

    def command(
        self, t: float, ref: Reference, q: np.ndarray, error: np.ndarray, log: TickLog, k: int
    ) -> None:
        """Command and simulate tick ``k`` at time ``t`` [s] from the measured ``q`` and ``error`` (see
        ``measure``), recording row ``k`` of ``log``; the tracking task's target is the caller's to set."""
        start = time.perf_counter()
        step = self.controller.step(q, t)
        log.tick_us[k] = (time.perf_counter() - start) * 1e6
        lower, upper = self.stack.bounds(State(self.model, q, step.qdot, step.dt, t))
        raw = step.solution.qdot
        log.raw_excess[k] = max(np.maximum(raw - upper, lower - raw).max(), 0.0)
        self.sim.apply(step.q_next, step.qdot, t)
        log.record(k, t, ref, error, q, step)
        log.self_distance[k] = self.sim.self_distance

    @property
    def primary(self) -> str:
        """The name a solution has when no fallback was needed (the first of a weighter's chain)."""
        return self.solver.solvers[0].name if isinstance(self.solver, Weighter) else self.solver.name


class TickLog:
    """Per-tick series of one run, preallocated for ``n`` ticks of an ``nq``-joint robot (SI units)."""

    def __init__(self, n: int, nq: int, primary: str) -> None:
        self.primary = primary
        self.t = np.zeros(n)
        self.ref_pos = np.zeros((n, 3))
        self.ref_twist = np.zeros((n, 6))
        self.pos = np.zeros((n, 3))
        self.error = np.zeros((n, 6))
        self.q = np.zeros((n, nq))
        self.q_cmd = np.zeros((n, nq))
        self.qdot_cmd = np.zeros((n, nq))
        self.tick_us = np.zeros(n)
        self.failed = np.zeros(n, dtype=bool)
        self.fell_back = np.zeros(n, dtype=bool)
        self.raw_excess = np.zeros(n)
        self.self_distance = np.full(n, np.inf)

    def record(self, k: int, t: float, ref: Reference, error: np.ndarray, q: np.ndarray, step: Step) -> None:
        """Store row ``k``: the reference, the measured error and joints, and the controller's step."""
        self.t[k] = t
        self.ref_pos[k] = ref.pose.translation
        self.ref_twist[k] = ref.twist
        self.pos[k] = ref.pose.translation - error[:3]
        self.error[k] = error
        self.q[k] = q
        self.q_cmd[k] = step.q_next
        self.qdot_cmd[k] = step.qdot
        self.failed[k] = not step.ok
        self.fell_back[k] = step.ok and step.solution.solver != self.primary


def run_tracking(scenario: TrackingScenario, rig: Rig) -> CaseResult:
    """Follow the scenario's reference from its start configuration; metrics and error series."""
    n = int(round(scenario.duration / DT)) + 1
    log = TickLog(n, rig.model.nq, rig.primary)
    rig.reset(scenario.q0)
    rig.model.update(scenario.q0)
    ref = Reference(0.0, rig.model.frame_pose(scenario.frame))
    for k in range(n):
        t = k * DT
        ref = scenario.source.at(t) or ref  # a stalled stream holds its last reference
        q, error = rig.measure(ref)
        rig.task.set_target(ref)
        rig.command(t, ref, q, error, log, k)
    pos_norm, ori_norm = _norms(log.error)
    series = {"t": log.t.tolist(), "pos_err": pos_norm.tolist(), "ori_err": ori_norm.tolist()}
    metrics = {**_tracking_metrics(log, rig.model), **_self_collision(log, scenario)}
    return CaseResult(scenario.name, rig.solver.name, metrics, series)


def _self_collision(log: TickLog, scenario: TrackingScenario) -> dict[str, Value]:
    """The run's self-distance keys, and the position error where the scenario's reference is free."""
    stats = SelfDistance()
    for distance in log.self_distance:
        stats.add(float(distance))
    free_max = free_rms = None
    if scenario.free is not None:
        free = np.array([scenario.free(t) for t in log.t], dtype=bool)
        errors = np.linalg.norm(log.error[free, :3], axis=1)
        if errors.size:
            free_max, free_rms = float(errors.max()), float(np.sqrt(np.mean(errors**2)))
    return {**stats.summary(), "pos_err_free_max_m": free_max, "pos_err_free_rms_m": free_rms}


def _tracking_metrics(log: TickLog, model: RobotModel) -> dict[str, Value]:
    pos_norm, ori_norm = _norms(log.error)
    jerk_rms, jerk_max = measures.command_jerk(log.t, log.q_cmd)
    summary = summarize(
        t=log.t,
        pos_err=pos_norm,
        ori_err=ori_norm,
        ref_twist=log.ref_twist,
        q=log.q_cmd,
        qdot=log.qdot_cmd,
        q_min=model.q_min,
        q_max=model.q_max,
        v_max=model.v_max,
        tick_us=log.tick_us,
        failures=int(np.count_nonzero(log.failed)),
    )
    return {
        **summary,
        "pos_err_onset_m": measures.onset_peak(log.t, pos_norm, log.ref_twist),
        "ori_err_onset_rad": measures.onset_peak(log.t, ori_norm, log.ref_twist),
        "lag_s": measures.tracking_lag(log.t, log.ref_pos, log.pos),
        **_excess(log.q_cmd, log.qdot_cmd, model),
        "sim_pos_limit_excess_rad": measures.limit_excess(log.q, model.q_min, model.q_max),
        "jerk_rms_rad_s3": jerk_rms,
        "jerk_max_rad_s3": jerk_max,
        "fallbacks": int(np.count_nonzero(log.fell_back)),
        **_raw_bounds(log.raw_excess),
        "ticks": len(log.t),
    }


def _excess(q_cmd: np.ndarray, qdot_cmd: np.ndarray, model: RobotModel) -> dict[str, Value]:
    return {
        "pos_limit_excess_rad": measures.limit_excess(q_cmd, model.q_min, model.q_max),
        "vel_limit_excess_rad_s": measures.limit_excess(qdot_cmd, -model.v_max, model.v_max),
    }


def _raw_bounds(raw_excess: np.ndarray) -> dict[str, Value]:
    """Ticks whose raw solver output (before the controller's saturation and clamp) left the stack's hard
    velocity bounds by more than ``RAW_TOL``, and the worst excess [rad/s]."""
    return {
        "raw_bound_violations": int(np.count_nonzero(raw_excess > RAW_TOL)),
        "raw_bound_excess_rad_s": float(np.max(raw_excess, initial=0.0)),
    }


def _norms(error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and rotation error norms (N,) of (N, 6) pose errors [m], [rad]."""
    return np.linalg.norm(error[:, :3], axis=1), np.linalg.norm(error[:, 3:], axis=1)


@dataclass(frozen=True)
class ReachOutcome:
    """One random-reach goal: its attempts so far, or one attempt.

    Attributes:
        goal: the goal's index in the scenario.
        attempts: attempts made.
        converged: whether the last attempt converged.
        sim_s: simulated time over the attempts [s] (until converged, given up, or the budget's end).
        controller_ms: controller time over the same ticks [ms].
        score: the best attempt's final normalised error (see ``_normalised_error``; ≤ 1: converged).
        final_error: that attempt's pose error when it ended (6,) [m; rad].
        tick_us: controller time of each tick that ran [µs].
        pos_violations, vel_violations: ticks whose command left the position / speed limits.
        pos_excess, vel_excess: worst excess of the commands beyond them [rad], [rad/s].
        failures, fallbacks: ticks whose solve failed / used a fallback solver.
        raw_excess: per tick that ran, how far the raw solver output left the hard bounds [rad/s].
    """

    goal: int
    attempts: int
    converged: bool
    sim_s: float
    controller_ms: float
    score: float
    final_error: np.ndarray
    tick_us: np.ndarray
    pos_violations: int
    vel_violations: int
    pos_excess: float
    vel_excess: float
    failures: int
    fallbacks: int
    raw_excess: np.ndarray

    @property
    def converge_s(self) -> float:
        """Simulated time to converge over every attempt [s]; inf when the goal was not reached."""
        return self.sim_s if self.converged else float("inf")

    def then(self, later: ReachOutcome) -> ReachOutcome:
        """These attempts followed by ``later`` ones at the same goal."""
        best = self if self.score <= later.score else later
        return ReachOutcome(
            goal=self.goal,
            attempts=self.attempts + later.attempts,
            converged=later.converged,
            sim_s=self.sim_s + later.sim_s,
            controller_ms=self.controller_ms + later.controller_ms,
            score=best.score,
            final_error=best.final_error,
            tick_us=np.concatenate([self.tick_us, later.tick_us]),
            pos_violations=self.pos_violations + later.pos_violations,
            vel_violations=self.vel_violations + later.vel_violations,
            pos_excess=max(self.pos_excess, later.pos_excess),
            vel_excess=max(self.vel_excess, later.vel_excess),
            failures=self.failures + later.failures,
            fallbacks=self.fallbacks + later.fallbacks,
            raw_excess=np.concatenate([self.raw_excess, later.raw_excess]),
        )


def run_reach(scenario: ReachScenario, rig: Rig, goals: Sequence[int]) -> list[ReachOutcome]:
    """The outcome of each of the scenario's ``goals`` (indices), attempted as ``ReachScenario`` describes."""
    log = TickLog(int(round(scenario.time_budget / DT)), rig.model.nq, rig.primary)
    return [_reach_goal(rig, scenario, goal, log) for goal in goals]


def _reach_goal(rig: Rig, scenario: ReachScenario, goal: int, log: TickLog) -> ReachOutcome:
    """Attempts at ``goal`` until one converges or the budget (the ticks of ``log``) is spent."""
    budget = len(log.t)
    outcome = _attempt(rig, scenario, goal, 0, log, budget)
    while not outcome.converged and len(outcome.tick_us) < budget:
        later = _attempt(rig, scenario, goal, outcome.attempts, log, budget - len(outcome.tick_us))
        outcome = outcome.then(later)
    return outcome


def _attempt(
    rig: Rig, scenario: ReachScenario, goal: int, attempt: int, log: TickLog, ticks: int
) -> ReachOutcome:
    """One attempt of at most ``ticks`` commands: the measured pose is checked before each command; the
    attempt ends when it is within tolerance, when it stalls (see ``ReachScenario.stall_window``) or after
    ``ticks`` commands."""
    reference = Reference(0.0, scenario.goals[goal])
    rig.reset(scenario.start(goal, attempt))
    rig.task.set_target(reference)
    window = int(round(scenario.stall_window / DT))
    keep = 1.0 - scenario.stall_drop
    score = np.zeros(ticks + 1)
    for k in range(ticks + 1):
        q, error = rig.measure(reference)
        score[k] = _normalised_error(error, scenario)
        stalled = k >= window and score[k] > keep * score[k - window]
        if score[k] <= 1.0 or stalled or k == ticks:
            break
        rig.command(k * DT, reference, q, error, log, k)
    model = rig.model
    q_cmd, qdot_cmd = log.q_cmd[:k], log.qdot_cmd[:k]
    return ReachOutcome(
        goal=goal,
        attempts=1,
        converged=bool(score[k] <= 1.0),
        sim_s=k * DT,
        controller_ms=float(np.sum(log.tick_us[:k])) / 1e3,
        score=float(score[k]),
        final_error=error,
        tick_us=log.tick_us[:k].copy(),
        pos_violations=limit_violations(q_cmd, model.q_min, model.q_max),
        vel_violations=limit_violations(qdot_cmd, -model.v_max, model.v_max),
        pos_excess=measures.limit_excess(q_cmd, model.q_min, model.q_max),
        vel_excess=measures.limit_excess(qdot_cmd, -model.v_max, model.v_max),
        failures=int(np.count_nonzero(log.failed[:k])),
        fallbacks=int(np.count_nonzero(log.fell_back[:k])),
        raw_excess=log.raw_excess[:k].copy(),
    )


def _normalised_error(error: np.ndarray, scenario: ReachScenario) -> float:
    """The larger of the position and orientation errors, each over its tolerance (≤ 1: converged)."""
    position, rotation = error[:3], error[3:]
    return max(
        math.sqrt(position.dot(position)) / scenario.pos_tol,
        math.sqrt(rotation.dot(rotation)) / scenario.rot_tol,
    )


def reach_result(scenario: str, solver: str, outcomes: Sequence[ReachOutcome]) -> CaseResult:
    """The case result of a reach scenario's outcomes (in goal order): metrics and plot series."""
    series = {
        "converge_s": [o.converge_s for o in outcomes],
        "final_pos_err": [float(np.linalg.norm(o.final_error[:3])) for o in outcomes],
    }
    return CaseResult(scenario, solver, _reach_metrics(outcomes), series)


def _reach_metrics(outcomes: Sequence[ReachOutcome]) -> dict[str, Value]:
    reached = [o for o in outcomes if o.converged]
    ticks = np.concatenate([o.tick_us for o in outcomes])
    final_pos, final_ori = _norms(np.array([o.final_error for o in outcomes]))
    return {
        "pos_err_max_m": float(np.max(final_pos)),
        "pos_err_rms_m": float(np.sqrt(np.mean(final_pos**2))),
        "ori_err_max_rad": float(np.max(final_ori)),
        "ori_err_rms_rad": float(np.sqrt(np.mean(final_ori**2))),
        "success_rate": len(reached) / len(outcomes),
        "first_attempt_rate": sum(o.attempts == 1 for o in reached) / len(outcomes),
        "attempts_mean": float(np.mean([o.attempts for o in outcomes])),
        "attempts_max": max(o.attempts for o in outcomes),
        "converge_median_ms": float(np.median([o.controller_ms for o in reached])) if reached else None,
        "converge_median_s": float(np.median([o.sim_s for o in reached])) if reached else None,
        "final_pos_err_median_m": float(np.median(final_pos)),
        "final_ori_err_median_rad": float(np.median(final_ori)),
        "pos_limit_violations": sum(o.pos_violations for o in outcomes),
        "vel_limit_violations": sum(o.vel_violations for o in outcomes),
        "pos_limit_excess_rad": max(o.pos_excess for o in outcomes),
        "vel_limit_excess_rad_s": max(o.vel_excess for o in outcomes),
        "failures": sum(o.failures for o in outcomes),
        "fallbacks": sum(o.fallbacks for o in outcomes),
        **_raw_bounds(np.concatenate([o.raw_excess for o in outcomes])),
        "tick_median_us": float(np.median(ticks)) if ticks.size else None,
        "tick_p99_us": float(np.percentile(ticks, 99)) if ticks.size else None,
        "goals": len(outcomes),
    }


@dataclass(frozen=True)
class Part:
    """A share of a job that one process runs: of a reach job, goals ``index``, ``index + count``, …; of a
    tracking job, all of it (``index`` 0, ``count`` 1)."""

    job: Job
    index: int = 0
    count: int = 1


@dataclass
class PartResult:
    """What a part produced: a tracking (or skipped) case's result, or reach outcomes; its wall time [s]."""

    wall_s: float
    result: CaseResult | None = None
    outcomes: list[ReachOutcome] = field(default_factory=list)


def parts(job: Job) -> list[Part]:
    """The parts of a job: ``REACH_PARTS`` for the reach scenario (so that its long cases spread over the
    processes), one otherwise."""
    count = REACH_PARTS if job.scenario == REACH else 1
    return [Part(job, index, count) for index in range(count)]


def run_part(part: Part) -> PartResult:
    """Run one part in this process (the worker entry point); a scenario that cannot run is a noted skip."""
    started = time.perf_counter()
    job = part.job
    model = baxter.load()
    try:
        scenario = build(job.scenario, model, job.options)
    except ScenarioUnavailableError as exc:
        return PartResult(0.0, CaseResult(job.scenario, job.solver, note=str(exc)))
    if isinstance(scenario, ReachScenario):
        goals = range(part.index, len(scenario.goals), part.count)
        rig = Rig(job.solver, model.neutral(), True, job.params, job.integration)
        outcomes = run_reach(scenario, rig, goals)
        return PartResult(time.perf_counter() - started, outcomes=outcomes)
    if isinstance(scenario, BimanualScenario):
        return PartResult(time.perf_counter() - started, run_bimanual(scenario, job.solver, job.kinematic))
    result = run_tracking(scenario, Rig(job.solver, scenario.q0, job.kinematic, job.params, job.integration))
    return PartResult(time.perf_counter() - started, result)


#: The per-arm metrics of ``bimanual`` (prefixed ``left_`` / ``right_``).
ARM_KEYS = ("pos_err_max_m", "pos_err_rms_m", "ori_err_max_rad", "ori_err_rms_rad")


def run_bimanual(scenario: BimanualScenario, solver: str, kinematic: bool) -> CaseResult:
    """Both arms through the session runner of ``taskctl track`` (``run_headless``: the bimanual stack, the
    MuJoCo Baxter reading both grippers and its self-distance), metrics per arm; a solver outside the
    registry (mink), or one that cannot take two pose tasks (analytic6), is a noted skip."""
    if solver not in solvers.names():
        return CaseResult(scenario.name, solver, note="skipped: no two-arm adapter for this solver")
    model = baxter.load("both")
    try:
        solvers.make(solver, bimanual_stack(model))
    except ValueError as exc:  # (a one-pose-task solver: analytic6)
        return CaseResult(scenario.name, solver, note=f"skipped: {exc}")
    with tempfile.TemporaryDirectory() as folder:
        run = run_headless(
            model,
            lambda _: scenario.source,
            solver=solver,
            q0=scenario.q0,
            log_path=Path(folder) / "log.csv",
            kinematic=kinematic,
            frames=GRIPPERS,
            stack=bimanual_stack(model),
        )
        log = read_joint_log(run.log_path).running()
    summary = run.summary
    arms = {
        f"{side}_{key}": summary["arms"][frame][key]
        for side, frame in zip(("left", "right"), GRIPPERS, strict=True)
        for key in ARM_KEYS
    }
    shared = ("min_distance_m", "penetrations", "pos_limit_violations", "vel_limit_violations", "failures")
    timing = {"tick_median_us": summary["tick_median_us"], "tick_p99_us": summary["tick_p99_us"]}
    metrics = {**arms, **{key: summary[key] for key in shared}, **timing, "ticks": len(log)}
    pos = np.maximum(
        np.linalg.norm(log.pos_err, axis=1), np.linalg.norm(log.others[GRIPPERS[1]].pos_err, axis=1)
    )
    ori = np.maximum(
        np.linalg.norm(log.ori_err, axis=1), np.linalg.norm(log.others[GRIPPERS[1]].ori_err, axis=1)
    )
    series = {"t": log.t.tolist(), "pos_err": pos.tolist(), "ori_err": ori.tolist()}
    return CaseResult(scenario.name, solver, metrics, series)


def merge(job: Job, results: Sequence[PartResult]) -> CaseResult:
    """The case result of a job from its parts' results; ``job_wall_s`` is their summed wall time (building
    included)."""
    result = next((r.result for r in results if r.result is not None), None)
    if result is None:
        outcomes = sorted((o for r in results for o in r.outcomes), key=lambda o: o.goal)
        result = reach_result(job.scenario, job.solver, outcomes)
    if not result.skipped:
        result.metrics["job_wall_s"] = round(sum(r.wall_s for r in results), 2)
    return result


def run_job(job: Job) -> CaseResult:
    """Run one case in this process, part after part."""
    return merge(job, [run_part(part) for part in parts(job)])


@dataclass
class Grid:
    """The outcome of a grid of jobs.

    Attributes:
        results: the finished jobs' results, in job order (a job that raised is a result with its error).
        jobs: those jobs, parallel to ``results``.
        retries: parts resubmitted after their worker died, over every job.
        interrupted: the run was cancelled (Ctrl-C) before every job finished.
    """

    results: list[CaseResult]
    jobs: list[Job]
    retries: int = 0
    interrupted: bool = False

    @property
    def errors(self) -> int:
        """Jobs that failed."""
        return sum(bool(r.error) for r in self.results)


def run_grid(
    jobs: Sequence[Job], engine: Engine, progress: Callable[[CaseResult], None] | None = None
) -> Grid:
    """Run every part of every job on ``engine``; ``progress`` is called in this process as each job finishes.
    A part that raised fails its job (the error is in its result; the others go on). On ``KeyboardInterrupt``
    the outstanding parts are cancelled and the jobs that finished are returned."""
    items = [(index, part) for index, job in enumerate(jobs) for part in parts(job)]
    pending = {index: len(parts(job)) for index, job in enumerate(jobs)}
    done: dict[int, list[PartResult]] = {index: [] for index in pending}
    errors: dict[int, str] = {}
    finished: dict[int, CaseResult] = {}
    retries = 0
    interrupted = False
    with closing(engine.imap(run_part, [part for _, part in items])) as outcomes:
        try:
            for outcome in outcomes:
                index = items[outcome.index][0]
                retries += outcome.retries
                if outcome.error:
                    errors.setdefault(index, outcome.error)
                else:
                    done[index].append(outcome.value)
                pending[index] -= 1
                if pending[index] == 0:
                    finished[index] = _finish(jobs[index], done[index], errors.get(index, ""))
                    if progress is not None:
                        progress(finished[index])
        except KeyboardInterrupt:
            interrupted = True
    order = sorted(finished)
    return Grid([finished[i] for i in order], [jobs[i] for i in order], retries, interrupted)


def _finish(job: Job, results: list[PartResult], error: str) -> CaseResult:
    """The case result of a job whose parts are all done: merged, or the first error of a failed part."""
    if error:
        return CaseResult(job.scenario, job.solver, error=error)
    return merge(job, results)


def run_all(
    jobs: Sequence[Job], workers: int = 1, progress: Callable[[CaseResult], None] | None = None
) -> list[CaseResult]:
    """The results of every job on the local engine (``workers`` processes), in job order (see
    ``run_grid``)."""
    return run_grid(jobs, LocalEngine(workers), progress).results
