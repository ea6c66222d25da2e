"""The benchmark report: one result per (scenario, solver), written as JSON and as Markdown tables.

JSON: ``{"results": [{"scenario", "solver", <metric keys>…, "note"}], "meta": {…}}`` with metric keys in SI
units named by their unit (``pos_err_max_m``, ``tick_median_us``, …; see ``benchmarks.runner``). Markdown:
one table for the tracking scenarios and one for ``random-reach``, in display units (mm, mrad, ms, µs); the
best value of each scenario's position-error columns is in bold.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tasks.collision import SelfCollisionAvoidance

Value = float | int | str | None


@dataclass
class CaseResult:
    """The outcome of one (scenario, solver) job.

    Attributes:
        scenario, solver: names.
        metrics: metric key → value (SI units, None where undefined); empty for a skipped case.
        series: time series for the plots (``t``, ``pos_err``, ``ori_err`` for tracking runs; ``converge_s``
            and ``final_pos_err`` for random-reach), lists of floats.
        note: why the case was skipped, or a remark for the report.
        error: the exception that failed the job (``"<Type>: <message>"``), or "".
    """

    scenario: str
    solver: str
    metrics: dict[str, Value] = field(default_factory=dict)
    series: dict[str, list[float]] = field(default_factory=dict, repr=False)
    note: str = ""
    error: str = ""

    @property
    def skipped(self) -> bool:
        """True when the case did not run (its note or error says why)."""
        return not self.metrics

    def record(self) -> dict[str, Value]:
        """The flat JSON record of this result (``error`` only when the job failed)."""
        error = {"error": self.error} if self.error else {}
        return {"scenario": self.scenario, "solver": self.solver, **self.metrics, "note": self.note, **error}


@dataclass(frozen=True)
class Column:
    """A report column: header, metric key, scale to display units, decimals; ``best`` marks the minimum."""

    header: str
    key: str
    scale: float = 1.0
    digits: int = 2
    best: bool = False

    def cell(self, metrics: dict[str, Value], is_best: bool) -> str:
        """The formatted cell ("–" when the value is missing)."""
        value = metrics.get(self.key)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "–"
        if isinstance(value, str):
            return value
        text = f"{value * self.scale:.{self.digits}f}" if isinstance(value, float) else str(value)
        return f"**{text}**" if is_best else text


TRACKING_COLUMNS = (
    Column("pos max [mm]", "pos_err_max_m", 1e3, best=True),
    Column("pos RMS [mm]", "pos_err_rms_m", 1e3, best=True),
    Column("onset [mm]", "pos_err_onset_m", 1e3),
    Column("ori max [mrad]", "ori_err_max_rad", 1e3, best=True),
    Column("ori RMS [mrad]", "ori_err_rms_rad", 1e3, best=True),
    Column("lag [ms]", "lag_s", 1e3, 0),
    Column("q viol.", "pos_limit_violations"),
    Column("q̇ viol.", "vel_limit_violations"),
    Column("raw viol.", "raw_bound_violations"),
    Column("jerk RMS [rad/s³]", "jerk_rms_rad_s3", 1.0, 0),
    Column("fail.", "failures"),
    Column("fallb.", "fallbacks"),
    Column("tick med [µs]", "tick_median_us", 1.0, 0),
    Column("tick p99 [µs]", "tick_p99_us", 1.0, 0),
)

COLLISION_COLUMNS = (
    Column("penetrations", "penetrations"),
    Column("min dist [mm]", "min_distance_m", 1e3, 1),
    Column("free pos RMS [mm]", "pos_err_free_rms_m", 1e3, best=True),
    Column("free pos max [mm]", "pos_err_free_max_m", 1e3, best=True),
    Column("pos max [mm]", "pos_err_max_m", 1e3),
    Column("q viol.", "pos_limit_violations"),
    Column("fail.", "failures"),
    Column("tick med [µs]", "tick_median_us", 1.0, 0),
    Column("tick p99 [µs]", "tick_p99_us", 1.0, 0),
)
"""The ``self-collision`` scenario's table: the robot's distance to itself in the simulation (penetrations:
ticks below 0) and the position error where the reference is free."""

BIMANUAL_COLUMNS = (
    Column("left pos max [mm]", "left_pos_err_max_m", 1e3, best=True),
    Column("left pos RMS [mm]", "left_pos_err_rms_m", 1e3, best=True),
    Column("right pos max [mm]", "right_pos_err_max_m", 1e3, best=True),
    Column("right pos RMS [mm]", "right_pos_err_rms_m", 1e3, best=True),
    Column("left ori RMS [mrad]", "left_ori_err_rms_rad", 1e3, best=True),
    Column("right ori RMS [mrad]", "right_ori_err_rms_rad", 1e3, best=True),
    Column("min dist [mm]", "min_distance_m", 1e3, 1),
    Column("penetrations", "penetrations"),
    Column("q viol.", "pos_limit_violations"),
    Column("fail.", "failures"),
    Column("tick med [µs]", "tick_median_us", 1.0, 0),
    Column("tick p99 [µs]", "tick_p99_us", 1.0, 0),
)
"""The ``bimanual`` scenario's table: each gripper's tracking error and the robot's distance to itself."""

REACH_COLUMNS = (
    Column("success [%]", "success_rate", 100.0, 1),
    Column("1st attempt [%]", "first_attempt_rate", 100.0, 1),
    Column("attempts mean", "attempts_mean", 1.0, 2),
    Column("attempts max", "attempts_max"),
    Column("converge med [ms]", "converge_median_ms", 1.0, 2),
    Column("converge med [s sim]", "converge_median_s", 1.0, 2),
    Column("final err med [mm]", "final_pos_err_median_m", 1e3, 3),
    Column("q viol.", "pos_limit_violations"),
    Column("q̇ viol.", "vel_limit_violations"),
    Column("raw viol.", "raw_bound_violations"),
    Column("fail.", "failures"),
    Column("tick med [µs]", "tick_median_us", 1.0, 0),
    Column("tick p99 [µs]", "tick_p99_us", 1.0, 0),
)


def markdown(
    results: Sequence[CaseResult],
    reach_scenario: str = "random-reach",
    collision_scenario: str = "self-collision",
    bimanual_scenario: str = "bimanual",
) -> str:
    """The report as Markdown: tracking table, self-collision and reach tables, then the notes of skipped
    cases."""
    special = (reach_scenario, collision_scenario, bimanual_scenario)
    tracking = [r for r in results if r.scenario not in special and not r.skipped]
    collision = [r for r in results if r.scenario == collision_scenario and not r.skipped]
    reach = [r for r in results if r.scenario == reach_scenario and not r.skipped]
    bimanual = [r for r in results if r.scenario == bimanual_scenario and not r.skipped]
    parts = []
    if tracking:
        parts.append(
            _table(tracking, TRACKING_COLUMNS, lambda r: [r.scenario, r.solver], ["scenario", "solver"])
        )
    if collision:
        table = _table(collision, COLLISION_COLUMNS, lambda r: [r.solver], ["solver"])
        parts.append(f"{collision_scenario}\n\n{table}")
    if bimanual:
        table = _table(bimanual, BIMANUAL_COLUMNS, lambda r: [r.solver], ["solver"])
        parts.append(f"{bimanual_scenario}\n\n{table}")
    if reach:
        parts.append(f"{reach_scenario}\n\n" + _table(reach, REACH_COLUMNS, lambda r: [r.solver], ["solver"]))
    goals = Goals().check(results)
    if goals:
        parts.append("Goals:\n\n" + "\n".join(f"- {line}" for line in goals))
    notes = [f"- {r.scenario} × {r.solver}: {r.note}" for r in results if r.note]
    notes += [f"- {r.scenario} × {r.solver}: failed: {r.error}" for r in results if r.error]
    if notes:
        parts.append("Notes:\n\n" + "\n".join(notes))
    return "\n\n".join(parts) + "\n"


def _table(
    results: Sequence[CaseResult],
    columns: Sequence[Column],
    label: Callable[[CaseResult], list[str]],
    label_headers: list[str],
) -> str:
    best = _best_values(results, columns)
    header = "| " + " | ".join(label_headers + [c.header for c in columns]) + " |"
    rule = "|" + "|".join(["---"] * len(label_headers) + ["---:"] * len(columns)) + "|"
    rows = []
    for r in results:
        cells = [
            c.cell(r.metrics, c.best and r.metrics.get(c.key) == best.get((r.scenario, c.key)))
            for c in columns
        ]
        rows.append("| " + " | ".join(label(r) + cells) + " |")
    return "\n".join([header, rule, *rows])


def _best_values(results: Sequence[CaseResult], columns: Sequence[Column]) -> dict[tuple[str, str], Value]:
    """Per (scenario, key) the smallest value among the results, for the ``best`` columns."""
    best: dict[tuple[str, str], Value] = {}
    for column in (c for c in columns if c.best):
        for r in results:
            value = r.metrics.get(column.key)
            if isinstance(value, int | float):
                current = best.get((r.scenario, column.key))
                if current is None or value < current:
                    best[(r.scenario, column.key)] = value
    return best


@dataclass(frozen=True)
class Goals:
    """The suite's goals for one solver (default the HQP) against the others and the peer (mink).

    Attributes:
        solver: the solver under test; peer: the one whose tick time it must beat.
        reach: the reach scenario's name; success: the success rate it must reach there.
        collision: the self-collision scenario's name; security_distance: the smallest distance [m] the
            solver must keep there, in the simulation, with no penetration (d_s of the standard stack).
        bimanual: the two-arm scenario's name (the same distance goal: the arms never touch).
        error_key: the tracking error compared across solvers (its backend variants, ``<solver>-…``, are
            not counted as others).
    """

    solver: str = "hqp"
    peer: str = "mink"
    reach: str = "random-reach"
    success: float = 0.995
    error_key: str = "pos_err_rms_m"
    collision: str = "self-collision"
    security_distance: float = SelfCollisionAvoidance.security_distance
    bimanual: str = "bimanual"

    def check(self, results: Sequence[CaseResult]) -> list[str]:
        """One line per goal and scenario: ``PASS``/``MISS`` with the numbers behind it."""
        ran = [r for r in results if not r.skipped]
        lines = []
        for scenario in dict.fromkeys(r.scenario for r in ran):
            cases = {r.solver: r.metrics for r in ran if r.scenario == scenario}
            if self.solver not in cases:
                continue
            if scenario in (self.collision, self.bimanual):  # (going through the torso tracks best)
                lines.append(self._apart(scenario, cases[self.solver]))
            else:
                check = self._reach_success if scenario == self.reach else self._lowest_error
                lines.append(check(scenario, cases))
            if self.peer in cases:
                lines.append(self._faster(scenario, cases[self.solver], cases[self.peer]))
        lines.append(self._limits(ran))
        return lines

    def _limits(self, ran: Sequence[CaseResult]) -> str:
        """Violating ticks (position and velocity limits of the commands, hard bounds of the raw solver
        output) of the solver under test and its variants over every scenario; others' counts follow."""
        counts: dict[str, int] = {}
        for r in ran:
            keys = ("pos_limit_violations", "vel_limit_violations", "raw_bound_violations")
            counts[r.solver] = counts.get(r.solver, 0) + sum(int(r.metrics.get(key) or 0) for key in keys)
        mine = sum(count for solver, count in counts.items() if self._variant(solver))
        others = ", ".join(f"{s} {c}" for s, c in counts.items() if c and not self._variant(s))
        verdict = "PASS" if mine == 0 else "MISS"
        text = f"{verdict} limits: {self.solver} and its variants {mine} violating ticks in all scenarios"
        return text + (f" (others: {others})" if others else "")

    def _variant(self, name: str) -> bool:
        """The solver under test or one of its backend variants (``hqp``, ``hqp-proxqp``, …)."""
        return name == self.solver or name.startswith(f"{self.solver}-")

    def _apart(self, scenario: str, mine: dict[str, Value]) -> str:
        count, nearest = mine.get("penetrations"), mine.get("min_distance_m")
        kept = count == 0 and isinstance(nearest, int | float) and nearest >= self.security_distance
        text = "–" if not isinstance(nearest, int | float) else f"{nearest * 1e3:.1f} mm"
        return (
            f"{'PASS' if kept else 'MISS'} {scenario}: {self.solver} {count} penetrations, min distance "
            f"{text} (goal 0, ≥ {self.security_distance * 1e3:.0f} mm)"
        )

    def _reach_success(self, scenario: str, cases: dict[str, dict[str, Value]]) -> str:
        rate = cases[self.solver].get("success_rate")
        verdict = "PASS" if isinstance(rate, float) and rate >= self.success else "MISS"
        return f"{verdict} {scenario}: {self.solver} reaches {_percent(rate)} (goal ≥ {self.success:.1%})"

    def _lowest_error(self, scenario: str, cases: dict[str, dict[str, Value]]) -> str:
        mine = cases[self.solver].get(self.error_key)
        others = {s: m.get(self.error_key) for s, m in cases.items() if not self._variant(s)}
        others = {s: v for s, v in others.items() if isinstance(v, int | float)}
        if not isinstance(mine, int | float) or not others:
            return f"MISS {scenario}: no {self.error_key} to compare"
        best = min(others, key=others.__getitem__)
        verdict = "PASS" if mine <= others[best] else "MISS"
        return (
            f"{verdict} {scenario}: {self.solver} {self.error_key} {mine * 1e3:.3f} mm, "
            f"best other {best} {others[best] * 1e3:.3f} mm"
        )

    def _faster(self, scenario: str, mine: dict[str, Value], peer: dict[str, Value]) -> str:
        a, b = mine.get("tick_median_us"), peer.get("tick_median_us")
        if not (isinstance(a, int | float) and isinstance(b, int | float)):
            return f"MISS {scenario}: tick times missing"
        verdict = "PASS" if a < b else "MISS"
        return f"{verdict} {scenario}: tick median {self.solver} {a:.0f} µs vs {self.peer} {b:.0f} µs"


def _percent(value: Value) -> str:
    return f"{value:.1%}" if isinstance(value, float) else "–"


def to_json(results: Sequence[CaseResult], meta: dict[str, Value]) -> str:
    """The JSON document (see the module docstring); non-finite floats become null."""
    records = [{k: _finite(v) for k, v in r.record().items()} for r in results]
    return json.dumps({"results": records, "meta": meta}, indent=2)


def write(
    results: Sequence[CaseResult], meta: dict[str, Value], out_dir: Path | None, json_path: Path | None
) -> str:
    """Write ``out_dir/report.md`` (and ``out_dir/results.json``) and ``json_path`` when given; returns the
    Markdown text."""
    text = markdown(results)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "report.md").write_text(text)
        (out_dir / "results.json").write_text(to_json(results, meta))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(to_json(results, meta))
    return text


def _finite(value: Value) -> Value:
    return None if isinstance(value, float) and not math.isfinite(value) else value
