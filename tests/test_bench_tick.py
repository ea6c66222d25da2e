"""The tick benchmark (benchmarks.tick): a short run end to end, its JSON, the sweep stacks and the goals."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks import tick
from robots import baxter
from taskctl.cli import main

NAMES = {"hqp-daqp", "hqp-daqp-no-collision", "hqp-proxqp", "hqp-osqp", "mink-daqp", "dof-7", "dof-14"}
NAMES |= {"hqp-daqp-saturated", "mink-daqp-saturated", "bimanual-collision", "mink-daqp-collision"}
NAMES |= {"dof-7-collision"}
NAMES |= {"hqp-daqp-saturated-no-collision", "mink-daqp-saturated-collision"} | {
    f"levels-{k}" for k in range(1, 7)
}


def test_short_run_writes_every_configuration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tick.json"
    assert main(["bench", "tick", "--iterations", "20", "--warmup", "5", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    rows = {row["name"]: row for row in payload["results"]}
    assert set(rows) >= NAMES
    for row in rows.values():
        assert 0 < row["median_us"] <= row["p99_us"]
    assert len(payload["goals"]) == 8
    assert 0.0 <= rows["hqp-daqp"]["qp_share"] <= 1.0 and rows["mink-daqp"]["qp_share"] is None
    printed = capsys.readouterr().out
    assert "hqp-daqp" in printed and "mink-daqp" in printed
    assert "self-collision rows a tick" in printed


@pytest.mark.parametrize("levels", range(1, 7))
def test_sweep_stacks_have_the_stated_levels_and_solve(levels: int) -> None:
    model = baxter.load("left")
    stack = tick.level_stack(model, levels)
    assert len(stack.levels) == levels
    trajectory = tick.record(model, ("left_gripper",), 3)
    prepare, run_tick = tick.hqp_tick(model, stack, trajectory)
    run_tick(prepare(2))  # raises if the solve fails


def test_recorded_trajectory_follows_the_circle() -> None:
    model = baxter.load("left")
    trajectory = tick.record(model, ("left_gripper",), 150)
    model.update(trajectory.q[-1])
    target, _ = trajectory.targets["left_gripper"][-2]  # q[-1] was integrated toward tick 148's target
    assert np.linalg.norm(model.frame_pose("left_gripper").translation - target.translation) < 5e-3


def test_goal_checks() -> None:
    medians = {
        "hqp-daqp": 20.0,
        "mink-daqp-collision": 90.0,
        "hqp-daqp-no-collision": 10.0,
        "mink-daqp": 50.0,
    }
    medians |= {"hqp-daqp-saturated": 40.0, "mink-daqp-saturated-collision": 100.0}
    medians |= {"hqp-daqp-saturated-no-collision": 30.0, "mink-daqp-saturated": 70.0}
    medians |= {"dof-7": 30.0, "dof-14": 50.0, "bimanual-collision": 59.0, "dof-7-collision": 40.0}
    medians |= {f"levels-{k}": 10.0 * k for k in range(1, 7)}
    rows = [{"name": name, "median_us": value} for name, value in medians.items()]
    assert all(ok for _, ok, _ in tick.checks(rows))
    by_name = {row["name"]: row for row in rows}
    by_name["hqp-daqp"]["median_us"] = 60.0  # > 0.25 × 90 (collision on both sides)
    assert [ok for _, ok, _ in tick.checks(rows)][:4] == [True, False, True, True]
    by_name["mink-daqp-saturated"]["median_us"] = 50.0  # 30 > 0.5 × 50 (no collision on either side)
    assert not tick.checks(rows)[2][1]
    by_name["bimanual-collision"]["median_us"] = 61.0  # > 2 × 30, ≤ 2 × 40
    assert [ok for _, ok, _ in tick.checks(rows)][5:7] == [False, True]
    by_name["bimanual-collision"]["median_us"] = 81.0  # > 2 × 40
    assert not tick.checks(rows)[6][1]


def test_arguments() -> None:
    parser = argparse.ArgumentParser()
    tick.add_arguments(parser)
    args = parser.parse_args([])
    assert args.iterations > 0 and args.json is None


def test_collision_configurations_have_active_pairs() -> None:
    counts = tick.collision_rows(30, every=5)
    (both, fewest_both), (one, fewest_one) = counts["bimanual-collision"], counts["dof-7-collision"]
    assert fewest_both >= 1 and both >= 2 and fewest_one >= 1 and one >= 1
