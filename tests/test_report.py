"""Report writer: Markdown tables (display units, best values in bold, notes) and the JSON document."""

from __future__ import annotations

import json

from benchmarks.report import CaseResult, Goals, markdown, to_json, write


def _case(scenario: str, solver: str, pos_max: float, **extra) -> CaseResult:
    metrics = {"pos_err_max_m": pos_max, "pos_err_rms_m": pos_max / 2, "tick_median_us": 41.6, "failures": 0}
    return CaseResult(scenario, solver, {**metrics, **extra})


RESULTS = [
    _case("figure8", "hqp", 0.0012),
    _case("figure8", "mink", 0.0034, lag_s=0.02),
    _case("retract", "hqp", 0.004),
    _case("retract", "mink", 0.002, ori_err_max_rad=float("nan")),
    CaseResult(
        "random-reach",
        "hqp",
        {"success_rate": 0.998, "converge_median_ms": 12.345, "pos_limit_violations": 0},
    ),
    CaseResult(
        "phone", "hqp", note="data absent: ../shared/data/broad/10_undisturbed_slow_translation_A.hdf5"
    ),
]


def test_markdown_has_one_row_per_case_in_display_units() -> None:
    text = markdown(RESULTS)
    lines = text.splitlines()
    assert lines[0].startswith("| scenario | solver | pos max [mm] |")
    row = next(line for line in lines if line.startswith("| figure8 | mink |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "3.40" and cells[3] == "1.70"  # mm
    assert "20" in cells  # lag in ms
    assert "42" in cells  # tick median µs, no decimals
    assert "| random-reach |" not in text
    reach_row = next(line for line in lines if line.startswith("| hqp | 99.8 |"))
    assert "12.35" in reach_row


def test_best_value_per_scenario_is_bold() -> None:
    text = markdown(RESULTS)
    assert "| figure8 | hqp | **1.20** | **0.60** |" in text
    assert "| retract | mink | **2.00** | **1.00** |" in text
    assert "| retract | hqp | 4.00 | 2.00 |" in text


def test_missing_and_nan_values_show_a_dash_and_notes_list_skips() -> None:
    text = markdown(RESULTS)
    row = next(line for line in text.splitlines() if line.startswith("| retract | mink |"))
    assert "–" in row
    assert "- phone × hqp: data absent" in text


def test_json_document_is_flat_and_finite() -> None:
    document = json.loads(to_json(RESULTS, {"jobs": 2}))
    records = document["results"]
    assert document["meta"] == {"jobs": 2}
    assert [r["scenario"] for r in records][:2] == ["figure8", "figure8"]
    assert records[3]["ori_err_max_rad"] is None
    assert records[4]["success_rate"] == 0.998
    assert records[5]["note"].startswith("data absent") and "pos_err_max_m" not in records[5]


def test_write_creates_the_files(tmp_path) -> None:
    text = write(RESULTS, {"quick": True}, tmp_path / "out", tmp_path / "nested" / "r.json")
    assert (tmp_path / "out" / "report.md").read_text() == text
    assert json.loads((tmp_path / "out" / "results.json").read_text())["meta"] == {"quick": True}
    assert json.loads((tmp_path / "nested" / "r.json").read_text())["results"][0]["solver"] == "hqp"


def test_goals_compare_the_hqp_with_the_others_and_mink() -> None:
    results = [
        CaseResult(
            "figure8", "hqp", {"pos_err_rms_m": 0.001, "tick_median_us": 40.0, "pos_limit_violations": 0}
        ),
        CaseResult(
            "figure8", "mink", {"pos_err_rms_m": 0.002, "tick_median_us": 90.0, "vel_limit_violations": 0}
        ),
        CaseResult(
            "retract", "hqp", {"pos_err_rms_m": 0.004, "tick_median_us": 95.0, "raw_bound_violations": 2}
        ),
        CaseResult(
            "retract", "mink", {"pos_err_rms_m": 0.002, "tick_median_us": 90.0, "raw_bound_violations": 3}
        ),
        CaseResult("random-reach", "hqp", {"success_rate": 0.9, "tick_median_us": 40.0}),
        CaseResult("phone", "hqp", note="skipped"),
    ]
    lines = Goals().check(results)
    assert lines == [
        "PASS figure8: hqp pos_err_rms_m 1.000 mm, best other mink 2.000 mm",
        "PASS figure8: tick median hqp 40 µs vs mink 90 µs",
        "MISS retract: hqp pos_err_rms_m 4.000 mm, best other mink 2.000 mm",
        "MISS retract: tick median hqp 95 µs vs mink 90 µs",
        "MISS random-reach: hqp reaches 90.0% (goal ≥ 99.5%)",
        "MISS limits: hqp and its variants 2 violating ticks in all scenarios (others: mink 3)",
    ]
    clean = [r for r in results if r.scenario != "retract"]
    assert Goals().check(clean)[-1] == "PASS limits: hqp and its variants 0 violating ticks in all scenarios"
    assert "- MISS retract: tick median" in markdown(results)


def test_self_collision_has_its_table_and_goal() -> None:
    def case(solver: str, penetrations: int, nearest: float) -> CaseResult:
        metrics = {"penetrations": penetrations, "min_distance_m": nearest, "pos_err_free_rms_m": 0.002}
        return CaseResult("self-collision", solver, {**metrics, "tick_median_us": 50.0})

    results = [case("hqp", 0, 0.0101), case("jtranspose", 12, -0.03)]
    text = markdown(results)
    assert "self-collision\n\n| solver | penetrations | min dist [mm] |" in text
    assert "| jtranspose | 12 | -30.0 |" in text
    assert Goals().check(results)[0] == (
        "PASS self-collision: hqp 0 penetrations, min distance 10.1 mm (goal 0, ≥ 10 mm)"
    )
    assert Goals().check([case("hqp", 0, 0.0098)])[0].startswith("MISS self-collision: hqp 0 penetrations")
