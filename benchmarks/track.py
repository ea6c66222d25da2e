"""``taskctl bench track``: the scenarios × solvers tracking benchmark on the MuJoCo Baxter.

Runs every selected (scenario, solver) pair as one job (``--jobs N`` processes), shows a progress bar, prints
the Markdown report and writes ``DIR/report.md``, ``DIR/results.json`` and one ``DIR/<scenario>.png`` per
scenario (``--out DIR``, default ``out/bench``), plus ``--json PATH`` if given.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from benchmarks import scenarios, transitions
from benchmarks.plots import plot_all
from benchmarks.report import CaseResult, write
from benchmarks.runner import Job, run_all, solver_names
from benchmarks.scenarios import ScenarioOptions
from taskctl.solvers import names as registry_names

DEFAULT_OUT = Path("out/bench")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    parser.add_argument(
        "--scenario", action="append", choices=scenarios.names(), metavar="NAME",
        help=f"scenario to run (repeatable; default all: {', '.join(scenarios.names())})",
    )  # fmt: skip
    parser.add_argument(
        "--solver", action="append", choices=solver_names(), metavar="NAME",
        help=f"solver to run (repeatable; default all: {', '.join(solver_names())})",
    )  # fmt: skip
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the JSON results here")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR", help="report and plot folder")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="parallel processes (default 1)")
    parser.add_argument("--quick", action="store_true", help="smaller variants (40 random-reach goals, …)")
    parser.add_argument("--kinematic", action="store_true", help="kinematic simulation instead of physics")
    parser.add_argument("--reach-count", type=int, metavar="N", help="random-reach goals (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random-reach draws (default 0)")
    parser.add_argument(
        "--transitions", action="store_true",
        help="also measure the transitions section (always on when no --scenario is given)",
    )  # fmt: skip
    parser.add_argument(
        "--data", type=Path, default=scenarios.DEFAULT_DATA_DIR, metavar="DIR",
        help="shared data folder (for the phone scenario)",
    )  # fmt: skip


def jobs_from(args: argparse.Namespace) -> list[Job]:
    """The jobs of the selection, longest first (``random-reach``) so that the pool stays busy."""
    if args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    if args.reach_count is not None and args.reach_count < 1:
        raise ValueError(f"--reach-count must be at least 1, got {args.reach_count}")
    options = ScenarioOptions(args.quick, args.reach_count, args.seed, str(args.data))
    chosen = args.scenario or scenarios.names()
    ordered = sorted(dict.fromkeys(chosen), key=lambda name: name != scenarios.REACH)
    return [
        Job(s, solver, args.kinematic, options) for s in ordered for solver in args.solver or solver_names()
    ]


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; 0 on success, 2 for bad arguments."""
    console = Console(stderr=True)
    try:
        jobs = jobs_from(args)
    except ValueError as exc:
        console.print(f"[red]error:[/red] {exc}")
        return 2
    started = time.perf_counter()
    results = _run_with_progress(jobs, args.jobs, console)
    meta = {
        "kinematic": args.kinematic,
        "quick": args.quick,
        "jobs": args.jobs,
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
    return 0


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


def _run_with_progress(jobs: list[Job], workers: int, console: Console) -> list[CaseResult]:
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as progress:
        bar = progress.add_task("bench track", total=len(jobs))

        def done(result: CaseResult) -> None:
            progress.update(bar, advance=1, description=f"{result.scenario} × {result.solver}")

        return run_all(jobs, workers, done)
