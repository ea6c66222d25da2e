"""``taskctl bench sweep``: the benchmark over a grid of stack and solver parameters.

Every combination of the ``--param NAME=v1,v2,…`` values (a full grid; unnamed parameters keep the
``tasks.standard.standard_stack`` defaults) is run on every selected scenario and solver, as one job each, on
either engine (see ``benchmarks.launch``). It writes ``DIR/points.csv`` and ``DIR/points.json`` (one record
per point: scenario, solver, the parameters, every metric, the error of a failed job) and one
``DIR/pareto-<scenario>.png`` (position RMS error against tick median, points that violate a limit or fail a
solve marked), and prints, per scenario and solver, the Pareto front of the clean points (no limit
violation, raw bound violation or failed solve): no other clean point is both more accurate and faster. Tick
times are wall-clock, so on a shared machine the front's time axis is noisy; the errors are exact.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import itertools
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - the backend is chosen first
from rich.console import Console  # noqa: E402

from benchmarks import launch, scenarios  # noqa: E402
from benchmarks.report import CaseResult, Value  # noqa: E402
from benchmarks.runner import SOLVER_PARAMS, Job, Params  # noqa: E402
from taskctl.backends import make_backend  # noqa: E402
from tasks.standard import standard_stack  # noqa: E402

DEFAULT_OUT = Path("out/sweep")
ERROR_KEY = "pos_err_rms_m"
TIME_KEY = "tick_median_us"
VIOLATION_KEYS = ("pos_limit_violations", "vel_limit_violations", "raw_bound_violations", "failures")


def _backend(text: str) -> str:
    make_backend(text)  # ValueError naming the backends for an unknown one
    return text


@dataclass(frozen=True)
class Parameter:
    """A sweepable parameter: how a value is parsed, its default, its meaning (units)."""

    parse: Callable[[str], Any]
    default: Any
    help: str


def _stack_default(name: str) -> Any:
    return inspect.signature(standard_stack).parameters[name].default


PARAMETERS: dict[str, Parameter] = {
    "damping": Parameter(float, _stack_default("damping"), "level damping [(rad/s)^-2]"),
    "singular_damping": Parameter(
        float, _stack_default("singular_damping"), "extra damping of near-singular directions [(rad/s)^-2]"
    ),
    "singular_threshold": Parameter(
        float, _stack_default("singular_threshold"), "singular value below which it applies [m/rad]"
    ),
    "tracking_gain": Parameter(float, _stack_default("tracking_gain"), "CLIK gain of the frame task [1/s]"),
    "margin": Parameter(float, _stack_default("margin"), "joint-limit band [rad]"),
    "limit_fraction": Parameter(
        float, _stack_default("limit_fraction"), "fraction of a limit distance per period"
    ),
    "posture_gain": Parameter(float, _stack_default("posture_gain"), "posture rate [1/s]"),
    "backend": Parameter(_backend, "daqp", "the HQP's QP backend (hqp solvers only)"),
}


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``NAME=v1,v2,…`` → (name, parsed values); ``ValueError`` naming the parameters otherwise."""
    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or name not in PARAMETERS:
        raise ValueError(f"--param takes NAME=v1,v2,… with NAME one of {', '.join(PARAMETERS)}; got {text!r}")
    try:
        parsed = [PARAMETERS[name].parse(v.strip()) for v in values.split(",") if v.strip()]
    except ValueError as exc:
        raise ValueError(f"--param {name}: {exc}") from None
    if not parsed:
        raise ValueError(f"--param {name} has no values")
    if any(isinstance(v, float) and not (math.isfinite(v) and v >= 0.0) for v in parsed):
        raise ValueError(f"--param {name}: values must be finite and ≥ 0, got {values}")
    return name, list(dict.fromkeys(parsed))


def grid(params: Sequence[tuple[str, list[Any]]]) -> list[Params]:
    """Every combination of the parameters' values (a later ``--param`` of the same name replaces one)."""
    axes = dict(params)
    return [tuple(zip(axes, values, strict=True)) for values in itertools.product(*axes.values())]


def is_default(point: Params) -> bool:
    """Every parameter of the point at its default."""
    return all(PARAMETERS[name].default == value for name, value in point)


def violates(metrics: dict[str, Value]) -> bool:
    """A limit violation (commands or raw solver output) or a failed solve."""
    return any(int(metrics.get(key) or 0) > 0 for key in VIOLATION_KEYS)


@dataclass(frozen=True)
class Point:
    """One job of the sweep and its result."""

    job: Job
    result: CaseResult

    @property
    def measured(self) -> bool:
        """Ran, with a finite error and tick time."""
        m = self.result.metrics
        return _number(m.get(ERROR_KEY)) and _number(m.get(TIME_KEY))

    @property
    def clean(self) -> bool:
        """Measured, without violations."""
        return self.measured and not violates(self.result.metrics)

    def value(self, name: str) -> Any:
        """The point's value of parameter ``name`` (its default when the point does not set it)."""
        return dict(self.job.params).get(name, PARAMETERS[name].default)

    def record(self, names: Sequence[str]) -> dict[str, Value]:
        """The flat record: scenario, solver, every swept parameter, every metric, note and error."""
        values = {name: self.value(name) for name in names}
        return {
            "scenario": self.job.scenario,
            "solver": self.job.solver,
            **values,
            "default": is_default(self.job.params),
            "violating": violates(self.result.metrics),
            **self.result.metrics,
            "note": self.result.note,
            "error": self.result.error,
        }


def _number(value: Value) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def pareto(points: Sequence[Point]) -> list[Point]:
    """The clean points that no other clean point beats on both error and tick time, by error."""
    clean = sorted(
        (p for p in points if p.clean),
        key=lambda p: (p.result.metrics[ERROR_KEY], p.result.metrics[TIME_KEY]),
    )
    front, fastest = [], math.inf
    for p in clean:
        if p.result.metrics[TIME_KEY] < fastest:
            front.append(p)
            fastest = p.result.metrics[TIME_KEY]
    return front


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    described = "; ".join(f"{name}: {p.help}, default {p.default}" for name, p in PARAMETERS.items())
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=V1,V2,...",
        help=f"a swept parameter and its values (repeatable; the grid is every combination). {described}",
    )  # fmt: skip
    launch.add_selection_arguments(parser, f"every tracking scenario: {', '.join(_tracking())}", "hqp")
    launch.add_arguments(parser)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR", help="output folder")
    launch.add_scenario_arguments(parser)


def _tracking() -> list[str]:
    return [name for name in scenarios.names() if name != scenarios.REACH]


def jobs_from(args: argparse.Namespace) -> tuple[dict[str, list[Any]], list[Job]]:
    """The swept parameters' values and the jobs (scenario × solver × point, the reach scenario first);
    ``ValueError`` for bad arguments."""
    params = [parse_param(text) for text in args.param]
    solvers = list(dict.fromkeys(args.solver or ["hqp"]))
    if any(name in SOLVER_PARAMS for name, _ in params):
        others = [s for s in solvers if not s.startswith("hqp")]
        if others:
            raise ValueError(f"backend applies to the hqp solvers only, not {', '.join(others)}")
    options = launch.options_from(args)
    chosen = launch.reach_first(args.scenario or _tracking())
    points = grid(params)
    jobs = [Job(s, solver, args.kinematic, options, p) for s in chosen for solver in solvers for p in points]
    return dict(params), jobs


def run(args: argparse.Namespace) -> int:
    """Run the sweep; 0 on success, 2 for bad arguments, 130 when interrupted (after writing what
    finished)."""
    console = Console(stderr=True)
    try:
        axes, jobs = jobs_from(args)
        engine = launch.engine_from(args)
    except ValueError as exc:
        console.print(f"[red]error:[/red] {exc}")
        return 2
    started = time.perf_counter()
    outcome = launch.run(jobs, engine, console, "bench sweep")
    names = list(axes)
    points = [Point(job, result) for job, result in zip(outcome.jobs, outcome.results, strict=True)]
    meta = {
        **launch.meta(outcome, engine),
        "params": axes,
        "kinematic": args.kinematic,
        "quick": args.quick,
        "seed": args.seed,
        "wall_time_s": round(time.perf_counter() - started, 1),
    }
    written = write(points, names, meta, args.out)
    print(summary(points, names), end="")
    console.print(f"wrote {', '.join(str(p) for p in written)} in {meta['wall_time_s']} s")
    return launch.INTERRUPTED if outcome.interrupted else 0


def write(points: Sequence[Point], names: Sequence[str], meta: dict[str, Any], out_dir: Path) -> list[Path]:
    """``points.csv``, ``points.json`` and one ``pareto-<scenario>.png`` per scenario in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    records = [p.record(names) for p in points]
    columns = list(dict.fromkeys(key for r in records for key in r))
    csv_path, json_path = out_dir / "points.csv", out_dir / "points.json"
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(records)
    finite = [
        {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in r.items()}
        for r in records
    ]
    json_path.write_text(json.dumps({"points": finite, "meta": meta}, indent=2))
    paths = [csv_path, json_path]
    for scenario in dict.fromkeys(p.job.scenario for p in points):
        paths.append(
            _pareto_plot(scenario, [p for p in points if p.job.scenario == scenario], names, out_dir)
        )
    return paths


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _label(point: Point, names: Sequence[str]) -> str:
    return " ".join(f"{name}={_text(point.value(name))}" for name in names)


def _xy(points: Sequence[Point]) -> tuple[list[float], list[float]]:
    """Tick medians [µs] and position RMS errors [mm] of the points."""
    return [p.result.metrics[TIME_KEY] for p in points], [p.result.metrics[ERROR_KEY] * 1e3 for p in points]


def _pareto_plot(scenario: str, points: Sequence[Point], names: Sequence[str], out_dir: Path) -> Path:
    figure, axis = plt.subplots(figsize=(8, 5.5))
    for k, solver in enumerate(dict.fromkeys(p.job.solver for p in points)):
        mine = [p for p in points if p.job.solver == solver and p.measured]
        color = f"C{k}"
        axis.scatter(*_xy([p for p in mine if p.clean]), s=18, color=color, label=solver)
        bad = [p for p in mine if not p.clean]
        if bad:
            axis.scatter(*_xy(bad), s=30, marker="x", color="red", label=f"{solver}: violating")
        front = pareto(mine)
        if front:
            axis.plot(*_xy(front), color=color, lw=1, label=f"{solver}: Pareto front")
        default = [p for p in mine if is_default(p.job.params)]
        if default:
            axis.scatter(
                *_xy(default), s=140, marker="*", color="black", zorder=5, label=f"{solver}: defaults"
            )
    axis.set_xlabel("tick median [µs] (wall clock)")
    axis.set_ylabel("position RMS error [mm]")
    axis.set_yscale("log")
    axis.set_title(f"{scenario}: sweep of {', '.join(names) or 'the defaults'}")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    path = out_dir / f"pareto-{scenario}.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def summary(points: Sequence[Point], names: Sequence[str]) -> str:
    """Per scenario and solver (Markdown): the Pareto front, the points that differ from the defaults in one
    parameter at most (each parameter's effect alone), where the defaults rank, and the failures."""
    parts = []
    for scenario, solver in dict.fromkeys((p.job.scenario, p.job.solver) for p in points):
        mine = [p for p in points if (p.job.scenario, p.job.solver) == (scenario, solver)]
        clean = [p for p in mine if p.clean]
        near = [p for p in mine if sum(p.value(n) != PARAMETERS[n].default for n in names) <= 1]
        lines = [f"{scenario} × {solver}: {len(mine)} points, {len(clean)} clean", ""]
        lines += [
            "Pareto front (pos RMS vs tick median, clean points):",
            "",
            *_table(pareto(mine), names),
            "",
        ]
        if len(near) > 1:
            lines += ["One parameter at a time around the defaults:", "", *_table(near, names), ""]
        lines.append(_defaults_line(mine, clean))
        lines += [f"- failed {_label(p, names)}: {p.result.error}" for p in mine if p.result.error]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


COLUMNS = (  # header, metric key, scale to display units, decimals
    ("pos RMS [mm]", ERROR_KEY, 1e3, 3),
    ("pos max [mm]", "pos_err_max_m", 1e3, 2),
    ("jerk RMS [rad/s³]", "jerk_rms_rad_s3", 1.0, 0),
    ("tick med [µs]", TIME_KEY, 1.0, 0),
)


def _table(points: Sequence[Point], names: Sequence[str]) -> list[str]:
    """Markdown rows: the parameters, ``COLUMNS``, clean or violating, default or not."""
    header = [*names, *(c[0] for c in COLUMNS), "clean", "default"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---:"] * len(header)) + "|"]
    for p in points:
        cells = [_text(p.value(n)) for n in names]
        cells += [_scaled(p.result.metrics, key, scale, digits) for _, key, scale, digits in COLUMNS]
        cells += ["yes" if p.clean else "no", "yes" if is_default(p.job.params) else ""]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _scaled(metrics: dict[str, Value], key: str, scale: float, digits: int) -> str:
    value = metrics.get(key)
    return f"{value * scale:.{digits}f}" if _number(value) else "–"


def _defaults_line(mine: Sequence[Point], clean: Sequence[Point]) -> str:
    default = next((p for p in mine if is_default(p.job.params)), None)
    if default is None:
        return "The defaults are not in this grid."
    if not default.clean:
        return "The defaults violate a limit or fail here."
    rms = default.result.metrics[ERROR_KEY]
    rank = 1 + sum(p.result.metrics[ERROR_KEY] < rms for p in clean)
    best = min(p.result.metrics[ERROR_KEY] for p in clean)
    return (
        f"The defaults: pos RMS {rms * 1e3:.3f} mm, rank {rank} of {len(clean)} clean points "
        f"(best {best * 1e3:.3f} mm)."
    )
