"""Plots: one PNG per scenario with series, error curves or the cumulative success curve."""

from __future__ import annotations

import numpy as np
from matplotlib import image

from benchmarks.plots import plot_all
from benchmarks.report import CaseResult


def test_one_png_per_scenario_with_series(tmp_path) -> None:
    t = np.arange(0.0, 2.0, 0.01)
    results = [
        CaseResult(
            "figure8",
            solver,
            {"pos_err_max_m": 1.0},
            {"t": list(t), "pos_err": list(k * t), "ori_err": list(0.5 * k * t)},
        )
        for k, solver in ((1e-3, "hqp"), (2e-3, "mink"))
    ]
    results.append(
        CaseResult(
            "random-reach", "hqp", {"success_rate": 0.5}, {"converge_s": [0.4, float("inf"), 1.2, 0.8]}
        )
    )
    results.append(CaseResult("phone", "hqp", note="skipped"))
    paths = plot_all(results, tmp_path)
    assert sorted(p.name for p in paths) == ["figure8.png", "random-reach.png"]
    for path in paths:
        pixels = image.imread(path)
        assert pixels.shape[0] > 300 and pixels.shape[1] > 500
        assert pixels.std() > 0.01  # something was drawn
