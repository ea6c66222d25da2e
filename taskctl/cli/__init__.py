"""The ``taskctl`` command line. Each subcommand lives in the module that owns it and exposes
``add_arguments(parser)`` and ``run(args) -> int``; this file only wires them up (imports are lazy so that
``taskctl --help`` stays fast)."""

from __future__ import annotations

import argparse
import importlib
import math
import re
import sys
from typing import Any

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
NEGATIVE_VALUE = re.compile(rf"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:(?:\s*,\s*|\s+){_NUMBER})*$")
"""A command-line word that is a value, not an option: a negative number, or a list of numbers whose first is
negative (``-0.2,-0.3,0,1.5``)."""

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "model": ("robots.baxter.summary", "print the Baxter model summary and render a PNG of it"),
    "demo": ("taskctl.teleop.demo", "replay the half-circle on the MuJoCo Baxter: log, plots, summary"),
    "track": ("taskctl.teleop.track", "track a reference CSV headless and write a log and a JSON summary"),
    "teleop": ("taskctl.teleop.prompt", "run the interactive teleoperation session"),
    "log": ("taskctl.teleop.logplot", "work with joint logs (log plot LOG.csv)"),
    "solvers": ("taskctl.cli.solvers", "list the solvers of the registry"),
    "estimate": ("estimators.cli", "run an orientation/translation estimator over an IMU recording"),
}
BENCH: dict[str, tuple[str, str]] = {
    "tick": ("benchmarks.tick", "time one control tick of the standard stack for every backend, and mink"),
    "track": ("benchmarks.track", "scenarios x solvers tracking benchmark on the MuJoCo Baxter"),
    "sweep": ("benchmarks.sweep", "the tracking benchmark over a grid of stack and solver parameters"),
    "estimate": ("benchmarks.estimate", "orientation and translation accuracy on BROAD trials"),
    "phone": ("benchmarks.phone", "live phone path on loopback: page-to-command latency, loss, server CPU"),
}


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that reads ``--opt -0.2,-0.3`` as the option's value as written (plain argparse
    takes any word that starts with ``-`` and is not one negative number for an option). Subparsers inherit
    it. It sets argparse's negative-number pattern, an attribute argparse documents only by behaviour."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_VALUE


def numbers(text: str) -> tuple[float, ...]:
    """The argparse ``type`` of every option that takes a list of numbers: finite values separated by commas
    and/or spaces, negative ones as written (``--q0 -0.2,-0.3,0``)."""
    words = text.replace(",", " ").split()
    try:
        values = tuple(float(w) for w in words)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers separated by commas, got {text!r}")
    return values


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The argument parser; only the selected subcommand's module is imported."""
    parser = Parser(prog="taskctl", description="QP task-priority control of robot arms.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = [a for a in argv if not a.startswith("-")]
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        if chosen[:1] == [name]:
            importlib.import_module(module).add_arguments(p)
    bench = sub.add_parser("bench", help="benchmarks: tick, track, sweep, estimate", description="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCH")
    for name, (module, help_text) in BENCH.items():
        p = bench_sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        if chosen[:2] == ["bench", name]:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``taskctl`` console script; returns the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    module = getattr(args, "_module", None)
    if module is None:
        parser.print_help()
        return 2
    return int(importlib.import_module(module).run(args) or 0)
