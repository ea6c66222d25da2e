"""Fixed-rate loop: virtual and real-time clocks, budget misses, no catch-up bursts after a late tick."""

from __future__ import annotations

import time

import numpy as np
import pytest

from taskctl.teleop.loop import RateLoop


def test_virtual_clock_counts_ticks_and_budget_misses() -> None:
    seen: list[float] = []

    def tick(t: float) -> bool:
        seen.append(t)
        if len(seen) == 3:
            time.sleep(0.03)  # longer than the 10 ms period
        return len(seen) < 10

    stats = RateLoop(100.0, realtime=False).run(tick)
    np.testing.assert_allclose(seen, np.arange(10) * 0.01)
    assert stats.ticks == 10 and stats.budget_misses == 1
    assert stats.elapsed == pytest.approx(0.1) and stats.rate == pytest.approx(100.0)


def test_real_time_clock_is_measured_and_skips_missed_deadlines() -> None:
    seen: list[float] = []

    def tick(t: float) -> bool:
        seen.append(t)
        if len(seen) == 5:
            time.sleep(0.055)  # misses five deadlines
        return len(seen) < 20

    stats = RateLoop(100.0, realtime=True).run(tick)
    gaps = np.diff(seen)
    assert np.all(gaps > 0)
    assert seen[-1] >= 0.19 - 1e-3  # it sleeps to each deadline, so it cannot run fast
    assert gaps[4] >= 0.055  # the late tick's gap is measured, not assumed
    assert gaps[5] >= 0.002  # and the loop waits for the next deadline instead of bursting
    assert stats.budget_misses >= 1


def test_rate_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        RateLoop(0.0)
