"""``taskctl model``: the printed summary and the rendered PNG (run as the real console script)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image

import robots.baxter as baxter
from robots.baxter import summary


def _taskctl_model(*options: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "COLUMNS": "160"}
    command = [sys.executable, "-m", "taskctl.cli", "model", *options]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=120, check=False)


@pytest.mark.slow
def test_model_command_prints_the_summary_and_renders_a_png(tmp_path: Path) -> None:
    out = tmp_path / "view" / "baxter.png"
    result = _taskctl_model("--arm", "left", "--limits", "sofar", "--out", str(out))
    assert result.returncode == 0, result.stderr
    for text in (
        "left_s0",
        "left_w2",
        "-2.12680",
        "+2.58290",
        "left_gripper",
        "+0.908972",
        "+1.103976",
        "+0.320976",
    ):
        assert text in result.stdout
    assert "right_s0" not in result.stdout
    pixels = image.imread(out)
    assert pixels.shape[:2] == (480, 640)
    red = (pixels[..., 0] > 0.45) & (pixels[..., 1] < 0.2) & (pixels[..., 2] < 0.2)
    assert 0.02 < red.mean() < 0.3  # the red arm and torso covers are in view, not the whole frame


def test_arguments_have_the_documented_defaults_and_choices() -> None:
    parser = argparse.ArgumentParser()
    summary.add_arguments(parser)
    args = parser.parse_args([])
    assert (args.arm, args.limits, args.out) == ("both", "urdf", Path("out/baxter.png"))
    with pytest.raises(SystemExit):
        parser.parse_args(["--arm", "middle"])
    with pytest.raises(SystemExit):
        parser.parse_args(["--limits", "vrep"])


def test_joint_table_lists_the_limits_of_the_chosen_set() -> None:
    table = summary.joint_table(baxter.load("right", "sofar"), "sofar")
    cells = [list(column.cells) for column in table.columns]
    assert cells[0] == list(baxter.joint_names("right"))
    assert cells[1][3] == "-0.30000" and cells[5] == ["1"] * 7
    assert np.isclose(float(cells[4][0]), np.degrees(1.6817), atol=0.05)
