"""Running a grid of jobs from the command line (``bench track``, ``bench sweep``): the engine options, and a
progress bar with jobs done/total, elapsed time and ETA, and one line per failed job."""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from benchmarks import engine, scenarios
from benchmarks.report import CaseResult, Value
from benchmarks.runner import Grid, Job, run_grid, solver_names
from benchmarks.scenarios import ScenarioOptions

INTERRUPTED = 130
"""Exit code of a run cancelled with Ctrl-C (128 + SIGINT), after writing what finished."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The engine options: ``--engine``, ``--jobs``, ``--address``, ``--retries``."""
    parser.add_argument(
        "--engine", choices=engine.ENGINES, default="local",
        help="local: this machine's processes (default); ray: one Ray task per job part",
    )  # fmt: skip
    parser.add_argument(
        "--jobs", type=int, metavar="N",
        help="local: parallel processes (default 1); ray without --address: CPUs of the local instance "
        "(default all)",
    )  # fmt: skip
    parser.add_argument(
        "--address", metavar="ADDR",
        help="ray: the cluster's address (host:port, or auto for the one ray start runs here); "
        "default a local instance",
    )  # fmt: skip
    parser.add_argument(
        "--retries", type=int, default=engine.DEFAULT_RETRIES, metavar="N",
        help=f"resubmissions of a part whose worker died (default {engine.DEFAULT_RETRIES})",
    )  # fmt: skip


def add_selection_arguments(
    parser: argparse.ArgumentParser, scenarios_by_default: str, solvers_by_default: str
) -> None:
    """``--scenario NAME`` and ``--solver NAME`` (repeatable), whose defaults the help describes."""
    parser.add_argument(
        "--scenario", action="append", choices=scenarios.names(), metavar="NAME",
        help=f"scenario to run (repeatable; default {scenarios_by_default})",
    )  # fmt: skip
    parser.add_argument(
        "--solver", action="append", choices=solver_names(), metavar="NAME",
        help=f"solver to run (repeatable; default {solvers_by_default})",
    )  # fmt: skip


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The scenario options: ``--quick``, ``--kinematic``, ``--reach-count``, ``--seed``, ``--data``."""
    parser.add_argument("--quick", action="store_true", help="smaller variants (40 random-reach goals, …)")
    parser.add_argument("--kinematic", action="store_true", help="kinematic simulation instead of physics")
    parser.add_argument("--reach-count", type=int, metavar="N", help="random-reach goals (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random-reach draws (default 0)")
    parser.add_argument(
        "--data", type=Path, default=scenarios.DEFAULT_DATA_DIR, metavar="DIR",
        help="shared data folder (for the phone scenario)",
    )  # fmt: skip


def options_from(args: argparse.Namespace) -> ScenarioOptions:
    """The scenario options of the arguments; ``ValueError`` for bad ones."""
    if args.reach_count is not None and args.reach_count < 1:
        raise ValueError(f"--reach-count must be at least 1, got {args.reach_count}")
    return ScenarioOptions(args.quick, args.reach_count, args.seed, str(args.data))


def reach_first(names: Iterable[str]) -> list[str]:
    """The scenario names without repeats, ``random-reach`` (the longest jobs) first so that the workers
    stay busy to the end."""
    return sorted(dict.fromkeys(names), key=lambda name: name != scenarios.REACH)


def engine_from(args: argparse.Namespace) -> engine.Engine:
    """The engine of the options; ``ValueError`` for bad ones."""
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    return engine.make(args.engine, args.jobs, args.address, args.retries)


def meta(grid: Grid, chosen: engine.Engine) -> dict[str, Value]:
    """The run's engine facts for the JSON ``meta``: engine, workers, retries, failed jobs, interrupted."""
    return {
        "engine": chosen.name,
        "workers": chosen.workers,
        "retries": grid.retries,
        "failed_jobs": grid.errors,
        "interrupted": grid.interrupted,
    }


def run(jobs: Sequence[Job], chosen: engine.Engine, console: Console, title: str) -> Grid:
    """Run the grid on ``chosen`` under a progress bar; each failed job prints one line as it fails."""
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=True) as progress:
        bar = progress.add_task(title, total=len(jobs))

        def done(result: CaseResult) -> None:
            if result.error:
                progress.console.print(
                    f"[red]failed[/red] {result.scenario} × {result.solver}: {result.error}"
                )
            progress.update(bar, advance=1, description=f"{title}: {result.scenario} × {result.solver}")

        grid = run_grid(jobs, chosen, done)
    if grid.interrupted:
        console.print(f"[yellow]interrupted:[/yellow] {len(grid.results)} of {len(jobs)} jobs finished")
    if grid.retries:
        console.print(f"{grid.retries} parts were resubmitted after their worker died")
    return grid
