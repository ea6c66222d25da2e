"""Tracking summary: oracle values on hand-made runs, the steady window, limit counting."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from taskctl.metrics import (
    SELF_DISTANCE_KEYS,
    SUMMARY_KEYS,
    SelfDistance,
    limit_violations,
    steady_mask,
    summarize,
)


def _run(n: int = 301, dt: float = 0.01) -> dict:
    t = np.arange(n) * dt
    twist = np.zeros((n, 6))
    twist[(t >= 1.0) & (t < 2.0), 1] = 0.3  # one step up at 1 s, one step down at 2 s
    pos = np.zeros((n, 3))
    pos[:, 0] = 1e-3
    pos[(t >= 1.0) & (t < 1.2), 0] = 5e-3  # onset transient
    ori = np.full(n, 2e-4)
    q = np.zeros((n, 2))
    q[7, 1] = 1.5  # one sample above q_max
    qdot = np.zeros((n, 2))
    qdot[9:11, 0] = -2.5  # two samples faster than v_max
    return dict(
        t=t,
        pos_err=pos,
        ori_err=ori,
        ref_twist=twist,
        q=q,
        qdot=qdot,
        q_min=[-1, -1],
        q_max=[1, 1],
        v_max=[2, 2],
        tick_us=np.arange(1, 101, dtype=float),
        failures=3,
    )


def test_summary_values_match_hand_computation() -> None:
    s = summarize(**_run())
    assert tuple(s) == SUMMARY_KEYS
    assert s["pos_err_max_m"] == 5e-3
    n_big = 20
    assert np.isclose(s["pos_err_rms_m"], np.sqrt((n_big * 25e-6 + (301 - n_big) * 1e-6) / 301))
    assert np.isclose(s["ori_err_max_rad"], 2e-4) and np.isclose(s["ori_err_rms_rad"], 2e-4)
    assert s["pos_limit_violations"] == 1 and s["vel_limit_violations"] == 2 and s["failures"] == 3
    assert s["tick_median_us"] == 50.5 and np.isclose(s["tick_p99_us"], np.percentile(np.arange(1, 101), 99))
    assert s["pos_err_steady_max_m"] == 1e-3  # the onset transient is inside the excluded window


def test_steady_window_excludes_settle_after_start_and_each_step() -> None:
    run = _run()
    mask = steady_mask(run["t"], run["ref_twist"], settle=0.5)
    t = run["t"]
    excluded = (t < 0.5) | ((t >= 1.0) & (t < 1.5)) | ((t >= 2.0) & (t < 2.5))
    np.testing.assert_array_equal(mask, ~excluded)


def test_smooth_reference_has_no_steps() -> None:
    t = np.arange(500) * 0.01
    twist = np.zeros((500, 6))
    twist[:, 0] = 0.3 * np.sin(t)  # 0.3 m/s² at most
    assert steady_mask(t, twist, settle=0.5).sum() == np.count_nonzero(t >= 0.5)


def test_empty_steady_window_gives_none() -> None:
    run = _run(n=20)
    assert summarize(**run, settle=1.0)["pos_err_steady_max_m"] is None


def test_nan_samples_count_as_violations() -> None:
    assert limit_violations(np.array([[0.0, np.nan], [0.0, 0.0]]), [-1, -1], [1, 1]) == 1


@given(st.lists(st.floats(-3, 3), min_size=1, max_size=30))
def test_violations_count_exactly_the_outside_samples(values: list[float]) -> None:
    q = np.array(values)[:, None]
    assert limit_violations(q, [-1.0], [1.0]) == sum(abs(v) > 1.0 + 1e-9 for v in values)


def test_self_distance_keeps_the_smallest_and_counts_the_penetrations() -> None:
    stats = SelfDistance()
    assert stats.summary() == {"min_distance_m": None, "penetrations": 0}  # nothing within reach
    for distance in (np.inf, 0.03, -0.002, 0.01, -0.001, np.inf):
        stats.add(distance)
    assert stats.summary() == {"min_distance_m": -0.002, "penetrations": 2}
    assert tuple(stats.summary()) == SELF_DISTANCE_KEYS
