"""Per-scenario PNG plots: position and orientation error over time for every solver (log scale), and for
``random-reach`` the fraction of goals reached within a time (a cumulative success curve)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - the backend is chosen first
import numpy as np  # noqa: E402

from benchmarks.report import CaseResult  # noqa: E402

FLOOR = 1e-7  # plotted errors are clipped here so that a log axis can show exact zeros


def plot_all(results: Sequence[CaseResult], out_dir: Path) -> list[Path]:
    """One PNG per scenario in ``out_dir`` (``<scenario>.png``); returns the written paths."""
    by_scenario: dict[str, list[CaseResult]] = defaultdict(list)
    for r in results:
        if r.series:
            by_scenario[r.scenario].append(r)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for scenario, cases in by_scenario.items():
        path = out_dir / f"{scenario}.png"
        figure = (
            _reach_figure(scenario, cases)
            if "converge_s" in cases[0].series
            else _error_figure(scenario, cases)
        )
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths


def _error_figure(scenario: str, cases: Sequence[CaseResult]) -> plt.Figure:
    figure, (pos_ax, ori_ax) = plt.subplots(2, 1, sharex=True, figsize=(9, 6), constrained_layout=True)
    for index, case in enumerate(cases):
        style = _style(index)
        t = np.asarray(case.series["t"])
        pos_ax.semilogy(
            t, np.maximum(np.asarray(case.series["pos_err"]) * 1e3, FLOOR * 1e3), label=case.solver, **style
        )
        ori_ax.semilogy(
            t, np.maximum(np.asarray(case.series["ori_err"]) * 1e3, FLOOR * 1e3), label=case.solver, **style
        )
    pos_ax.set_ylabel("position error [mm]")
    ori_ax.set_ylabel("orientation error [mrad]")
    ori_ax.set_xlabel("time [s]")
    pos_ax.set_title(f"{scenario}: tracking error on the simulated robot")
    for ax in (pos_ax, ori_ax):
        ax.grid(True, which="both", alpha=0.3)
    pos_ax.legend(ncol=min(len(cases), 4), fontsize="small")
    return figure


def _style(index: int) -> dict[str, str]:
    """Distinct colour and line style for up to 40 solvers (the 10 tab10 colours × 4 dash styles)."""
    return {"color": f"C{index % 10}", "linestyle": ("-", "--", ":", "-.")[index // 10 % 4]}


def _reach_figure(scenario: str, cases: Sequence[CaseResult]) -> plt.Figure:
    figure, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for index, case in enumerate(cases):
        times = np.sort(np.asarray(case.series["converge_s"], dtype=float))
        reached = times[np.isfinite(times)]
        fraction = np.arange(1, len(reached) + 1) / len(times)
        ax.step(reached, fraction * 100.0, where="post", label=case.solver, **_style(index))
    ax.set_xlabel("simulated time to converge (≤ 1 mm, ≤ 1 mrad) [s]")
    ax.set_ylabel("goals reached [%]")
    ax.set_title(f"{scenario}: cumulative success")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return figure
