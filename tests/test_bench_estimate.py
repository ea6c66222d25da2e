"""``taskctl bench estimate``: the BROAD metric against hand-made errors, and a full run on a synthetic
BROAD-format trial (plus a slow run on real slices when ../shared/data is present)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from benchmarks.estimate import broad_errors
from estimators.rotations import quat_about_z, quat_from_rotvec, quat_multiply, quat_to_matrix
from estimators.simulate import simulate_imu
from taskctl.cli import main

IDENTITY = np.tile([1.0, 0.0, 0.0, 0.0], (4, 1))


def test_broad_metric_splits_heading_and_inclination() -> None:
    moving = np.ones(4, dtype=bool)
    heading = broad_errors(np.tile(quat_about_z(np.radians(10.0)), (4, 1)), IDENTITY, moving)
    assert heading == pytest.approx({"total": 10.0, "heading": 10.0, "inclination": 0.0}, abs=1e-9)
    tilt = broad_errors(np.tile(quat_from_rotvec(np.radians([5.0, 0, 0])), (4, 1)), IDENTITY, moving)
    assert tilt == pytest.approx({"total": 5.0, "heading": 0.0, "inclination": 5.0}, abs=1e-9)
    both = quat_multiply(quat_about_z(np.radians(10.0)), quat_from_rotvec(np.radians([5.0, 0, 0])))
    truth = IDENTITY.copy()
    truth[0] = np.nan  # optical dropout: skipped
    errors = broad_errors(np.tile(both, (4, 1)), truth, np.array([True, True, False, False]))
    assert errors["inclination"] == pytest.approx(5.0, abs=1e-6) and errors["heading"] == pytest.approx(
        10.0, abs=0.1
    )


def write_broad_like(path: Path) -> None:
    """A BROAD-format file from the simulator: rest, rotation, a push, rest; truth from the simulation."""

    def rate(t: float) -> np.ndarray:
        return np.array([0.6 * np.sin(t), 0.4, 0.2]) if 3.0 <= t <= 9.0 else np.zeros(3)

    def push(t: float) -> np.ndarray:
        return (
            np.array([0.0, 1.5 * np.sin(2 * np.pi * (t - 10.0)), 0.0]) if 10.0 <= t <= 11.0 else np.zeros(3)
        )

    sim = simulate_imu(16.0, rate=100.0, body_rate=rate, world_accel=push, gyro_noise=0.002, accel_noise=0.02)
    movement = (sim.recording.t >= 3.0) & (sim.recording.t <= 11.0)
    with h5py.File(path, "w") as handle:
        handle["imu_gyr"] = sim.recording.gyro
        handle["imu_acc"] = sim.recording.accel
        # Earth field (ENU: north along +y, pointing down) seen in the sensor frame: Rᵀ·m
        handle["imu_mag"] = np.einsum("nji,j->ni", quat_to_matrix(sim.quat), np.array([0.0, 20.0, -40.0]))
        handle["opt_quat"] = sim.quat
        handle["opt_pos"] = sim.position
        handle["movement"] = movement
        handle.attrs["sampling_rate"] = 100.0


def test_bench_on_a_synthetic_trial(tmp_path: Path, capsys) -> None:
    write_broad_like(tmp_path / "01_undisturbed_synthetic.hdf5")
    out = tmp_path / "bench.json"
    assert main(["bench", "estimate", "--data", str(tmp_path), "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    orientation = results["orientation"]
    assert orientation["vqf 6D"]["mean"]["inclination"] < 1.0
    assert orientation["mekf 6D"]["mean"]["inclination"] < 1.0
    assert orientation["gyro integration"]["mean"]["inclination"] < 2.0  # no bias here: only noise drift
    assert results["translation"]["onsets"] >= 1
    assert set(results["pipeline_us_per_sample"]) == {"vqf", "mekf"}
    errors = results["translation"]["methods"]["translation filter"]["1s"]
    assert errors["n"] >= 1 and errors["median_cm"] < 10.0
    printed = capsys.readouterr().out
    assert "Orientation RMSE" in printed and "Position error" in printed


def test_bench_without_data(tmp_path: Path) -> None:
    assert main(["bench", "estimate", "--data", str(tmp_path)]) == 2


@pytest.mark.slow
def test_bench_on_broad_slices(tmp_path: Path, shared_data: Path) -> None:
    out = tmp_path / "bench.json"
    assert (
        main(
            ["bench", "estimate", "--data", str(shared_data / "broad"), "--stop", "15000", "--json", str(out)]
        )
        == 0
    )
    results = json.loads(out.read_text())
    assert results["orientation"]["vqf 9D"]["mean"]["total"] < 4.0
    assert results["orientation"]["vqf 6D"]["mean"]["inclination"] < 2.0
    assert results["mekf_over_vqf6d_inclination"] <= 1.25
    methods = results["translation"]["methods"]
    for horizon, plain in methods["double integration"].items():  # the filter never costs accuracy
        filtered = methods["translation filter"][horizon]
        assert filtered["median_cm"] <= plain["median_cm"] + 1e-6, horizon
        assert filtered["p90_cm"] <= plain["p90_cm"] + 1e-6, horizon
