"""``taskctl bench track``: the scenarios × solvers tracking benchmark on the MuJoCo Baxter.

Runs every selected (scenario, solver) pair as one job, on this machine (``--engine local --jobs N``
processes) or as Ray tasks (``--engine ray [--address ADDR]``, see ``benchmarks.engine``), shows a progress
bar, prints the Markdown report and writes ``DIR/report.md``, ``DIR/results.json`` and one
``DIR/<scenario>.png`` per scenario (``--out DIR``, default ``out/bench``), plus ``--json PATH`` if given.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from rich.console import Console

from benchmarks import launch, scenarios, transitions
from benchmarks.plots import plot_all
from benchmarks.report import write
from benchmarks.runner import Job, solver_names
from taskctl.controller import DEFAULT_INTEGRATION, INTEGRATIONS
from taskctl.solvers import names as registry_names

DEFAULT_OUT = Path("out/bench")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    launch.add_selection_arguments(
        parser, f"all: {', '.join(scenarios.names())}", f"all: {', '.join(solver_names())}"
    )
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the JSON results here")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR", help="report and plot folder")
    launch.add_arguments(parser)
    launch.add_scenario_arguments(parser)
    parser.add_argument(
        "--integration", choices=INTEGRATIONS, default=DEFAULT_INTEGRATION,
        help=f"the controller's integration rule (default {DEFAULT_INTEGRATION})",
    )  # fmt: skip
    parser.add_argument(
        "--transitions", action="store_true",
        help="also measure the transitions section (always on when no --scenario is given)",
    )  # fmt: skip


def jobs_from(args: argparse.Namespace) -> list[Job]:
    """The jobs of the selection, longest first (``random-reach``) so that the pool stays busy."""
    options = launch.options_from(args)
    ordered = launch.reach_first(args.scenario or scenarios.names())
    return [
        Job(s, solver, args.kinematic, options, integration=args.integration)
        for s in ordered
        for solver in args.solver or solver_names()
    ]


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; 0 on success, 2 for bad arguments, 130 when interrupted (after writing what
    finished)."""
    console = Console(stderr=True)
    try:
        jobs = jobs_from(args)
        engine = launch.engine_from(args)
    except ValueError as exc:
        console.print(f"[red]error:[/red] {exc}")
        return 2
    started = time.perf_counter()
    grid = launch.run(jobs, engine, console, "bench track")
    results = grid.results
    meta = {
        "kinematic": args.kinematic,
        "integration": args.integration,
        "quick": args.quick,
        **launch.meta(grid, engine),
        "seed": args.seed,
        "dt_s": 0.01,
        "wall_time_s": round(time.perf_counter() - started, 1),
    }
    order = {name: index for index, name in enumerate(scenarios.names())}
    results.sort(key=lambda r: order[r.scenario])
    text = write(results, meta, args.out, args.json)
    if args.transitions or not args.scenario:
        text += _transitions(args, console)
    print(text, end="")
    for path in plot_all(results, args.out):
        console.print(f"wrote {path}")
    console.print(
        f"wrote {args.out / 'report.md'} and {args.out / 'results.json'} in {meta['wall_time_s']} s"
    )
    return launch.INTERRUPTED if grid.interrupted else 0


def _transitions(args: argparse.Namespace, console: Console) -> str:
    """Measure the transitions section for the selected registry solvers; append it to the report files."""
    chosen = [name for name in args.solver or solver_names() if name in registry_names()]
    console.print(f"transitions: {len(chosen)} solvers")
    text, records = transitions.section(chosen)
    with (args.out / "report.md").open("a") as report:
        report.write(text)
    for path in [args.out / "results.json", *([args.json] if args.json else [])]:
        data = json.loads(path.read_text())
        data["transitions"] = records
        path.write_text(json.dumps(data, indent=2))
    return text
