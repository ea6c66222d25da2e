"""Reference sources: the half-circle against forward kinematics, trajectory CSV interpolation and validation,
spec parsing and error messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from taskctl.geometry import matrix_to_quat
from taskctl.model import RobotModel
from taskctl.teleop.sources import HalfCircle, SourceError, Trajectory, make_source

FRAME, JOINT = "effector_body", "shoulder1_joint"


@pytest.fixture(scope="module")
def arm() -> RobotModel:
    """Pinocchio's 6-dof sample manipulator: its first joint is a revolute base joint, like Baxter's s0."""
    model = pin.buildSampleModelManipulator()
    return RobotModel(model, [-3] * 6, [3] * 6, [2] * 6, [FRAME], "sample")


def test_halfcircle_is_the_first_joint_turning_at_the_rate(arm: RobotModel) -> None:
    q0 = np.array([0.1, -0.4, 0.7, 0.2, -0.3, 0.5])
    source = HalfCircle.from_model(arm, q0, frame=FRAME, joint=JOINT)
    assert source.duration == pytest.approx(1.0 + 1.2 / 0.3 + 1.0)
    for t, theta in [(0.5, 0.0), (1.0, 0.0), (2.5, 0.45), (4.9, 1.17), (5.5, 1.2)]:
        ref = source.at(t)
        q = q0.copy()
        q[0] += theta
        arm.update(q)
        fk = arm.frame_pose(FRAME)
        np.testing.assert_allclose(ref.pose.translation, fk.translation, atol=1e-12)
        np.testing.assert_allclose(ref.pose.rotation, fk.rotation, atol=1e-12)
        moving = 1.0 <= t < 5.0
        np.testing.assert_allclose(ref.twist, arm.frame_jacobian(FRAME)[:, 0] * 0.3 * moving, atol=1e-12)


def test_halfcircle_accel_is_the_derivative_of_the_twist(arm: RobotModel) -> None:
    source = HalfCircle.from_model(arm, arm.neutral(), frame=FRAME, joint=JOINT)
    h = 1e-6
    numeric = (source.at(3.0 + h).twist - source.at(3.0 - h).twist) / (2 * h)
    np.testing.assert_allclose(source.at(3.0).accel, numeric, atol=1e-6)
    assert np.linalg.norm(source.at(3.0).accel[:3]) > 0  # centripetal


def test_halfcircle_rejects_bad_time(arm: RobotModel) -> None:
    source = HalfCircle.from_model(arm, arm.neutral(), frame=FRAME, joint=JOINT)
    for t in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="source time"):
            source.at(t)


def _write(path: Path, rows: list[list[float]], header: str = "t,x,y,z,qw,qx,qy,qz") -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(str(float(v)) for v in r) for r in rows) + "\n")
    return path


def test_trajectory_interpolates_and_differentiates(tmp_path: Path) -> None:
    half = np.sqrt(0.5)
    rows = [[2.0, 0, 0, 0, 1, 0, 0, 0], [3.0, 1, 0, 0, half, 0, 0, half], [4.0, 1, 2, 0, half, 0, 0, half]]
    source = Trajectory.from_csv(_write(tmp_path / "ref.csv", rows))
    assert source.duration == 2.0
    # not-a-knot through three rows: one parabola per coordinate, x = 1.5s − 0.5s², y = s² − s (s = t − 2)
    mid = source.at(0.5)
    np.testing.assert_allclose(mid.pose.translation, [0.625, -0.25, 0], atol=1e-12)
    np.testing.assert_allclose(mid.twist[:3], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(mid.accel[:3], [-1.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(source.at(1.0).pose.translation, [1, 0, 0], atol=1e-12)
    assert source.at(1.0).pose.rotation @ np.array([1.0, 0, 0]) == pytest.approx([0, 1, 0], abs=1e-12)
    end = source.at(10.0)
    np.testing.assert_allclose(end.pose.translation, [1, 2, 0])
    np.testing.assert_array_equal(end.twist, np.zeros(6))


def _random_trajectory(seed: int, n: int = 9, twists: bool = False) -> tuple[Trajectory, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.4, n - 1))])
    quats = rng.normal(size=(n, 4))
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    given = rng.normal(size=(n, 6)) if twists else None
    return Trajectory(t, rng.normal(size=(n, 3)), quats, given), t


def _central(source: Trajectory, t: float, h: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Twist and acceleration of ``source`` at ``t`` by central differences of its pose and twist."""
    before, after = source.at(t - h), source.at(t + h)
    linear = (after.pose.translation - before.pose.translation) / (2 * h)
    angular = pin.log3(after.pose.rotation @ before.pose.rotation.T) / (2 * h)
    return np.concatenate([linear, angular]), (after.twist - before.twist) / (2 * h)


@pytest.mark.parametrize("twists", [False, True])
def test_trajectory_twist_and_accel_are_the_derivatives_of_its_pose(twists: bool) -> None:
    source, t = _random_trajectory(3, twists=twists)
    for k in range(len(t) - 1):
        for frac in (0.1, 0.5, 0.9):
            tk = t[k] + frac * (t[k + 1] - t[k])
            ref = source.at(tk)
            twist, accel = _central(source, tk)
            np.testing.assert_allclose(ref.twist, twist, atol=1e-6 * (1 + np.abs(twist).max()))
            np.testing.assert_allclose(ref.accel, accel, atol=1e-5 * (1 + np.abs(accel).max()))


def test_trajectory_is_scipys_c2_splines() -> None:
    # The oracle: scipy's CubicSpline for the position, RotationSpline (body-frame rates) for the orientation.
    source, t = _random_trajectory(5)
    position = CubicSpline(t, source.positions)
    rotation = RotationSpline(t, Rotation.from_matrix(source.rotations))
    for tk in np.linspace(0.0, t[-1] - 1e-9, 37):
        ref = source.at(tk)
        R = rotation(tk).as_matrix()
        np.testing.assert_allclose(ref.pose.translation, position(tk), atol=1e-12)
        np.testing.assert_allclose(ref.pose.rotation, R, atol=1e-12)
        np.testing.assert_allclose(ref.twist, np.r_[position(tk, 1), R @ rotation(tk, 1)], atol=1e-9)
        np.testing.assert_allclose(ref.accel, np.r_[position(tk, 2), R @ rotation(tk, 2)], atol=1e-8)
    # C² across the rows: no jump in twist or acceleration (RotationSpline makes the angular acceleration
    # continuous by an iteration: to 1e-4 relative on these random, large rotations between rows)
    for tk in t[1:-1]:
        before, after = source.at(tk - 1e-9), source.at(tk)
        np.testing.assert_allclose(before.twist, after.twist, atol=1e-6)
        np.testing.assert_allclose(before.accel, after.accel, rtol=1e-3, atol=1e-5)


@settings(max_examples=30, deadline=None)
@example(steps=[1.0] * 7 + [0.01171875], twists=False)  # (scipy's RotationSpline diverges: the C¹ fallback)
@given(st.lists(st.floats(0.01, 1.0), min_size=2, max_size=8), st.booleans())
def test_trajectory_passes_through_every_row(steps: list[float], twists: bool) -> None:
    rng = np.random.default_rng(len(steps))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    quats = rng.normal(size=(len(t), 4))
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    given = rng.normal(size=(len(t), 6)) if twists else None
    source = Trajectory(t, rng.normal(size=(len(t), 3)), quats, given)
    for k in range(len(t) - 1):
        ref = source.at(t[k])
        np.testing.assert_allclose(ref.pose.translation, source.positions[k], atol=1e-12)
        np.testing.assert_allclose(ref.pose.rotation, source.rotations[k], atol=1e-12)
        if given is not None:
            np.testing.assert_allclose(ref.twist, given[k], atol=1e-12)
        assert np.all(np.isfinite(ref.twist)) and np.all(np.isfinite(ref.accel))


def test_trajectory_velocity_columns_are_followed(tmp_path: Path) -> None:
    source, t = _random_trajectory(7, twists=True)
    header = "t,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz"
    rows = []
    for tk in t:
        ref = source.at(tk)
        rows.append([tk, *ref.pose.translation, *matrix_to_quat(ref.pose.rotation), *ref.twist])
    read = Trajectory.from_csv(_write(tmp_path / "ref.csv", rows, header))
    for tk in t[:-1]:
        np.testing.assert_allclose(read.at(tk).twist, source.at(tk).twist, atol=1e-9)
    ref = read.at(t[-1] - 1e-7)  # the end of the last segment reaches the last row's pose and twist
    np.testing.assert_allclose(ref.pose.rotation, source.rotations[-1], atol=1e-5)
    np.testing.assert_allclose(ref.twist, rows[-1][8:], atol=1e-4)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("t,x,y,z\n0,0,0,0\n", "header must be"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0,1,0,0,1,0,0,0\n", "strictly increasing"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,nan,0,0,1,0,0,0\n", "finite"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,a,0,0,1,0,0,0\n", "non-numeric"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,0,0,0,1,0\n", "every row needs 8"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,0,0,0,2,0,0,0\n", "not unit"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n", "≥ 2 rows"),
        ("t,x,y,z,qw,qx,qy,qz,vx,vy,vz\n0,0,0,0,1,0,0,0,0,0,0\n", "header must be"),
        ("t,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n0,0,0,0,1,0,0,0,0,0,0,0,0,0\n1,0,0,0,1,0,0,0\n", "needs 14"),
        ("", "header must be"),
    ],
)
def test_bad_trajectory_files_fail_with_one_clear_message(tmp_path: Path, content: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(SourceError, match=message):
        Trajectory.from_csv(path)


def test_make_source_specs(tmp_path: Path, arm: RobotModel) -> None:
    path = _write(tmp_path / "ref.csv", [[0, 0, 0, 0, 1, 0, 0, 0], [1, 1, 0, 0, 1, 0, 0, 0]])
    assert isinstance(make_source(f"trajectory:{path}", arm), Trajectory)
    with pytest.raises(SourceError, match="not found"):
        make_source(f"trajectory:{tmp_path / 'missing.csv'}", arm)
    with pytest.raises(SourceError, match="unknown source"):
        make_source("spiral", arm)


def _dh_ee_positions(source) -> np.ndarray:  # noqa: ANN001
    from robots.baxter.dh import DH_EE_IN_GRIPPER, from_world

    times = np.arange(0.0, source.duration, 0.01)
    return np.array([from_world(source.at(t).pose * DH_EE_IN_GRIPPER).translation for t in times])


def test_sofar_mat_reproduces_the_2020_arc(shared_data: Path) -> None:
    from robots import baxter

    model = baxter.load(limits="sofar")
    source = make_source(f"sofar-mat:{shared_data / 'sofar'}", model, np.zeros(7))
    assert source.duration == pytest.approx(5.01 + 1.0)
    p = _dh_ee_positions(source)
    radius = np.hypot(p[:, 0], p[:, 1])
    # a circle about the s0 axis; its radius drifts by the 7e-5 m between the URDF arm (start) and the DH
    # arm the recording was made for (robots/baxter/dh.py)
    assert np.ptp(radius) < 1e-4 and np.ptp(p[:, 2]) < 1e-9
    assert np.arctan2(p[-1, 1], p[-1, 0]) == pytest.approx(1.2000, abs=2e-4)  # §4.1: final θ = 1.2000 rad
    start, end = source.at(0.0), source.at(source.duration)
    turned = pin.log3(end.pose.rotation @ start.pose.rotation.T)
    assert np.linalg.norm(turned) == pytest.approx(1.20234, abs=1e-4)  # θ(501) of the recorded quaternions
    model.update(np.zeros(7))
    np.testing.assert_allclose(
        start.pose.translation, model.frame_pose("left_gripper").translation, atol=1e-12
    )
    # while sweeping, the twist is the rigid rotation about the s0 axis at 0.3 rad/s
    mid = source.at(3.0)
    np.testing.assert_allclose(np.linalg.norm(mid.twist[3:]), 0.3, atol=1e-4)


def test_sofar_mat_from_another_start_is_the_same_path_shifted(shared_data: Path) -> None:
    from robots import baxter

    model = baxter.load()
    folder = f"sofar-mat:{shared_data / 'sofar'}"
    q0 = baxter.neutral()
    source = make_source(folder, model, q0)
    model.update(q0)
    np.testing.assert_allclose(
        source.at(0.0).pose.translation, model.frame_pose("left_gripper").translation, atol=1e-12
    )
    # the recorded accelerations are integrated from the new start: the DH end effector's path is translated
    shift = _dh_ee_positions(source) - _dh_ee_positions(make_source(folder, model, np.zeros(7)))
    assert np.ptp(shift, axis=0).max() < 1e-12


def test_bad_sofar_folders_fail_with_one_clear_message(
    tmp_path: Path, shared_data: Path, arm: RobotModel
) -> None:
    from robots import baxter

    model = baxter.load()
    with pytest.raises(SourceError, match="ag1halfcircle.mat not found"):
        make_source(f"sofar-mat:{tmp_path}", model)
    for name in ("ag1", "wg1", "quatg1"):
        (tmp_path / f"{name}halfcircle.mat").write_bytes(
            (shared_data / "sofar" / f"{name}halfcircle.mat").read_bytes()
        )
    (tmp_path / "wg1halfcircle.mat").write_bytes(b"MATLAB 5.0 MAT-file, corrupt" + bytes(200))
    with pytest.raises(SourceError, match="cannot read variable 'wg1'"):
        make_source(f"sofar-mat:{tmp_path}", model)


def _turning_phone(path: Path) -> Path:
    """A level phone at rest, turning about the vertical at 0.3 rad/s for 1 s < t < 3 s (100 Hz)."""
    from estimators import Recording, write_imu_csv

    t = np.arange(400) * 0.01
    rate = np.where((t > 1.0) & (t < 3.0), 0.3, 0.0)
    angle = np.cumsum(rate) * 0.01
    gyro = np.c_[np.zeros((400, 2)), rate]
    accel = np.tile([0.0, 0.0, 9.80665], (400, 1))
    quat = np.c_[np.cos(angle / 2), np.zeros((400, 2)), np.sin(angle / 2)]
    write_imu_csv(path, Recording.from_arrays("phone", t, gyro, accel, quat=quat))
    return path


def test_replay_turns_the_reference_with_the_device(tmp_path: Path) -> None:
    from robots import baxter

    model = baxter.load()
    q0 = baxter.neutral()
    source = make_source(f"replay:{_turning_phone(tmp_path / 'imu.csv')}", model, q0)
    assert source.duration == pytest.approx(3.99)
    model.update(q0)
    start = model.frame_pose("left_gripper")
    first = source.at(0.0)
    np.testing.assert_allclose(first.pose.homogeneous, start.homogeneous)  # aligned at the first sample
    for t, angle in [(0.5, 0.0), (2.0, 0.3), (3.9, 0.6)]:
        ref = source.at(t)
        turned = pin.log3(ref.pose.rotation @ start.rotation.T)
        assert np.linalg.norm(turned) == pytest.approx(angle, abs=5e-3)
        np.testing.assert_allclose(ref.pose.translation, start.translation)  # clutch released: no translation
        assert np.linalg.norm(ref.twist[3:]) == pytest.approx(0.3 if 1.0 < t < 3.0 else 0.0, abs=5e-3)


def test_replay_calibration_and_clutch(tmp_path: Path) -> None:
    from robots import baxter

    model = baxter.load()
    source = make_source(f"replay:{_turning_phone(tmp_path / 'imu.csv')}", model)
    assert source.calibrate(pin.SE3.Identity()) == "no IMU sample yet: start the session first"
    source.at(0.5)
    other = pin.SE3(pin.exp3(np.array([0.0, 0.5, 0.0])), np.array([0.7, 0.4, 0.2]))
    assert source.calibrate(other).startswith("calibrated")
    ref = source.at(0.6)
    np.testing.assert_allclose(ref.pose.translation, other.translation)
    np.testing.assert_allclose(ref.pose.rotation, other.rotation, atol=1e-6)
    assert source.clutch(True).startswith("clutch engaged") and source.pipeline.translation.engaged
    assert source.clutch(False).startswith("clutch released") and not source.pipeline.translation.engaged


def test_replay_of_the_2020_phone_output(shared_data: Path) -> None:
    from robots import baxter

    source = make_source(f"replay:{shared_data / 'sofar'}", baxter.load(), baxter.neutral())
    refs = [source.at(t) for t in np.arange(0.0, source.duration, 0.05)]
    assert all(r is not None and np.all(np.isfinite(r.pose.homogeneous)) for r in refs)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("missing.csv", None, "no such file"),
        ("imu.csv", "t,gx,gy\n0,1,2\n", "missing column"),
        ("trip.bag", "not a bag at all" * 10, "replay: .*trip.bag: File magic is invalid"),
        ("trip.json", "{not json", "replay: .*trip.json: Expecting property name"),
    ],
)
def test_bad_recordings_fail_with_one_clear_message(
    tmp_path: Path, name: str, content: str | None, message: str
) -> None:
    from robots import baxter

    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(SourceError, match=message) as info:
        make_source(f"replay:{path}", baxter.load())
    assert "\n" not in str(info.value)
