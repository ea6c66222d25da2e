"""Rotation/pose errors and quaternion helpers (taskctl.geometry)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from taskctl.geometry import matrix_to_quat, pose_error, quat_to_matrix, rotation_error

# The 2020 system's end-effector orientation at the DH zero pose (sofar §7).
R_E0 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def rz(angle: float) -> np.ndarray:
    return Rotation.from_euler("z", angle).as_matrix()


def test_sofar_sign_values() -> None:
    np.testing.assert_allclose(rotation_error(rz(0.1) @ R_E0, R_E0), [0.0, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(rotation_error(R_E0 @ rz(0.1), R_E0), [0.1, 0.0, 0.0], atol=1e-12)


def test_identical_rotations_give_zero_even_when_the_trace_rounds_above_three() -> None:
    # B3: about 18 % of random R give (trace − 1)/2 > 1 by rounding, which the 2020 code turned into π.
    rng = np.random.default_rng(3)
    rotations = Rotation.random(2000, random_state=rng).as_matrix()
    rounded = [R for R in rotations if (np.trace(R @ R.T) - 1.0) / 2.0 > 1.0]
    assert rounded, "the sample must contain the rounding case"
    assert max(np.linalg.norm(rotation_error(R, R)) for R in rotations) < 1e-12


@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_near_pi_is_exact(gap: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R_cur = Rotation.random(random_state=rng).as_matrix()
        R_ref = Rotation.from_rotvec((np.pi - gap) * axis).as_matrix() @ R_cur
        rho = rotation_error(R_ref, R_cur)
        assert np.linalg.norm(rho) == pytest.approx(np.pi - gap, abs=1e-9)
        # Rotating by ρ must reproduce R_ref exactly (the axis sign is free only at exactly π).
        np.testing.assert_allclose(Rotation.from_rotvec(rho).as_matrix() @ R_cur, R_ref, atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.floats(0.0, np.pi - 1e-6))
def test_rotation_error_inverts_the_exponential(axis: list[float], angle: float) -> None:
    axis_arr = np.asarray(axis)
    if np.linalg.norm(axis_arr) < 1e-3:
        axis_arr = np.array([1.0, 0.0, 0.0])
    rotvec = angle * axis_arr / np.linalg.norm(axis_arr)
    R_cur = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    R_ref = Rotation.from_rotvec(rotvec).as_matrix() @ R_cur
    np.testing.assert_allclose(rotation_error(R_ref, R_cur), rotvec, atol=1e-9)


def test_pose_error_stacks_position_and_rotation() -> None:
    cur = pin.SE3(R_E0, np.array([1.0, 2.0, 3.0]))
    ref = pin.SE3(rz(0.1) @ R_E0, np.array([1.5, 2.0, 2.0]))
    np.testing.assert_allclose(pose_error(ref, cur), [0.5, 0.0, -1.0, 0.0, 0.0, 0.1], atol=1e-12)


def test_quaternion_round_trip_and_scipy_agreement() -> None:
    rng = np.random.default_rng(11)
    for rot in Rotation.random(200, random_state=rng):
        x, y, z, w = rot.as_quat()
        quat = matrix_to_quat(rot.as_matrix())
        assert quat[0] >= 0.0
        np.testing.assert_allclose(np.abs(quat @ np.array([w, x, y, z])), 1.0, atol=1e-12)
        np.testing.assert_allclose(quat_to_matrix(quat), rot.as_matrix(), atol=1e-12)


def test_quat_to_matrix_normalises_and_rejects_bad_input() -> None:
    np.testing.assert_allclose(quat_to_matrix([2.0, 0.0, 0.0, 0.0]), np.eye(3))
    for bad in ([np.nan, 0, 0, 1], [0, 0, 0, 0], [1, 0, 0]):
        with pytest.raises(ValueError):
            quat_to_matrix(bad)
    with pytest.raises(ValueError):
        matrix_to_quat(2.0 * np.eye(3))
    with pytest.raises(ValueError):
        matrix_to_quat(np.diag([1.0, 1.0, -1.0]))


def test_rotation_error_matches_pinocchio_log3() -> None:
    rng = np.random.default_rng(11)
    refs, curs = Rotation.random(500, random_state=rng).as_matrix(), Rotation.random(500, random_state=rng)
    for R_ref, R_cur in zip(refs, curs.as_matrix(), strict=True):
        np.testing.assert_allclose(rotation_error(R_ref, R_cur), pin.log3(R_ref @ R_cur.T), atol=1e-12)
