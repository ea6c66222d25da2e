"""``taskctl bench tick --robot panda``: the HQP beside mink on the Franka Panda (example-robot-data URDF)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robots import catalog
from taskctl.cli import main


def test_panda_run_writes_the_hqp_and_mink(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    try:
        catalog.load("panda")
    except FileNotFoundError as error:
        pytest.skip(str(error))
    out = tmp_path / "tick.json"
    args = ["bench", "tick", "--robot", "panda", "--iterations", "20", "--warmup", "5", "--json", str(out)]
    assert main(args) == 0
    payload = json.loads(out.read_text())
    assert payload["robot"] == "panda"
    rows = {row["name"]: row for row in payload["results"]}
    assert set(rows) == {"hqp-daqp", "hqp-proxqp", "hqp-daqp-qp-only", "levels-2", "mink-daqp"}
    for row in rows.values():
        assert 0 < row["median_us"] <= row["p99_us"]
    assert [goal["goal"] for goal in payload["goals"]] == ["hqp-daqp ≤ 0.5 × mink-daqp"]
    assert "(panda)" in capsys.readouterr().out
