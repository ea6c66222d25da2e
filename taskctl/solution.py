"""What every solver returns, and the interface every solver implements."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np

from taskctl.stack import Stack
from taskctl.task import State


class Status(str, Enum):
    """Outcome of one solve."""

    OK = "ok"
    FAILED = "failed"


_OK = Status.OK  # (for the solve's hot path: an Enum member looked up on its class costs ~0.2 µs)


@dataclass
class LevelReport:
    """Per-level result of one solve.

    Attributes:
        residual: weighted squared task residual of the level at the returned qdot.
        slack: largest amount by which any row of the level was relaxed (0 when every row is met).
        active: number of inequality rows at a bound.
        status: the backend's outcome for this level.
        time_us: wall time spent on this level [µs].
    """

    residual: float
    slack: float
    active: int
    status: Status
    time_us: float


class ReportValues(Protocol):
    """The numbers behind one solve's level reports, evaluated when first asked for."""

    def of(self, level: int) -> tuple[float, float, int]:
        """``(residual, slack, active)`` of a level (see :class:`LevelReport`)."""
        ...


class LazyLevelReport(LevelReport):
    """A :class:`LevelReport` whose residual, slack and active rows come from ``values`` at the first access
    to any of them (most control loops never read them, so a solve does not pay for them)."""

    def __init__(self, values: ReportValues, level: int, time_us: float) -> None:
        self._values, self._level = values, level
        self.status, self.time_us = Status.OK, time_us

    @property
    def residual(self) -> float:
        """See LevelReport."""
        return self._values.of(self._level)[0]

    @property
    def slack(self) -> float:
        """See LevelReport."""
        return self._values.of(self._level)[1]

    @property
    def active(self) -> int:
        """See LevelReport."""
        return self._values.of(self._level)[2]


class LazyLevelReports(Sequence[LevelReport]):
    """One solve's :class:`LazyLevelReport` per level, made at the first access to any of them (a control loop
    that never reads the reports does not pay for building them).

    Args:
        values: the numbers behind the reports.
        times: each level's wall time [µs].
        failed_from: the first level whose status is ``Status.FAILED`` (None: every level is OK).
    """

    def __init__(self, values: ReportValues, times: list[float], failed_from: int | None = None) -> None:
        self._values, self._times, self._failed_from = values, times, failed_from
        self._reports: list[LevelReport] | None = None

    def _made(self) -> list[LevelReport]:
        if self._reports is None:
            self._reports = [LazyLevelReport(self._values, k, t) for k, t in enumerate(self._times)]
            for report in self._reports[self._failed_from :] if self._failed_from is not None else ():
                report.status = Status.FAILED
        return self._reports

    def __getitem__(self, index: int | slice) -> LevelReport | list[LevelReport]:  # type: ignore[override]
        return self._made()[index]

    def __len__(self) -> int:
        return len(self._times)

    def __repr__(self) -> str:
        return repr(self._made())


@dataclass
class Solution:
    """Joint velocity command of one tick and how it was obtained.

    Attributes:
        qdot: joint velocities [rad/s] (always finite; zeros when the solve failed).
        status: ``Status.OK`` or ``Status.FAILED``.
        solver: name of the solver that produced ``qdot`` (for a fallback chain: the one used).
        levels: one report per stack level (empty for solvers that do not work level by level); a sequence
            (a list, or reports made at the first access).
        time_us: total solve time [µs].
        message: why the solve failed, or extra information.
    """

    qdot: np.ndarray
    status: Status
    solver: str
    levels: Sequence[LevelReport] = field(default_factory=list)
    time_us: float = 0.0
    message: str = ""

    @property
    def ok(self) -> bool:
        """True when the solve succeeded and qdot is finite."""
        return self.status is _OK and math.isfinite(sum(self.qdot.tolist()))  # (a NaN or ±inf: not)

    @classmethod
    def failed(cls, n: int, solver: str, message: str, time_us: float = 0.0) -> Solution:
        """A failed solve: zero velocity, with the reason."""
        return cls(np.zeros(n), Status.FAILED, solver, [], time_us, message)


class Solver(ABC):
    """A velocity-level IK solver working on a Stack.

    ``solve`` never raises on numerical trouble: it returns a failed Solution instead."""

    name: str = "solver"

    def __init__(self, stack: Stack) -> None:
        self.stack = stack

    @abstractmethod
    def solve(self, state: State) -> Solution:
        """Joint velocities for this tick that respect the stack's hard limits."""

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget warm starts and history."""
