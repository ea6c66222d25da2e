"""``taskctl estimate IMU --out EST.csv [--estimator vqf|mekf|phone] [--translation]``.

Runs the estimator pipeline over a recording (format by extension, see
:func:`~estimators.readers.read_recording`) and writes ``t,qw,qx,qy,qz,rest`` per accepted sample (plus
``x,y,z,vx,vy,vz`` [m, m/s, world frame] with ``--translation``: clutch engaged from the first sample), then
prints a summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimators.calibration import ImuCalibration
from estimators.mapping import Pipeline, PipelineConfig
from estimators.readers import read_recording


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="IMU recording (.csv, .hdf5, .bag, ROS 2 bag, .json)")
    parser.add_argument("--out", type=Path, required=True, help="output CSV")
    parser.add_argument("--estimator", choices=("vqf", "mekf", "phone", "gyro"), default="vqf")
    parser.add_argument("--magnetometer", action="store_true", help="VQF 9D (uses mag when recorded)")
    parser.add_argument("--translation", action="store_true", help="also write position and velocity")
    parser.add_argument("--calibration", type=Path, help="calibration JSON (ImuCalibration.save)")


def run(args: argparse.Namespace) -> int:
    try:
        recording = read_recording(args.recording)
        calibration = ImuCalibration.load(args.calibration) if args.calibration else None
    except ValueError as error:
        print(f"error: {error}")
        return 2
    if args.estimator == "phone" and recording.quat is None:
        print(f"error: {args.recording} has no device orientation; the phone estimator needs one")
        return 2
    options = {"magnetometer": True} if args.magnetometer and args.estimator == "vqf" else {}
    config = PipelineConfig(
        estimator=args.estimator, sample_period=recording.sample_period, filter_options=options
    )
    pipeline = Pipeline(config, calibration=calibration)
    pipeline.clutch(args.translation)
    rows = []
    for sample in recording.samples():
        pipeline.update(sample)
        estimate = pipeline.orientation
        row = [sample.t, *estimate.quat, float(pipeline.rest)]
        if args.translation:
            state = pipeline.translation.state
            row += [*state.position, *state.velocity]
        rows.append(row)
    names = ["t", "qw", "qx", "qy", "qz", "rest"] + (
        ["x", "y", "z", "vx", "vy", "vz"] if args.translation else []
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(args.out, np.array(rows), delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    rest_fraction = float(np.mean([r[5] for r in rows]))
    rejected = sum(pipeline.rejected.values())
    print(f"{recording.report}")
    print(
        f"estimate ({args.estimator}): {len(recording)} samples, {rejected} rejected, "
        f"rest fraction {rest_fraction:.2f}, written to {args.out}"
    )
    return 0
