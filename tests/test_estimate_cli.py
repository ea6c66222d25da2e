"""``taskctl estimate``: output columns, accuracy against the synthetic truth, formats, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from estimators.readers import write_imu_csv
from estimators.rotations import quat_conjugate, quat_multiply
from estimators.simulate import simulate_imu
from taskctl.cli import main


@pytest.fixture(scope="module")
def csv_recording(tmp_path_factory):
    sim = simulate_imu(5.0, rate=100.0, body_rate=lambda t: np.array([0.0, 0.0, 0.4]), gyro_noise=0.002)
    path = tmp_path_factory.mktemp("imu") / "imu.csv"
    write_imu_csv(path, sim.recording)
    return path, sim


def read_output(path: Path) -> tuple[list[str], np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


@pytest.mark.parametrize("estimator", ["vqf", "mekf", "phone"])
def test_estimate_writes_orientation_close_to_truth(
    tmp_path: Path, csv_recording, estimator: str, capsys
) -> None:
    path, sim = csv_recording
    out = tmp_path / "est.csv"
    assert main(["estimate", str(path), "--out", str(out), "--estimator", estimator]) == 0
    header, table = read_output(out)
    assert header == ["t", "qw", "qx", "qy", "qz", "rest"]
    assert table.shape == (len(sim.recording), 6)
    error = quat_multiply(table[:, 1:5], quat_conjugate(sim.quat))
    assert np.degrees(2 * np.arccos(np.clip(np.abs(error[:, 0]), 0, 1))).max() < 2.0
    assert "501 samples, 0 rejected, rest fraction 0.00" in capsys.readouterr().out


def test_estimate_with_translation_of_a_still_device(tmp_path: Path) -> None:
    sim = simulate_imu(3.0, rate=100.0, accel_noise=0.02)
    path, out = tmp_path / "still.csv", tmp_path / "est.csv"
    write_imu_csv(path, sim.recording)
    assert main(["estimate", str(path), "--out", str(out), "--translation"]) == 0
    header, table = read_output(out)
    assert header[6:] == ["x", "y", "z", "vx", "vy", "vz"]
    assert table[-100:, 5].all()  # at rest
    assert np.abs(table[:, 6:9]).max() < 1e-3  # less than 1 mm, including the first window before rest


def test_estimate_errors(tmp_path: Path, capsys) -> None:
    assert main(["estimate", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o.csv")]) == 2
    sim = simulate_imu(1.0)
    bare = sim.recording.__class__(
        sim.recording.t,
        sim.recording.gyro,
        sim.recording.accel,
        None,
        None,
        sim.recording.report,
        sim.recording.index,
    )
    write_imu_csv(tmp_path / "bare.csv", bare)
    assert (
        main(
            ["estimate", str(tmp_path / "bare.csv"), "--out", str(tmp_path / "o.csv"), "--estimator", "phone"]
        )
        == 2
    )
    assert "no device orientation" in capsys.readouterr().out


def test_estimate_on_the_2020_recording(tmp_path: Path, shared_data: Path, capsys) -> None:
    out = tmp_path / "sofar.csv"
    assert main(["estimate", str(shared_data / "sofar"), "--out", str(out), "--estimator", "phone"]) == 0
    _, table = read_output(out)
    assert table.shape == (890, 6) and np.isfinite(table).all()
    assert "890 samples" in capsys.readouterr().out
