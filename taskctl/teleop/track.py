"""``taskctl track REF.csv --solver NAME [--q0 Q1,…,Q7] [--kinematic] --out LOG.csv --json SUMMARY.json``:
track a reference headless on the MuJoCo Baxter and write the joint log and the summary
(``taskctl.metrics`` keys). Also the headless runner shared with ``taskctl demo``."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots import baxter
from taskctl.cli import numbers
from taskctl.controller import DEFAULT_INTEGRATION, INTEGRATIONS, Integration
from taskctl.model import RobotModel
from taskctl.reference import ReferenceSource
from taskctl.stack import Stack
from taskctl.teleop.joint_log import JointLogWriter, read_joint_log
from taskctl.teleop.loop import LoopStats, RateLoop
from taskctl.teleop.session import Session
from taskctl.teleop.sinks import MujocoSim
from taskctl.teleop.sources import SourceError, Trajectory
from taskctl.teleop.tracker import EE_FRAME, ControllerTracker

RATE_HZ = 100.0


@dataclass(frozen=True)
class RunResult:
    """A headless run: its summary (``taskctl.metrics`` keys), loop statistics and joint log path."""

    summary: dict[str, float | int | None]
    stats: LoopStats
    log_path: Path


def run_headless(
    model: RobotModel,
    make_source: Callable[[np.ndarray], ReferenceSource],
    *,
    solver: str,
    q0: np.ndarray,
    log_path: Path,
    kinematic: bool = False,
    video: Path | None = None,
    rate: float = RATE_HZ,
    integration: Integration = DEFAULT_INTEGRATION,
    frames: Sequence[str] = (EE_FRAME,),
    stack: Stack | None = None,
) -> RunResult:
    """Play a finite source to its end on the MuJoCo Baxter (virtual clock at ``rate`` Hz), from ``q0`` [rad].
    Every error in the summary is measured on the simulated robot, and so are ``min_distance_m`` and
    ``penetrations`` (see :class:`taskctl.metrics.SelfDistance`).

    With several ``frames`` (both grippers; the source gives a tuple of references in that order, and
    ``stack`` is e.g. ``tasks.bimanual_stack``), the summary is the first frame's, and ``arms`` holds each
    frame's summary.
    """
    frames = tuple(frames)
    sites = frames[0] if len(frames) == 1 else frames
    sim = MujocoSim(model, baxter.mujoco_model(), 1.0 / rate, kinematic, sites, video=video)
    tracker = ControllerTracker(model, solver, 1.0 / rate, sites, stack, integration=integration)
    with JointLogWriter(log_path, model.joint_names, frames[1:]) as log:
        session = Session(model, tracker, sim, make_source, q0, log=log, exit_when_done=True)
        session.warm_up()  # (the first tick's time is then a normal tick's)
        session.command("start")
        stats = RateLoop(rate, realtime=False).run(session.tick)
    sim.close()
    joint_log = read_joint_log(log_path)
    limits = model.q_min, model.q_max, model.v_max
    summary: dict = {**joint_log.summary(*limits), **sim.self_distances.summary()}
    if len(frames) > 1:
        logs = [joint_log, *(joint_log.others[f] for f in frames[1:])]
        summary["arms"] = {f: log.summary(*limits) for f, log in zip(frames, logs, strict=True)}
    return RunResult(summary, stats, log_path)


def parse_q(values: Sequence[float], model: RobotModel) -> np.ndarray:
    """A configuration from ``--q0``'s values [rad]; ``ValueError`` if malformed or outside the limits."""
    q = model.check_q(np.array(values, dtype=float))
    if np.any(q < model.q_min) or np.any(q > model.q_max):
        raise ValueError(f"q0 outside the joint limits of {model.name}: {q.tolist()}")
    return q


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by demo, track and teleop: solver, kinematic mode, integration rule."""
    parser.add_argument("--solver", default="hqp", help="solver of the registry (taskctl solvers)")
    parser.add_argument(
        "--kinematic", action="store_true", help="write q directly instead of simulating physics"
    )
    parser.add_argument(
        "--integration", choices=INTEGRATIONS, default=DEFAULT_INTEGRATION,
        help=f"the controller's integration rule (default {DEFAULT_INTEGRATION})",
    )  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("reference", type=Path, help="reference CSV t,x,y,z,qw,qx,qy,qz (left_gripper, base)")
    add_common_arguments(parser)
    parser.add_argument("--q0", type=numbers, help="start configuration Q1,…,Q7 [rad] (default: neutral)")
    parser.add_argument("--limits", default="urdf", choices=sorted(baxter.LIMIT_SETS), help="joint limit set")
    parser.add_argument("--out", type=Path, required=True, help="joint log CSV to write")
    parser.add_argument("--json", type=Path, required=True, help="summary JSON to write")


def run(args: argparse.Namespace) -> int:
    try:
        model = baxter.load(limits=args.limits)
        q0 = baxter.neutral() if args.q0 is None else parse_q(args.q0, model)
        source = Trajectory.from_csv(args.reference)
        print("tracking; warming up first (a first run compiles the kernels, 10–25 s)", flush=True)
        result = run_headless(
            model,
            lambda _: source,
            solver=args.solver,
            q0=q0,
            log_path=args.out,
            kinematic=args.kinematic,
            integration=args.integration,
        )
    except (SourceError, ValueError, KeyError, OSError) as exc:
        print(f"taskctl track: error: {exc}", file=sys.stderr)
        return 2
    write_summary(result.summary, args.json)
    print(format_summary(result))
    return 0


def write_summary(summary: dict[str, float | int | None], path: Path) -> None:
    """Write the summary as JSON (parents created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary, indent=2) + "\n")


def format_summary(result: RunResult) -> str:
    """A short human-readable table of a run (the errors of each arm for several)."""
    s = result.summary
    arms = s.get("arms") or {"": s}
    errors = [line for arm, values in arms.items() for line in _error_lines(values, arm)]
    return "\n".join(
        [
            *errors,
            f"limit violations   position {s['pos_limit_violations']}   velocity "
            f"{s['vel_limit_violations']}   failed solves {s['failures']}",
            f"self-collision     min distance {_mm(s, 'min_distance_m')}   penetrations {s['penetrations']}",
            f"tick time          median {s['tick_median_us']:.0f} µs   p99 {s['tick_p99_us']:.0f} µs   "
            f"over budget {result.stats.budget_misses}/{result.stats.ticks}",
            f"log                {result.log_path}",
        ]
    )


def _error_lines(s: dict, arm: str) -> list[str]:
    """The position and orientation error lines of one end effector's summary."""

    def mm(key: str) -> str:
        return _mm(s, key)

    def mrad(key: str) -> str:
        return "n/a" if s[key] is None else f"{s[key] * 1e3:8.4f} mrad"

    prefix = f"{arm} " if arm else ""
    return [
        f"{prefix + 'position error':<18} max {mm('pos_err_max_m')}   rms {mm('pos_err_rms_m')}   steady max "
        f"{mm('pos_err_steady_max_m')}",
        f"{prefix + 'orientation error':<18} max {mrad('ori_err_max_rad')} rms {mrad('ori_err_rms_rad')} "
        f"steady max {mrad('ori_err_steady_max_rad')}",
    ]


def _mm(s: dict, key: str) -> str:
    return "n/a" if s[key] is None else f"{s[key] * 1e3:8.4f} mm"
