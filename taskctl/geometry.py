"""Rotation and pose errors, and quaternion helpers.

Conventions:
- The rotation error of a reference ``R_ref`` w.r.t. the current ``R_cur`` is the rotation vector (log map) of
  ``R_ref · R_curᵀ``, expressed in the base frame [rad]. Commanding ``ω = ω_ref + K·ρ`` turns the frame toward
  the reference. It is computed with Pinocchio's ``log3``, exact at 0 and near π (no arccos of the trace).
- The pose error is ``[p_ref − p; ρ]`` (6,), base frame [m; rad].
- Quaternions are ``(w, x, y, z)``, unit; they appear at the edges only.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rotation_error(R_ref: np.ndarray, R_cur: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of ``R_ref · R_curᵀ`` in the base frame [rad], norm in [0, π]."""
    return pin.log3(R_ref @ R_cur.T)


def pose_error(ref: pin.SE3, cur: pin.SE3) -> np.ndarray:
    """``[p_ref − p_cur; rotation_error(R_ref, R_cur)]`` (6,), base frame [m; rad]."""
    error = np.empty(6)
    np.subtract(ref.translation, cur.translation, out=error[:3])
    error[3:] = pin.log3(ref.rotation.dot(cur.rotation.T))
    return error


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
