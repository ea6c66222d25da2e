"""Rotation and pose errors, and quaternion helpers.

Conventions:
- The rotation error of a reference ``R_ref`` w.r.t. the current ``R_cur`` is the rotation vector (log map) of
  ``R_ref · R_curᵀ``, expressed in the base frame [rad]. Commanding ``ω = ω_ref + K·ρ`` turns the frame toward
  the reference. It is computed (compiled: every tracking task needs it at every tick) through the unit
  quaternion, exact at 0 and near π (no arccos of the trace).
- The pose error is ``[p_ref − p; ρ]`` (6,), base frame [m; rad].
- Quaternions are ``(w, x, y, z)``, unit; they appear at the edges only.
- A point's Jacobian is ``[linear; angular]`` in the base frame at the point (Pinocchio's
  LOCAL_WORLD_ALIGNED), from the joints' Jacobians in the WORLD frame (Pinocchio's ``data.J``: each column a
  joint's unit twist, its linear part the velocity of the point at the base origin).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit


def rotation_error(R_ref: np.ndarray, R_cur: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of ``R_ref · R_curᵀ`` in the base frame [rad], norm in [0, π]."""
    out = np.empty(3)
    _rotation_error(np.asarray(R_ref, dtype=float), np.asarray(R_cur, dtype=float), out)
    return out


def pose_error(ref: pin.SE3, cur: pin.SE3) -> np.ndarray:
    """``[p_ref − p_cur; rotation_error(R_ref, R_cur)]`` (6,), base frame [m; rad]."""
    error = np.empty(6)
    pose_error_into(ref.rotation, ref.translation, cur.rotation, cur.translation, error)
    return error


@njit(cache=True)
def pose_error_into(
    R_ref: np.ndarray, p_ref: np.ndarray, R_cur: np.ndarray, p_cur: np.ndarray, out: np.ndarray
) -> None:
    """:func:`pose_error` from rotations (3×3) and translations (3,) [m], into ``out`` (6,) [m; rad]."""
    for i in range(3):
        out[i] = p_ref[i] - p_cur[i]
    _rotation_error(R_ref, R_cur, out[3:])


@njit(cache=True)
def _row_dot(A: np.ndarray, i: int, B: np.ndarray, j: int) -> float:
    """Row i of A dotted with row j of B (3 columns): entry (i, j) of ``A·Bᵀ``."""
    return A[i, 0] * B[j, 0] + A[i, 1] * B[j, 1] + A[i, 2] * B[j, 2]


@njit(cache=True)
def _rotation_error(R_ref: np.ndarray, R_cur: np.ndarray, out: np.ndarray) -> None:
    """The log map of ``R = R_ref · R_curᵀ`` into ``out`` (3,) [rad]: its unit quaternion by Shepperd's
    method (from the largest of the trace and the diagonal, so no square root of a small number), then the
    angle ``2·atan2(‖v‖, w)`` with ``w ≥ 0``: exact at 0 and near π alike (no arccos of the trace)."""
    r00, r01, r02 = _row_dot(R_ref, 0, R_cur, 0), _row_dot(R_ref, 0, R_cur, 1), _row_dot(R_ref, 0, R_cur, 2)
    r10, r11, r12 = _row_dot(R_ref, 1, R_cur, 0), _row_dot(R_ref, 1, R_cur, 1), _row_dot(R_ref, 1, R_cur, 2)
    r20, r21, r22 = _row_dot(R_ref, 2, R_cur, 0), _row_dot(R_ref, 2, R_cur, 1), _row_dot(R_ref, 2, R_cur, 2)
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        s = 2.0 * np.sqrt(max(1.0 + trace, 0.0))
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * np.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 >= r22:
        s = 2.0 * np.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * np.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    norm = np.sqrt(x * x + y * y + z * z)
    scale = 2.0 * np.arctan2(norm, w) / norm if norm > 0.0 else 0.0
    out[0], out[1], out[2] = scale * x, scale * y, scale * z


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion ``(w, x, y, z)``; the quaternion is normalised first.

    Raises:
        ValueError: if the quaternion is not a finite 4-vector of non-negligible norm.
    """
    w, x, y, z = _unit_quaternion(quat_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w ≥ 0`` of a rotation matrix (3, 3).

    Raises:
        ValueError: if ``R`` is not a finite 3×3 rotation matrix (orthonormal to 1e-6, determinant +1).
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"a rotation matrix must be a finite 3x3 array, got shape {R.shape}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise ValueError("matrix is not a proper rotation (RᵀR ≠ I or det ≤ 0)")
    coeffs = pin.Quaternion(R).coeffs()  # (x, y, z, w)
    quat = np.array([coeffs[3], coeffs[0], coeffs[1], coeffs[2]])
    return quat if quat[0] >= 0 else -quat


def _unit_quaternion(quat_wxyz: np.ndarray) -> np.ndarray:
    quat = np.asarray(quat_wxyz, dtype=float)
    if quat.shape != (4,) or not np.all(np.isfinite(quat)):
        raise ValueError(f"a quaternion must be a finite (w, x, y, z) 4-vector, got {quat!r}")
    norm = np.linalg.norm(quat)
    if norm < 1e-9:
        raise ValueError("a quaternion of (near) zero norm is not a rotation")
    return quat / norm


@njit(cache=True)
def point_jacobian_into(J_world: np.ndarray, columns: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """The Jacobian (6×n) of the point ``p`` (3,) [m] moved by the joints ``columns`` (n booleans) into
    ``out``: ``[v − p × ω; ω]`` of each such column ``[v; ω]`` of ``J_world``, zero in the others (the
    arithmetic of Pinocchio's ``getFrameJacobian``, to the bit)."""
    for c in range(J_world.shape[1]):
        if not columns[c]:
            for r in range(6):
                out[r, c] = 0.0
            continue
        wx, wy, wz = J_world[3, c], J_world[4, c], J_world[5, c]
        out[0, c] = J_world[0, c] - (p[1] * wz - p[2] * wy)
        out[1, c] = J_world[1, c] - (p[2] * wx - p[0] * wz)
        out[2, c] = J_world[2, c] - (p[0] * wy - p[1] * wx)
        out[3, c], out[4, c], out[5, c] = wx, wy, wz
