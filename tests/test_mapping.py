"""Teleop mapping and the Pipeline: alignment oracle, caps, workspace, clutch, robustness (hypothesis fuzz),
and no drift of the translation reference at rest on BROAD and on the 2020 phone recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from estimators.mapping import MappingConfig, Pipeline, PipelineConfig, TeleopMapping, Workspace
from estimators.readers import read_broad, read_sofar
from estimators.rotations import quat_about_z, quat_from_rotvec, quat_multiply, quat_to_matrix
from estimators.samples import ImuSample, Recording
from estimators.simulate import simulate_imu
from estimators.translation import TranslationState
from taskctl.reference import Reference

G = np.array([0.0, 0.0, 9.80665])
EE = pin.SE3(pin.rpy.rpyToMatrix(0.1, 1.2, -0.4), np.array([0.6, 0.3, 0.2]))


def translation(position: np.ndarray, velocity: np.ndarray | None = None) -> TranslationState:
    return TranslationState(
        np.asarray(position, float), np.zeros(3) if velocity is None else velocity, np.zeros(3), np.eye(3)
    )


def test_alignment_makes_the_device_the_end_effector() -> None:
    device = quat_from_rotvec(np.array([0.3, -0.2, 0.9]))
    mapping = TeleopMapping(MappingConfig(speed_cap=10.0))
    mapping.calibrate(EE, device)
    at_calibration = mapping.reference(0.0, 0.01, device, np.zeros(3), translation(np.zeros(3)), np.zeros(3))
    np.testing.assert_allclose(at_calibration.pose.rotation, EE.rotation, atol=1e-12)
    np.testing.assert_allclose(at_calibration.pose.translation, EE.translation)
    # the device turns 0.5 rad about its own z: the end effector turns about its own z (B5 done right)
    turned = quat_multiply(device, quat_about_z(0.5))
    rate_world = quat_to_matrix(device) @ np.array([0.0, 0.0, 0.5])
    ref = mapping.reference(0.01, 0.01, turned, rate_world, translation(np.zeros(3)), np.zeros(3))
    np.testing.assert_allclose(ref.pose.rotation, EE.rotation @ quat_to_matrix(quat_about_z(0.5)), atol=1e-12)
    np.testing.assert_allclose(ref.twist[3:], EE.rotation @ np.array([0.0, 0.0, 0.5]), atol=1e-12)
    # a displacement along the device's x axis moves the end effector along its own x axis
    step = quat_to_matrix(device) @ np.array([0.05, 0.0, 0.0])
    ref = mapping.reference(0.02, 0.01, device, np.zeros(3), translation(step), np.zeros(3))
    np.testing.assert_allclose(ref.pose.translation, EE.translation + 0.05 * EE.rotation[:, 0], atol=1e-12)
    assert isinstance(ref, Reference)


def test_speed_cap_drops_excess_motion_and_workspace_clamps() -> None:
    box = Workspace(np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.25]))
    mapping = TeleopMapping(MappingConfig(scale=2.0, speed_cap=0.5, workspace=box))
    mapping.calibrate(pin.SE3(np.eye(3), np.array([0.5, 0.5, 0.2])), np.array([1.0, 0, 0, 0]))
    ref = mapping.reference(
        0.01, 0.01, np.array([1.0, 0, 0, 0]), np.zeros(3), translation([0.1, 0, 0]), np.zeros(3)
    )
    np.testing.assert_allclose(ref.pose.translation, [0.505, 0.5, 0.2])  # 0.2 m asked, 0.5 m/s · 0.01 s given
    ref = mapping.reference(
        0.02,
        0.01,
        np.array([1.0, 0, 0, 0]),
        np.zeros(3),
        translation([0.1, 0, 0], np.array([3.0, 0, 0])),
        np.zeros(3),
    )
    np.testing.assert_allclose(ref.pose.translation, [0.505, 0.5, 0.2])  # no catching up later
    assert np.isclose(np.linalg.norm(ref.twist[:3]), 0.5)
    up = translation([0.1, 0, 0.5], np.array([0.0, 0, 1.0]))
    for k in range(10):
        ref = mapping.reference(
            0.03 + k, 1.0, np.array([1.0, 0, 0, 0]), np.zeros(3), up, np.array([0, 0, 1.0])
        )
    assert ref.pose.translation[2] == 0.25 and ref.twist[2] == 0.0 and ref.accel[2] == 0.0
    with pytest.raises(ValueError):
        Workspace(np.ones(3), np.zeros(3))
    with pytest.raises(ValueError):
        MappingConfig(speed_cap=np.nan)


def stroke(t: float) -> np.ndarray:
    """A 1 s push along world x (2 m/s² peak) at 5 s, after the filters' start-up, then rest."""
    return np.array([2.0 * np.sin(2 * np.pi * (t - 5.0)) if 5.0 <= t <= 6.0 else 0.0, 0.0, 0.0])


def run(pipeline: Pipeline, recording: Recording, ee: pin.SE3 = EE) -> tuple[np.ndarray, np.ndarray]:
    """Reference positions and the rest flags, calibrated and engaged at the first sample."""
    positions, rest = [], []
    for i, sample in enumerate(recording.samples()):
        pipeline.update(sample)
        if i == 0:
            pipeline.calibrate(ee)
            pipeline.clutch(True)
        positions.append(ee.translation if pipeline.last is None else pipeline.last.pose.translation)
        rest.append(pipeline.rest)
    return np.array(positions), np.array(rest)


def test_pipeline_follows_a_stroke_and_holds_when_released() -> None:
    sim = simulate_imu(9.0, rate=100.0, world_accel=stroke, gyro_noise=0.002, accel_noise=0.02)
    with pytest.raises(ValueError, match="at least one accepted"):
        Pipeline().calibrate(EE)
    pipeline = Pipeline(PipelineConfig("vqf", 0.01), mapping=MappingConfig(speed_cap=2.0))
    assert pipeline.update(next(sim.recording.samples())) is None  # not calibrated yet
    positions, rest = run(pipeline, sim.recording)
    # the device was aligned with the EE, so the world x stroke is along the device/EE x axis
    displacement = positions[-1] - EE.translation
    true = sim.position[-1] - sim.position[0]  # 1/π ≈ 0.318 m along world x
    # Along the EE's x axis; 20 % short (measured 0.254 of 0.318 m): the velocity leak (10 s), the onset
    # sample before the rest detector fires, and VQF's tilt under a 2 m/s² acceleration.
    expected = EE.rotation @ (true / np.linalg.norm(true))
    assert displacement @ expected / np.linalg.norm(displacement) > 0.98
    assert np.linalg.norm(displacement) == pytest.approx(np.linalg.norm(true), rel=0.25)
    assert rest[:500].sum() > 400 and rest[-100:].all() and not rest[510:590].any()
    pipeline.clutch(False)
    held = pipeline.update(ImuSample(10.0, np.zeros(3), G + [1.0, 0, 0])).pose.translation
    np.testing.assert_allclose(held, positions[-1])
    assert pipeline.gaps == 1 and pipeline.rejected == {"duplicate_time": 1}  # sample 0 was fed twice


def test_pipeline_rejects_and_holds() -> None:
    pipeline = Pipeline(PipelineConfig("mekf"))
    pipeline.update(ImuSample(0.0, np.zeros(3), G))
    pipeline.calibrate(EE)
    good = pipeline.update(ImuSample(0.01, np.zeros(3), G))
    for bad in (
        ImuSample(0.02, np.array([np.nan, 0, 0]), G),
        ImuSample(0.01, np.zeros(3), G),
        ImuSample(0.005, np.zeros(3), G),
        ImuSample(0.03, np.zeros(2), G),
        ImuSample(0.04, np.zeros(3), G * 1e6),
    ):
        assert pipeline.update(bad) is good
    assert dict(pipeline.rejected) == {
        "non_finite": 1,
        "duplicate_time": 1,
        "time_backwards": 1,
        "wrong_shape": 1,
        "out_of_range": 1,
    }
    phone = Pipeline(PipelineConfig("phone"))
    assert phone.update(ImuSample(0.0, np.zeros(3), G)) is None and phone.rejected["no_orientation"] == 1


def test_a_diverged_filter_is_restarted_and_counted() -> None:
    pipeline = Pipeline(PipelineConfig("mekf"))
    pipeline.update(ImuSample(0.0, np.zeros(3), G))
    pipeline.calibrate(EE)
    held = pipeline.update(ImuSample(0.01, np.zeros(3), G))
    broken = pipeline.filter
    broken.quat = np.full(4, np.nan)  # what a numerical blow-up would leave behind
    assert pipeline.update(ImuSample(0.02, np.zeros(3), G)) is held
    assert pipeline.rejected == {"filter_diverged": 1} and pipeline.filter is not broken
    assert pipeline.accepted == 2  # every sample is either accepted or rejected, once
    assert np.isfinite(pipeline.update(ImuSample(0.03, np.zeros(3), G)).pose.rotation).all()


values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-50, 50),
    st.sampled_from([0.0, 1e300, -1e300]),
)
vectors = st.one_of(
    st.lists(values, min_size=3, max_size=3),
    st.lists(st.floats(-20, 20), min_size=3, max_size=3),
    st.lists(st.floats(-5, 5), min_size=0, max_size=5),  # wrong shapes included
)
steps = st.one_of(st.floats(-0.05, 0.05), st.sampled_from([0.0, 0.01, 3.0, -1.0]), st.just(np.nan))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(steps, vectors, vectors), min_size=1, max_size=60), st.sampled_from(["vqf", "mekf"])
)
def test_fuzzed_streams_never_crash_nor_emit_non_finite(stream: list, estimator: str) -> None:
    pipeline = Pipeline(
        PipelineConfig(estimator), mapping=MappingConfig(workspace=Workspace(-np.ones(3), np.ones(3)))
    )
    pipeline.update(ImuSample(0.0, np.zeros(3), G))
    pipeline.calibrate(pin.SE3.Identity())
    pipeline.clutch(True)
    t = 0.0
    for step, gyro, accel in stream:
        t = t + step
        reference = pipeline.update(ImuSample(t, np.array(gyro), np.array(accel)))
        assert reference is not None
        assert np.isfinite(reference.pose.translation).all() and np.isfinite(reference.pose.rotation).all()
        assert np.isfinite(reference.twist).all() and np.isfinite(reference.accel).all()
        assert np.all(np.abs(reference.pose.translation) <= 1.0)
    assert pipeline.accepted + sum(pipeline.rejected.values()) == len(stream) + 1


def movement_after_rest_detection(positions: np.ndarray, rest: np.ndarray, start: int, stop: int) -> float:
    """Largest displacement [m] of the reference from the first detected rest sample in [start, stop) on."""
    detected = np.flatnonzero(rest[start:stop])
    assert detected.size, "rest never detected in a rest phase"
    first = start + detected[0]
    return float(np.linalg.norm(positions[first:stop] - positions[first], axis=1).max())


@pytest.mark.parametrize("trial", ["02_undisturbed_slow_rotation_B", "10_undisturbed_slow_translation_A"])
def test_no_drift_at_rest_on_broad_initial_rest(shared_data: Path, trial: str) -> None:
    broad = read_broad(shared_data / "broad" / f"{trial}.hdf5", stop=12000)
    still_until = int(np.argmax(broad.movement)) if broad.movement.any() else len(broad.recording)
    positions, rest = run(Pipeline(PipelineConfig("vqf", broad.recording.sample_period)), broad.recording)
    assert movement_after_rest_detection(positions, rest, 0, still_until) < 1e-3


@pytest.mark.slow
def test_no_drift_at_rest_after_motion_on_broad(shared_data: Path) -> None:
    broad = read_broad(shared_data / "broad" / "10_undisturbed_slow_translation_A.hdf5")
    positions, rest = run(Pipeline(PipelineConfig("vqf", broad.recording.sample_period)), broad.recording)
    last_motion = len(broad.movement) - int(np.argmax(broad.movement[::-1]))
    assert movement_after_rest_detection(positions, rest, last_motion, len(broad.movement)) < 1e-3


def test_no_drift_at_rest_on_the_2020_recording(shared_data: Path) -> None:
    recording = read_sofar(shared_data / "sofar")
    positions, rest = run(Pipeline(PipelineConfig("vqf", recording.sample_period)), recording)
    # sofar.md §4.2: at rest for samples 1…≈374 and ≈640…890 (the second with 0.05–0.35 m/s² residuals)
    for start, stop in ((0, 374), (640, 890)):
        assert movement_after_rest_detection(positions, rest, start, stop) < 1e-3
