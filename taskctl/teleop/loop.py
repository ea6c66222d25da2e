"""Fixed-rate loops with measured timestamps and a per-tick timing budget."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass
class LoopStats:
    """What a loop measured.

    Attributes:
        ticks: number of ticks run.
        budget_misses: ticks whose work took longer than the period.
        elapsed: loop time at the end [s] (wall clock for real time, virtual otherwise).
    """

    ticks: int = 0
    budget_misses: int = 0
    elapsed: float = 0.0

    @property
    def rate(self) -> float:
        """Achieved tick rate [Hz]."""
        return self.ticks / self.elapsed if self.elapsed > 0 else 0.0


class RateLoop:
    """Calls ``tick(t)`` at ``rate_hz`` until it returns False.

    ``t`` [s] is measured with ``time.monotonic`` from the first tick in real time; with ``realtime=False``
    the loop runs as fast as possible on a virtual clock ``t = k / rate_hz`` (headless replays, tests).
    Either way a tick whose work exceeds the period counts as a budget miss; a late real-time loop skips the
    deadlines it missed instead of bursting to catch up.
    """

    def __init__(self, rate_hz: float, realtime: bool = True) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be positive, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self.realtime = realtime
        self.stats = LoopStats()

    def run(self, tick: Callable[[float], bool]) -> LoopStats:
        """Run until ``tick`` returns False; returns the statistics."""
        stats = self.stats
        start = time.monotonic()
        deadline = start
        while True:
            t = time.monotonic() - start if self.realtime else stats.ticks * self.period
            began = time.perf_counter()
            keep_going = tick(t)
            stats.ticks += 1
            if time.perf_counter() - began > self.period:
                stats.budget_misses += 1
            stats.elapsed = time.monotonic() - start if self.realtime else stats.ticks * self.period
            if not keep_going:
                return stats
            if self.realtime:
                deadline += self.period
                now = time.monotonic()
                if now > deadline:
                    deadline += self.period * ((now - deadline) // self.period + 1)
                time.sleep(max(0.0, deadline - now))
