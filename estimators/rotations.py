"""Unit-quaternion helpers, scalar first ``(w, x, y, z)``, sensor→world (``v_world = R(q)·v_sensor``).

Plain numpy on one quaternion at a time (the per-sample hot path); most also work row-wise on (N, 4) arrays
for the benchmarks. Conversions to SciPy's ``(x, y, z, w)`` order happen only in the readers.
"""

from __future__ import annotations

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
_CONJUGATE = np.array([1.0, -1.0, -1.0, -1.0])


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of two quaternions (4,) or row-wise of (N, 4) arrays (broadcasting)."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if p.ndim == 1 and q.ndim == 1:  # the per-sample path: plain floats, no array reshuffling
        pw, px, py, pz = p.tolist()
        qw, qx, qy, qz = q.tolist()
        return np.array(
            [
                pw * qw - px * qx - py * qy - pz * qz,
                pw * qx + px * qw + py * qz - pz * qy,
                pw * qy - px * qz + py * qw + pz * qx,
                pw * qz + px * qy - py * qx + pz * qw,
            ]
        )
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (= inverse of a unit quaternion), (4,) or (N, 4)."""
    return np.asarray(q, dtype=float) * _CONJUGATE


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """``q / |q|`` with the scalar part made non-negative (one representative of ±q)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Exponential map: the quaternion of a rotation vector (3,) [rad] (axis · angle); exact at 0."""
    angle = float(np.sqrt(rotvec @ rotvec))
    half = 0.5 * angle
    # sin(half)/angle written so that it is exact (0.5) at angle = 0
    scale = 0.5 if angle < 1e-8 else np.sin(half) / angle
    return np.array([np.cos(half), *(scale * rotvec)])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Log map: the rotation vector (3,) [rad] of a quaternion, angle in [0, π]; robust at 0 and near π."""
    q = quat_normalize(q)
    vector_norm = float(np.linalg.norm(q[1:]))
    angle = 2.0 * np.arctan2(vector_norm, q[0])
    if vector_norm < 1e-12:
        return 2.0 * q[1:]
    return q[1:] * (angle / vector_norm)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (4,), or (N, 3, 3) of (N, 4)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) of a rotation matrix (3, 3) (Shepperd's method: stable for every rotation)."""
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    k = int(np.argmax([trace, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    return quat_normalize(np.array(q))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q)·v`` for a unit quaternion (4,) and a vector (3,)."""
    return quat_to_matrix(q) @ np.asarray(v, dtype=float)


def quat_yaw(q: np.ndarray) -> float:
    """Heading [rad] of a sensor→world quaternion: the angle about world z of the rotated sensor x axis."""
    w, x, y, z = q
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_about_z(angle: float) -> np.ndarray:
    """The rotation by ``angle`` [rad] about the world z axis."""
    return np.array([np.cos(0.5 * angle), 0.0, 0.0, np.sin(0.5 * angle)])


def quat_from_gravity(specific_force: np.ndarray) -> np.ndarray:
    """The zero-heading sensor→world quaternion whose world z axis is along the measured specific force (3,)
    (the tilt of a still sensor); the shortest rotation taking the sensor's up-reading to world +z."""
    up = specific_force / np.linalg.norm(specific_force)
    # rotation taking `up` (sensor frame) to e_z: axis up × e_z, half-angle trick for stability
    half = np.array([1.0 + up[2], up[1], -up[0], 0.0])
    if half[0] < 1e-9:  # sensor upside down: rotate π about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    return half / np.linalg.norm(half)
