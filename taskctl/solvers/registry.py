"""The solver registry: every solver of the project by name, built on a given stack.

``make(name, stack, **options)`` builds one (options go to the solver's constructor), ``names()`` lists them
and ``describe()`` describes each in one line. The HQP entries import ``taskctl.hqp`` only when built.

Solvers defined above the core add themselves with :func:`register`: the four 2020 iCAT variants are stack
recipes of the ``tasks`` package (:mod:`tasks.variants`), registered when ``tasks`` is imported.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from taskctl.solution import Solver
from taskctl.solvers.analytic import Analytic6Dof
from taskctl.solvers.icat import ICAT
from taskctl.solvers.jtranspose import JacobianTranspose
from taskctl.solvers.weighter import Weighter
from taskctl.stack import Stack

#: The 2020 weighter's preference order (CLIK1 + minimum velocity, analytic, Jacobian transpose).
DEFAULT_CHAIN = ("icat-ik1-minvel", "analytic6", "jtranspose")


@dataclass(frozen=True)
class Entry:
    """A registered solver: its one-line description and how to build it on a stack."""

    description: str
    build: Callable[..., Solver]


def _hqp(stack: Stack, backend: str, **options: Any) -> Solver:
    from taskctl.hqp import HQP

    solver = HQP(stack, backend=backend, **options)
    solver.name = "hqp" if backend == "daqp" else f"hqp-{backend}"
    return solver


def _weighter(stack: Stack, chain: Sequence[str] = DEFAULT_CHAIN) -> Solver:
    if "weighter" in chain:
        raise ValueError("a weighter cannot chain itself")
    return Weighter(stack, [make(name, stack) for name in chain])


_ENTRIES: dict[str, Entry] = {
    "hqp": Entry("strict hierarchical QP, daqp backend", partial(_hqp, backend="daqp")),
    "hqp-proxqp": Entry("strict hierarchical QP, proxqp backend", partial(_hqp, backend="proxqp")),
    "hqp-osqp": Entry("strict hierarchical QP, osqp backend", partial(_hqp, backend="osqp")),
    "icat": Entry("iCAT regularized task-priority pseudo-inverse on the stack's levels as they are", ICAT),
    "analytic6": Entry("damped inverse of the 6x6 Jacobian with the elbow roll e0 locked", Analytic6Dof),
    "jtranspose": Entry("Jacobian transpose, Buss's optimal step (or 2020 norm gains)", JacobianTranspose),
    "weighter": Entry(f"fallback chain, first valid of {', '.join(DEFAULT_CHAIN)}", _weighter),
}


def register(name: str, description: str, build: Callable[..., Solver]) -> None:
    """Add (or replace) the solver ``name``: ``build(stack, **options)`` makes it; ``description`` is one
    line."""
    _ENTRIES[name] = Entry(description, build)


def names() -> list[str]:
    """Every registered solver name, in registry order."""
    return list(_ENTRIES)


def describe() -> dict[str, str]:
    """``{name: one-line description}`` of every registered solver."""
    return {name: entry.description for name, entry in _ENTRIES.items()}


def make(name: str, stack: Stack, **options: Any) -> Solver:
    """Build the solver called ``name`` on ``stack``; ``options`` go to its constructor.

    Raises:
        ValueError: for an unknown name (the message lists the registered ones).
    """
    entry = _ENTRIES.get(name)
    if entry is None:
        hint = " (importing tasks registers the icat-ik* variants)" if name.startswith("icat-") else ""
        raise ValueError(f"unknown solver {name!r}; registered solvers: {', '.join(_ENTRIES)}{hint}")
    return entry.build(stack, **options)
