"""Quaternion helpers against SciPy (scalar-last there) as the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from estimators.rotations import (
    quat_about_z,
    quat_conjugate,
    quat_from_gravity,
    quat_from_matrix,
    quat_from_rotvec,
    quat_multiply,
    quat_rotate,
    quat_to_matrix,
    quat_to_rotvec,
    quat_yaw,
)

unit = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1)


def wxyz(rotation: Rotation) -> np.ndarray:
    x, y, z, w = rotation.as_quat()
    return np.array([w, x, y, z])


def scipy_rotation(q: np.ndarray) -> Rotation:
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


@settings(max_examples=200)
@given(unit, unit)
def test_product_and_matrix_match_scipy(a: list[float], b: list[float]) -> None:
    p, q = np.array(a) / np.linalg.norm(a), np.array(b) / np.linalg.norm(b)
    expected = (scipy_rotation(p) * scipy_rotation(q)).as_matrix()
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(p, q)), expected, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(p), scipy_rotation(p).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(quat_rotate(p, np.array([1.0, 2.0, 3.0])), scipy_rotation(p).apply([1, 2, 3]))
    back = quat_from_matrix(quat_to_matrix(p))
    assert min(np.linalg.norm(back - p), np.linalg.norm(back + p)) < 1e-9


def test_batch_forms_equal_single_forms() -> None:
    qs = Rotation.random(5, random_state=1).as_quat()[:, [3, 0, 1, 2]]
    ps = Rotation.random(5, random_state=2).as_quat()[:, [3, 0, 1, 2]]
    batch = quat_multiply(qs, ps)
    for i in range(5):
        np.testing.assert_allclose(batch[i], quat_multiply(qs[i], ps[i]), atol=1e-15)
        np.testing.assert_allclose(quat_to_matrix(qs)[i], quat_to_matrix(qs[i]), atol=1e-15)
    np.testing.assert_allclose(quat_multiply(qs, quat_conjugate(qs))[:, 0], 1.0)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, np.pi - 1e-6, np.pi])
def test_exp_and_log_are_inverse_including_0_and_pi(angle: float) -> None:
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    q = quat_from_rotvec(axis * angle)
    np.testing.assert_allclose(q, wxyz(Rotation.from_rotvec(axis * angle)), atol=1e-12)
    rotvec = quat_to_rotvec(q)
    if angle < np.pi - 1e-3:
        np.testing.assert_allclose(rotvec, axis * angle, atol=1e-12)
    else:  # ±axis·π are the same rotation
        assert np.isclose(np.linalg.norm(rotvec), angle, atol=1e-9)


def test_yaw_about_z_and_gravity_tilt() -> None:
    assert np.isclose(quat_yaw(quat_about_z(0.7)), 0.7)
    tilted = wxyz(Rotation.from_euler("xyz", [0.4, -0.3, 0.0]))
    reading = quat_to_matrix(tilted).T @ np.array([0.0, 0.0, 9.81])  # what a still sensor measures
    q = quat_from_gravity(reading)
    np.testing.assert_allclose(quat_rotate(q, reading), [0.0, 0.0, 9.81], atol=1e-12)
    assert abs(quat_yaw(q)) < 0.2  # zero-heading representative (small yaw from the tilt coupling)
    flipped = quat_from_gravity(np.array([0.0, 0.0, -9.81]))
    np.testing.assert_allclose(quat_rotate(flipped, np.array([0.0, 0.0, -9.81])), [0, 0, 9.81], atol=1e-12)
