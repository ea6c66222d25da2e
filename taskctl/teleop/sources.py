"""End-effector reference sources (``taskctl.reference.ReferenceSource``) and ``make_source``.

Every source gives poses of the tracked frame (``left_gripper`` by default) in the robot base frame, twists
``[v; ω]`` and accelerations ``[a; α]`` in the base frame at the frame's origin, on a clock that starts at 0.

Specs: ``halfcircle``, ``trajectory:FILE`` (CSV ``t,x,y,z,qw,qx,qy,qz[,vx,vy,vz,wx,wy,wz]``),
``sofar-mat:DIR`` (the 2020 test's ``ag1/wg1/quatg1halfcircle.mat``) and ``replay:FILE`` (an IMU recording
through the estimator pipeline).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline, CubicSpline
from scipy.io import loadmat
from scipy.spatial.transform import Rotation, RotationSpline

from estimators import Pipeline, PipelineConfig, Recording, read_recording
from robots.baxter.dh import DH_BASE_IN_WORLD, DH_EE_IN_GRIPPER
from taskctl.model import RobotModel
from taskctl.reference import Reference, ReferenceSource
from taskctl.teleop.hold import LIVE_SAMPLE_PERIOD, HoldClutch, read_hold_column

EE_FRAME = "left_gripper"
TRAJECTORY_HEADER = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
TWIST_HEADER = ("vx", "vy", "vz", "wx", "wy", "wz")


class SourceError(ValueError):
    """A reference source cannot be built from its input (missing file, bad columns, corrupt data)."""


def _check_time(t: float) -> float:
    t = float(t)
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"source time must be finite and non-negative, got {t}")
    return t


class HalfCircle:
    """The 2020 half-circle test re-created natively (``research/sofar.md`` §4.1).

    The frame rests for ``rest_before`` seconds, is swept about a fixed axis by ``angle`` rad at ``rate``
    rad/s (a rigid rotation of its start pose about that axis), then rests for ``rest_after`` seconds. Pose,
    twist and acceleration are analytic; the twist steps at motion onset and stop.

    Args:
        start: the frame's start pose in the base frame.
        center: a point of the rotation axis [m], base frame.
        axis: direction of the rotation axis (normalised here), base frame.
    """

    def __init__(
        self,
        start: pin.SE3,
        center: np.ndarray,
        axis: np.ndarray,
        angle: float = 1.2,
        rate: float = 0.3,
        rest_before: float = 1.0,
        rest_after: float = 1.0,
    ) -> None:
        axis = np.asarray(axis, dtype=float)
        norm = np.linalg.norm(axis)
        if axis.shape != (3,) or not math.isfinite(norm) or norm < 1e-9:
            raise ValueError(f"axis must be a non-zero finite 3-vector, got {axis}")
        if not (rate > 0 and angle > 0 and rest_before >= 0 and rest_after >= 0):
            raise ValueError("angle and rate must be positive, rests non-negative")
        self.start = pin.SE3(start)
        self.center = np.asarray(center, dtype=float)
        self.axis = axis / norm
        self._cross = pin.skew(self.axis)  # axis × w = _cross · w
        self._rotation, self._offset = self.start.rotation, self.start.translation - self.center
        self.angle, self.rate = float(angle), float(rate)
        self.rest_before = float(rest_before)
        self.sweep_time = self.angle / self.rate
        self.duration = self.rest_before + self.sweep_time + float(rest_after)

    @classmethod
    def from_model(
        cls, model: RobotModel, q0: np.ndarray, frame: str = EE_FRAME, joint: str = "left_s0", **kwargs: float
    ) -> HalfCircle:
        """The sweep of ``frame`` about ``joint``'s axis, starting from the model's pose at ``q0``.

        The axis is read from the frame Jacobian's column of ``joint`` (direction = angular part ω, point =
        ``p − v × ω`` with ``v`` the linear part), so it holds for any revolute joint of any model.
        """
        model.update(model.check_q(q0))
        start = model.frame_pose(frame)
        column = model.frame_jacobian(frame)[:, model.joint_names.index(joint)]
        axis = column[3:] / np.linalg.norm(column[3:])
        center = start.translation - np.cross(column[:3], axis)
        return cls(start, center, axis, **kwargs)

    def at(self, t: float) -> Reference:
        t = _check_time(t)
        moving = self.rest_before <= t < self.rest_before + self.sweep_time
        theta = min(max((t - self.rest_before) * self.rate, 0.0), self.angle)
        rotation = pin.exp3(self.axis * theta)
        arm = rotation.dot(self._offset)
        pose = pin.SE3(rotation.dot(self._rotation), self.center + arm)
        speed = self.rate if moving else 0.0  # ω = speed · axis
        twist, accel = np.zeros(6), np.zeros(6)
        twist[:3] = speed * self._cross.dot(arm)  # ω × arm
        twist[3:] = speed * self.axis
        accel[:3] = speed * self._cross.dot(twist[:3])  # ω × v
        return Reference(t, pose, twist, accel)


class Trajectory:
    """A reference read from a CSV file with header ``t,x,y,z,qw,qx,qy,qz`` (seconds, metres, unit
    quaternion frame→base), strictly increasing ``t``, optionally followed by the velocity columns
    ``vx,vy,vz,wx,wy,wz`` (twist [m/s, rad/s], base frame, at the frame's origin).

    The pose passes exactly through every row and moves C² in between: the position along
    ``scipy.interpolate.CubicSpline`` (not-a-knot ends), the orientation along
    ``scipy.spatial.transform.RotationSpline`` (continuous angular rate and acceleration); twist and
    acceleration are the analytic derivatives of that pose, so the three agree. With velocity columns the
    segments are cubic Hermite instead (position and rotation vector), through every row's pose and twist (C¹;
    the acceleration is piecewise linear). The clock starts at the first row; after the last row the pose is
    held at rest.
    """

    def __init__(
        self,
        t: np.ndarray,
        positions: np.ndarray,
        quaternions: np.ndarray,
        twists: np.ndarray | None = None,
    ) -> None:
        t = np.asarray(t, dtype=float)
        positions = np.asarray(positions, dtype=float)
        quaternions = np.asarray(quaternions, dtype=float)
        n = len(t)
        if n < 2 or positions.shape != (n, 3) or quaternions.shape != (n, 4):
            raise SourceError(
                f"a trajectory needs ≥ 2 rows of t (n), position (n, 3), quaternion (n, 4); got {n}"
            )
        if twists is not None:
            twists = np.asarray(twists, dtype=float)
            if twists.shape != (n, 6):
                raise SourceError(f"trajectory twists must be (n, 6), got {twists.shape}")
        arrays = (t, positions, quaternions) if twists is None else (t, positions, quaternions, twists)
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise SourceError("trajectory values must be finite (found NaN or inf)")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise SourceError(
                f"trajectory t must be strictly increasing (row {k + 2}: {t[k + 1]} after {t[k]})"
            )
        norms = np.linalg.norm(quaternions, axis=1)
        if np.any(np.abs(norms - 1) > 1e-2):
            k = int(np.argmax(np.abs(norms - 1)))
            raise SourceError(f"trajectory quaternion of row {k + 1} is not unit (norm {norms[k]:.4f})")
        self.t0 = t[0]
        self.times = t - t[0]
        self.positions = positions
        unit = quaternions / norms[:, None]
        self.rotations = np.array([pin.Quaternion(*qt).toRotationMatrix() for qt in unit])
        if twists is None:
            self._position_coeffs = CubicSpline(self.times, positions).c
            self._rotvec_coeffs = _rotation_spline(self.times, self.rotations)
        else:
            self._position_coeffs = CubicHermiteSpline(self.times, positions, twists[:, :3]).c
            self._rotvec_coeffs = _rotation_hermite(self.times, self.rotations, twists[:, 3:])
        self.duration = float(self.times[-1])

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """Read and validate a trajectory CSV; ``SourceError`` with the reason otherwise."""
        path = Path(path)
        if not path.is_file():
            raise SourceError(f"trajectory file not found: {path}")
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
        header = tuple(c.strip() for c in rows[0]) if rows else ()
        if header not in (TRAJECTORY_HEADER, TRAJECTORY_HEADER + TWIST_HEADER):
            raise SourceError(
                f"{path}: header must be {','.join(TRAJECTORY_HEADER)}[,{','.join(TWIST_HEADER)}], "
                f"got {','.join(header)!r}"
            )
        body = [row for row in rows[1:] if row]
        for number, row in enumerate(body, start=2):
            if len(row) != len(header):
                raise SourceError(f"{path}: every row needs {len(header)} values (line {number})")
        try:
            data = np.array([[float(c) for c in row] for row in body], dtype=float).reshape(-1, len(header))
        except ValueError as exc:
            raise SourceError(f"{path}: non-numeric value ({exc})") from None
        twists = data[:, 8:14] if len(header) > 8 else None
        try:
            return cls(data[:, 0], data[:, 1:4], data[:, 4:8], twists)
        except SourceError as exc:
            raise SourceError(f"{path}: {exc}") from None

    def at(self, t: float) -> Reference:
        t = _check_time(t)
        if t >= self.duration:
            return Reference(t, pin.SE3(self.rotations[-1], self.positions[-1]))
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        s = t - self.times[k]
        p, v, a = _cubic(self._position_coeffs[:, k], s)
        theta, theta_dot, theta_ddot = _cubic(self._rotvec_coeffs[:, k], s)
        rotation = self.rotations[k] @ pin.exp3(theta)
        omega_body = pin.Jexp3(theta) @ theta_dot
        alpha_body = _angular_acceleration(theta, theta_dot, theta_ddot)
        twist = np.concatenate([v, rotation @ omega_body])
        accel = np.concatenate([a, rotation @ alpha_body])  # d/dt(R·ω_b) = R·ω̇_b (ω_b × ω_b = 0)
        return Reference(t, pin.SE3(rotation, p), twist, accel)


def _cubic(c: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second derivative at ``s`` of a cubic with coefficients ``c`` (4, m), highest power
    first (``scipy.interpolate.PPoly`` order)."""
    value = ((c[0] * s + c[1]) * s + c[2]) * s + c[3]
    rate = (3.0 * c[0] * s + 2.0 * c[1]) * s + c[2]
    return value, rate, 6.0 * c[0] * s + 2.0 * c[1]


def _rotation_spline(times: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """Coefficients (4, n − 1, 3) of the rotation vector θ of each segment, ``R(t) = R_k·exp(θ(t))`` with
    θ(t_k) = 0: scipy's ``RotationSpline`` (C²). Its iteration for a continuous angular acceleration can
    diverge (large rotations between rows at very uneven spacing, e.g. 1 s then 0.01 s); then cubic Hermite
    segments (C¹) through the rows with the rates of a three-point estimate (:func:`_row_rates`)."""
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # (the divergence is handled below)
            coeffs = RotationSpline(times, Rotation.from_matrix(rotations)).interpolator.c
    except ValueError:  # (scipy's banded solve was handed NaN)
        coeffs = None
    if coeffs is not None and np.all(np.isfinite(coeffs)):
        return coeffs
    return _rotation_hermite(times, rotations, _row_rates(times, rotations))


def _row_rates(times: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """Base-frame angular velocity (n, 3) [rad/s] at each row: the time-weighted mean of the two adjacent
    segments' constant rates (the one segment's at the ends)."""
    steps = np.diff(times)
    segment = np.array(
        [rotations[k] @ pin.log3(rotations[k].T @ rotations[k + 1]) / steps[k] for k in range(len(steps))]
    )  # (the base-frame rate of each segment's geodesic, at its start)
    rates = np.empty((len(times), 3))
    rates[0], rates[-1] = segment[0], segment[-1]
    for k in range(1, len(times) - 1):
        before, after = steps[k - 1], steps[k]
        rates[k] = (segment[k - 1] * after + segment[k] * before) / (before + after)
    return rates


def _rotation_hermite(times: np.ndarray, rotations: np.ndarray, omegas: np.ndarray) -> np.ndarray:
    """Cubic Hermite coefficients (4, n − 1, 3) of the rotation vector θ of each segment, ``R(t) =
    R_k·exp(θ(t))``, through ``R_k`` and ``R_{k+1}`` with base-frame angular velocities ``omegas`` at both
    ends (body rate ``ω_b = Jexp3(θ)·θ̇``)."""
    count = len(times) - 1
    coeffs = np.zeros((4, count, 3))
    for k in range(count):
        h = times[k + 1] - times[k]
        end = pin.log3(rotations[k].T @ rotations[k + 1])
        m0 = rotations[k].T @ omegas[k]
        m1 = pin.Jlog3(pin.exp3(end)) @ (rotations[k + 1].T @ omegas[k + 1])
        coeffs[0, k] = (h * (m0 + m1) - 2.0 * end) / h**3
        coeffs[1, k] = (3.0 * end - h * (2.0 * m0 + m1)) / h**2
        coeffs[2, k] = m0
    return coeffs


def _angular_acceleration(theta: np.ndarray, rate: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Body-frame angular acceleration d/dt(Jexp3(θ)·θ̇) of ``R_k·exp(θ)`` [rad/s²].

    With ``x = |θ|``, ``Jexp3(θ)·θ̇ = θ̇ − a(x)·θ×θ̇ + b(x)·θ×(θ×θ̇)``, ``a = (1 − cos x)/x²``,
    ``b = (x − sin x)/x³``; its derivative is ``Jexp3(θ)·θ̈ − ȧ·θ×θ̇ + ḃ·θ×(θ×θ̇) + b·θ̇×(θ×θ̇)`` with
    ``ȧ = a'(x)/x·θ·θ̇``, ``ḃ = b'(x)/x·θ·θ̇`` (Taylor series below x = 1e-2)."""
    x2 = float(theta @ theta)
    x = math.sqrt(x2)
    if x < 1e-2:
        b = 1.0 / 6.0 - x2 / 120.0
        da, db = -1.0 / 12.0 + x2 / 180.0, -1.0 / 60.0 + x2 / 1260.0
    else:
        sin, cos = math.sin(x), math.cos(x)
        b = (x - sin) / (x2 * x)
        da, db = (
            (x * sin - 2.0 * (1.0 - cos)) / (x2 * x2),
            (x * (1.0 - cos) - 3.0 * (x - sin)) / (x2 * x2 * x),
        )
    theta_x_rate = pin.skew(theta) @ rate
    dot = float(theta @ rate)
    return (
        pin.Jexp3(theta) @ accel
        - da * dot * theta_x_rate
        + db * dot * (pin.skew(theta) @ theta_x_rate)
        + b * (pin.skew(rate) @ theta_x_rate)
    )


class SofarMat:
    """The 2020 half-circle input (``ag1/wg1/quatg1halfcircle.mat``: acceleration, angular velocity and
    orientation of the DH end effector at 100 Hz in the DH base frame, quaternion rows w, x, y, z) turned into
    ``left_gripper`` references in the base frame (``research/sofar.md`` §3.7, §4.1).

    The position is integrated as in the 2020 halfcircle node (the first sample holds, then
    ``x += v·dt + ½·a·dt²``, ``v += a·dt``, dt = 0.01 s), but from the DH end effector's actual position at
    the start configuration (not a hard-coded one, B16), and the orientation is the recorded rotation since
    the first sample applied to the start orientation; both are mapped into the base frame with
    ``robots.baxter.dh``'s fixed transforms and moved from the DH end effector to ``left_gripper``. Samples
    are held for one period each; after the last one the pose is held for ``rest`` seconds.

    Args:
        accel, omega: (N, 3) DH-base-frame acceleration [m/s²] and angular velocity [rad/s].
        quat: (N, 4) DH end-effector orientation ``(w, x, y, z)`` in the DH base frame.
        start: the ``left_gripper`` pose at the start configuration (base frame).
    """

    period = 0.01

    def __init__(
        self, accel: np.ndarray, omega: np.ndarray, quat: np.ndarray, start: pin.SE3, rest: float = 1.0
    ) -> None:
        n = len(accel)
        if n < 1 or accel.shape != (n, 3) or omega.shape != (n, 3) or quat.shape != (n, 4):
            raise SourceError(
                f"need (N, 3) accel and omega and (N, 4) quaternions, got {accel.shape}, "
                f"{omega.shape}, {quat.shape}"
            )
        if not (np.all(np.isfinite(accel)) and np.all(np.isfinite(omega)) and np.all(np.isfinite(quat))):
            raise SourceError("the recording has NaN or inf values")
        base = DH_BASE_IN_WORLD.rotation
        tool_start = start * DH_EE_IN_GRIPPER  # the DH end effector at the start, base frame
        x = DH_BASE_IN_WORLD.actInv(tool_start).translation.copy()
        v = np.zeros(3)
        first = pin.Quaternion(*quat[0]).normalized().toRotationMatrix()
        self.poses: list[pin.SE3] = []
        self.twists = np.zeros((n, 6))
        self.accels = np.zeros((n, 6))
        lever = -DH_EE_IN_GRIPPER.translation  # left_gripper's origin in the DH end-effector frame
        for k in range(n):
            if k > 0:
                x = x + v * self.period + 0.5 * accel[k] * self.period**2
                v = v + accel[k] * self.period
            turned = pin.Quaternion(*quat[k]).normalized().toRotationMatrix() @ first.T
            rotation = base @ turned @ base.T @ tool_start.rotation
            arm = rotation @ lever
            w = base @ omega[k]
            vel = base @ v + np.cross(w, arm)
            self.poses.append(pin.SE3(rotation, DH_BASE_IN_WORLD.act(x) + arm))
            self.twists[k] = np.concatenate([vel, w])
            self.accels[k, :3] = base @ accel[k] + np.cross(w, np.cross(w, arm))
        self.duration = (n - 1) * self.period + rest

    @classmethod
    def from_dir(cls, folder: str | Path, start: pin.SE3) -> SofarMat:
        """Read ``ag1/wg1/quatg1halfcircle.mat`` in ``folder``; ``SourceError`` with the reason otherwise."""
        folder = Path(folder)
        arrays = {}
        for name, rows in (("ag1", 3), ("wg1", 3), ("quatg1", 4)):
            path = folder / f"{name}halfcircle.mat"
            if not path.is_file():
                raise SourceError(f"sofar-mat: {path} not found")
            try:
                value = np.asarray(loadmat(str(path))[name], dtype=float)
            except (ValueError, KeyError, TypeError, OSError) as exc:
                raise SourceError(f"sofar-mat: cannot read variable {name!r} of {path} ({exc})") from None
            if value.ndim != 2 or value.shape[0] != rows:
                raise SourceError(f"sofar-mat: {path} holds a {value.shape} matrix, expected {rows}×N")
            arrays[name] = value.T
        if len({len(a) for a in arrays.values()}) != 1:
            raise SourceError(f"sofar-mat: the three files have different sample counts in {folder}")
        return cls(arrays["ag1"], arrays["wg1"], arrays["quatg1"], start)

    def at(self, t: float) -> Reference:
        t = _check_time(t)
        k = min(int(t / self.period + 1e-9), len(self.poses) - 1)
        if t > (len(self.poses) - 1) * self.period + self.period:
            return Reference(t, self.poses[-1])
        return Reference(t, self.poses[k], self.twists[k].copy(), self.accels[k].copy())


class Replay:
    """An IMU recording (project CSV, ROS bag, Sensor Logger JSON, the 2020 output folder, BROAD HDF5) played
    through ``estimators.Pipeline`` on the recording's own timestamps.

    The device is taken as aligned with the end effector at the first sample (the pipeline is calibrated
    there with ``start``, the frame's start pose); the ``calibration`` command re-aligns it with the current
    end-effector pose at any time. Translation follows the device only while the clutch is engaged (``clutch
    on``); released, the reference position holds. The pipeline rejects and counts bad samples.

    Args:
        recording: the validated recording.
        start: the tracked frame's pose at the start configuration (base frame).
        pipeline: the estimator pipeline (default: VQF orientation at the recording's sample period).
        hold: per sample, whether the phone's hold button was pressed (the ``hold`` column a live phone
            session records); with it the clutch follows the recording through ``HoldClutch``, as it did live.
    """

    def __init__(
        self,
        recording: Recording,
        start: pin.SE3,
        pipeline: Pipeline | None = None,
        hold: np.ndarray | None = None,
    ) -> None:
        self.recording = recording
        self.start = pin.SE3(start)
        period = recording.sample_period if hold is None else LIVE_SAMPLE_PERIOD  # the live pipeline's
        self.pipeline = pipeline or Pipeline(PipelineConfig(sample_period=period))
        self.hold = None if hold is None else np.asarray(hold, dtype=bool)
        self._clutch = None if hold is None else HoldClutch(self.pipeline, self.start)
        if self.hold is not None and self.hold.shape != recording.t.shape:
            raise SourceError(f"hold has {self.hold.size} values for {recording.t.size} samples")
        self.samples = list(recording.samples())
        self.t0 = float(recording.t[0])
        self.duration = float(recording.t[-1] - self.t0)
        self._next = 0
        self._last: Reference | None = None

    @classmethod
    def from_file(cls, path: str | Path, start: pin.SE3) -> Replay:
        """Read a recording (format by extension, see ``estimators.read_recording``); ``SourceError`` on a
        missing, unreadable or corrupt file."""
        try:
            recording = read_recording(path)
            hold = read_hold_column(path) if Path(path).suffix.lower() == ".csv" else None
        except Exception as exc:  # noqa: BLE001 - readers of bags and JSON raise many kinds; one message
            raise SourceError(
                f"replay: {exc}" if str(path) in str(exc) else f"replay: {path}: {exc}"
            ) from None
        return cls(recording, start, hold=None if hold is None else hold[recording.index])

    def at(self, t: float) -> Reference | None:
        t = _check_time(t)
        while self._next < len(self.samples) and self.samples[self._next].t - self.t0 <= t + 1e-9:
            sample = self.samples[self._next]
            self._next += 1
            if self._clutch is not None and self.hold is not None:
                self._last = self._clutch.update(sample, bool(self.hold[self._next - 1])) or self._last
                continue
            reference = self.pipeline.update(sample)
            if self._next == 1:  # aligned at the first sample: the reference is the start pose, at rest
                self.pipeline.calibrate(self.start)
                reference = Reference(sample.t - self.t0, self.start) if reference is None else reference
            self._last = reference
        return self._last

    def calibrate(self, ee_pose: pin.SE3) -> str:
        if self.pipeline.orientation is None:
            return "no IMU sample yet: start the session first"
        if self._clutch is not None:
            self._clutch.release()
            self._clutch.anchor(ee_pose)
        else:
            self.pipeline.calibrate(ee_pose)
        return "calibrated: the device is now aligned with the end effector"

    def clutch(self, engaged: bool) -> str:
        self.pipeline.clutch(engaged)
        return (
            "clutch engaged: translation follows the device" if engaged else "clutch released: position holds"
        )


def make_source(spec: str, model: RobotModel, q0: np.ndarray | None = None) -> ReferenceSource:
    """Build a source from its spec (see the module docstring). ``q0`` [rad] is the start configuration
    (default: the model's neutral one). Raises ``SourceError`` with one clear message for bad input."""
    q0 = model.neutral() if q0 is None else model.check_q(q0)
    kind, _, arg = spec.partition(":")
    if kind == "halfcircle" and not arg:
        return HalfCircle.from_model(model, q0)
    if kind == "trajectory" and arg:
        return Trajectory.from_csv(arg)
    if kind in ("sofar-mat", "replay") and arg:
        model.update(q0)
        start = model.frame_pose(EE_FRAME)
        return SofarMat.from_dir(arg, start) if kind == "sofar-mat" else Replay.from_file(arg, start)
    raise SourceError(
        f"unknown source {spec!r}; use halfcircle, trajectory:FILE, sofar-mat:DIR or replay:FILE"
    )
