"""``taskctl log plot``: the four figures from a real log, and clear failures for bad logs."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pinocchio as pin
import pytest

from taskctl.cli import main
from taskctl.teleop.joint_log import JointLogWriter, LogRow
from taskctl.teleop.logplot import FIGURES

JOINTS = tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))


def _log(path: Path, n: int = 200) -> Path:
    with JointLogWriter(path, JOINTS) as log:
        for k in range(n):
            t = 0.01 * k
            q = np.full(7, 0.2 * np.sin(t))
            ref = pin.SE3(np.eye(3), np.array([1.0, 0.3 * t, 0.3]))
            ee = pin.SE3(pin.exp3(np.array([0, 0, 1e-3])), np.array([1.0, 0.3 * t - 1e-3, 0.3]))
            log.write(
                LogRow(t, "running", "ok", 100.0, q, np.full(7, 0.2 * np.cos(t)), q, ref, np.zeros(6), ee)
            )
    return path


def test_plot_writes_the_four_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = _log(tmp_path / "log.csv")
    assert main(["log", "plot", str(log), "--out", str(tmp_path / "fig")]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / "fig" / name) for name in FIGURES]
    for name in FIGURES:
        image = mpimg.imread(tmp_path / "fig" / name)
        assert image.shape[0] > 300 and image.shape[1] > 600
        assert image[..., :3].std() > 0.05  # drawn on, not blank


def test_plot_defaults_to_the_log_folder(tmp_path: Path) -> None:
    assert main(["log", "plot", str(_log(tmp_path / "log.csv", n=20))]) == 0
    assert all((tmp_path / name).is_file() for name in FIGURES)


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "No such file"), ("a,b\n1,2\n", "not a joint log"), ("", "empty joint log")],
)
def test_bad_logs_fail_with_one_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, message: str
) -> None:
    path = tmp_path / "log.csv"
    if content is not None:
        path.write_text(content)
    assert main(["log", "plot", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("taskctl log: error:") and message in err and "\n" not in err


def test_a_log_without_rows_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _log(tmp_path / "log.csv", n=0)
    assert main(["log", "plot", str(path)]) == 2
    assert "no rows" in capsys.readouterr().err
