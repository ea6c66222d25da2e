"""``taskctl track``: a reference CSV tracked headless from --q0, the summary JSON, and bad inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robots import baxter
from taskctl.cli import main
from taskctl.geometry import matrix_to_quat
from taskctl.metrics import SELF_DISTANCE_KEYS, SUMMARY_KEYS
from taskctl.teleop.sources import HalfCircle


def _reference(path: Path, q0: np.ndarray, rate: float = 0.2) -> Path:
    """The gripper swept about s0 from its pose at q0, sampled at 50 Hz, as a trajectory CSV."""
    model = baxter.load()
    source = HalfCircle.from_model(model, q0, angle=0.4, rate=rate, rest_before=0.5, rest_after=0.5)
    rows = []
    for t in np.arange(0.0, source.duration + 1e-9, 0.02):
        pose = source.at(t).pose
        rows.append([t, *pose.translation, *matrix_to_quat(pose.rotation)])
    np.savetxt(path, rows, delimiter=",", header="t,x,y,z,qw,qx,qy,qz", comments="", fmt="%.12g")
    return path


def _track(tmp_path: Path, ref: Path, *extra: str) -> int:
    return main(
        [
            "track",
            str(ref),
            "--solver",
            "hqp",
            "--out",
            str(tmp_path / "log.csv"),
            "--json",
            str(tmp_path / "summary.json"),
            *extra,
        ]
    )


def test_track_from_neutral_kinematic(tmp_path: Path) -> None:
    ref = _reference(tmp_path / "ref.csv", baxter.neutral())
    assert _track(tmp_path, ref, "--kinematic") == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert tuple(summary) == SUMMARY_KEYS + SELF_DISTANCE_KEYS
    assert summary["pos_err_max_m"] < 1.5e-3  # the onset transient of the trapezoidal integration
    assert summary["pos_err_steady_max_m"] < 2e-4
    assert summary["pos_limit_violations"] == 0 and summary["vel_limit_violations"] == 0


def test_track_from_a_given_q0_in_physics(tmp_path: Path) -> None:
    q0 = np.array([0.2, -0.4, 0.1, 1.0, 0.0, 0.9, 0.3])
    ref = _reference(tmp_path / "ref.csv", q0)
    assert _track(tmp_path, ref, "--q0", ",".join(map(str, q0))) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["pos_err_steady_max_m"] < 2e-3


@pytest.mark.parametrize(
    ("content", "q0", "message"),
    [
        (None, None, "trajectory file not found"),
        ("t,x,y\n0,1,2\n", None, "header must be"),
        ("t,x,y,z,qw,qx,qy,qz\n1,0,0,0,1,0,0,0\n0,0,0,0,1,0,0,0\n", None, "strictly increasing"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,0,0,0,1,0,0,0\n", "0,0,0", "shape"),
        (
            "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,0,0,0,1,0,0,0\n",
            "9,0,0,0,0,0,0",
            "outside the joint limits",
        ),
    ],
)
def test_bad_inputs_fail_with_one_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, q0: str | None, message: str
) -> None:
    ref = tmp_path / "ref.csv"
    if content is not None:
        ref.write_text(content)
    assert _track(tmp_path, ref, *(["--q0", q0] if q0 else [])) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("taskctl track: error:") and message in err and "\n" not in err
    assert not (tmp_path / "summary.json").exists()
