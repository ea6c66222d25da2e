"""``taskctl solvers``: list the registered solvers, one line each (the application layer: it registers the
``tasks`` package's solvers first)."""

from __future__ import annotations

import argparse

from taskctl.solvers.registry import describe


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--names``: print only the names (for scripts)."""
    parser.add_argument("--names", action="store_true", help="print only the solver names, one a line")


def run(args: argparse.Namespace) -> int:
    """Print the registry (with the solvers that the ``tasks`` package registers); returns 0."""
    import tasks  # noqa: F401 - the application layer: registers the iCAT variants

    descriptions = describe()
    width = max(map(len, descriptions))
    for name, description in descriptions.items():
        print(name if args.names else f"{name:<{width}}  {description}")
    return 0
