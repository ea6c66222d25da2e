"""Hold-to-move on top of ``estimators.Pipeline``: the reference moves only while a hold flag is set, and
each press re-anchors the device where the reference is held, so nothing jumps.

The same class runs live (``taskctl.teleop.phone``) and in replays of the IMU CSV the live session writes (its
``hold`` column), so both give the same references for the same samples.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pinocchio as pin

from estimators import ImuSample, Pipeline
from taskctl.reference import Reference

LIVE_SAMPLE_PERIOD = 1 / 60  # s, the nominal period of a phone's devicemotion stream (its pipeline's VQF Ts)


class HoldClutch:
    """A pipeline whose reference follows the device only while held.

    The pipeline is calibrated at the first accepted sample with ``start`` (the device is taken as aligned
    with the end effector there). A press (hold going from 0 to 1) re-calibrates the pipeline at the held
    pose with the last orientation and engages the translation clutch; a release disengages it and freezes
    the reference. Transitions are applied before the sample that carries them, so a release between two
    samples (the deadman) and a hold column of 0 from the next sample on are the same thing.

    Args:
        pipeline: the estimator pipeline (its clutch is driven here).
        start: the held pose before the first press (base frame).
    """

    def __init__(self, pipeline: Pipeline, start: pin.SE3) -> None:
        self.pipeline = pipeline
        self.held_pose = pin.SE3(start)
        self.holding = False
        self.presses = 0
        self._t0: float | None = None

    def release(self) -> None:
        """Disengage now: the reference holds where it is."""
        if self.holding:
            self.holding = False
            self.pipeline.clutch(False)

    def anchor(self, pose: pin.SE3) -> None:
        """Hold the reference at ``pose`` (base frame, e.g. the end effector); a press moves from it."""
        self.held_pose = pin.SE3(pose)
        if self.pipeline.orientation is not None:
            self.pipeline.calibrate(self.held_pose)

    def update(self, sample: ImuSample, hold: bool) -> Reference | None:
        """Feed one sample with the hold state at its time; returns the reference (None before the first
        accepted sample). While not held the reference is the held pose at rest."""
        pipeline = self.pipeline
        if hold and not self.holding and pipeline.orientation is not None:
            pipeline.calibrate(self.held_pose)
            pipeline.clutch(True)
            self.holding = True
            self.presses += 1
        elif not hold:
            self.release()
        calibrated = pipeline.orientation is not None
        reference = pipeline.update(sample)
        if pipeline.orientation is None:
            return None
        if self._t0 is None:
            self._t0 = float(sample.t)
        if not calibrated:  # the first accepted sample: aligned with the start pose
            pipeline.calibrate(self.held_pose)
            reference = pipeline.last
        if self.holding and reference is not None:
            self.held_pose = reference.pose
            return reference
        return Reference(float(sample.t) - self._t0, pin.SE3(self.held_pose))


def read_hold_column(path: str | Path) -> np.ndarray | None:
    """The ``hold`` column (bool per well-formed row, as ``estimators.read_imu_csv`` counts rows) of an IMU
    CSV written by a live session, or None when the file has none."""
    with Path(path).open(newline="") as handle:
        rows = list(csv.reader(handle))
    header = [name.strip() for name in rows[0]] if rows else []
    if "hold" not in header:
        return None
    k = header.index("hold")
    return np.array([row[k].strip() == "1" for row in rows[1:] if row and len(row) == len(header)])
