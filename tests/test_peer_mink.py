"""Peer check: a one-level taskctl stack gives the same qdot as ``mink.solve_ik`` on the same problem.

Scaling (mink 1.3, ``mink/tasks/task.py`` and ``mink/solve_ik.py``): mink minimises, over Δq = qdot·dt,
``½ Σ ‖cost ⊙ (J Δq + α e)‖² + ½ damping ‖Δq‖²``; dividing by dt² gives our level objective
``½ Σ weight ‖J qdot − b‖² + ½ λ ‖qdot‖²`` with ``weight = cost²``, ``λ = damping`` and ``b = −α e / dt``, so
a FramePose gain K [1/s] is mink's ``gain = K·dt`` and likewise for the posture. ``ConfigurationLimit(gain)``
is ``gain·(q_lim − q)`` on Δq, our ``JointPositionLimits(fraction)``; ``VelocityLimit`` is ``±v_max·dt``
on Δq.
mink's frame error is the SE(3) log of the target seen from the frame (and its Jacobian carries jlog),
which equals our ``[p_ref − p; log(R_ref Rᵀ)]`` with the plain Jacobian at zero error: there the problems
are identical (≤ 1e-6); near it jlog adds an O(‖e‖·‖qdot‖) coupling, so there we compare within that and
check that the feedback response to the error agrees.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from benchmarks.mink_solver import arm_model
from robots import baxter
from taskctl import HQP, Stack, State
from tasks import FramePose, JointPositionLimits, JointVelocityLimits, Posture

DT, K, POSTURE_GAIN, LIMIT_GAIN, DAMPING = 0.01, 20.0, 5.0, 0.5, 1e-3
FRAME_COST, POSTURE_COST = 1.0, 0.3


@pytest.fixture(scope="module")
def setup():
    model = baxter.load("left")
    mj = arm_model(mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)), model.joint_names)
    return model, mj


def solve_both(
    model, mj, q: np.ndarray, target: pin.SE3, q_pref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    frame = FramePose("left_gripper", gain=K)
    frame.set_target(target)
    posture = Posture(q_pref, gain=POSTURE_GAIN)
    stack = Stack(
        [[(frame, FRAME_COST**2), (posture, POSTURE_COST**2)]],
        limits=[JointPositionLimits(fraction=LIMIT_GAIN), JointVelocityLimits()],
        damping=DAMPING,
    )
    model.update(q)
    ours = HQP(stack).solve(State(model, q, np.zeros(7), DT))
    assert ours.ok, ours.message

    configuration = mink.Configuration(mj)
    configuration.update(q)
    frame_task = mink.FrameTask("left_gripper", "site", FRAME_COST, FRAME_COST, gain=K * DT)
    frame_task.set_target(mink.SE3.from_matrix(target.homogeneous))
    posture_task = mink.PostureTask(mj, cost=POSTURE_COST, gain=POSTURE_GAIN * DT)
    posture_task.set_target(q_pref)
    limits = [
        mink.ConfigurationLimit(mj, gain=LIMIT_GAIN),
        mink.VelocityLimit(mj, dict(zip(model.joint_names, model.v_max, strict=True))),
    ]
    theirs = mink.solve_ik(
        configuration, [frame_task, posture_task], DT, "daqp", damping=DAMPING, limits=limits
    )
    return ours.qdot, theirs


CASES = [
    # q, preferred posture (far: the posture pulls hard and saturates some joints)
    (np.array([0.1, -0.5, 0.2, 1.0, 0.1, 0.5, 0.0]), np.array([1.2, 0.5, -1.0, 2.0, 1.5, -1.0, 2.0])),
    (np.array([-0.4, -1.0, 0.8, 1.6, -0.6, 1.0, 0.4]), np.zeros(7)),
    # near the upper limits of s0 and e1: ConfigurationLimit / JointPositionLimits bind
    (np.array([1.69, -0.3, 0.0, 2.6, 0.0, 0.3, 0.0]), np.array([1.7, -0.3, 0.0, 2.618, 0.0, 0.3, 0.0]) + 0.5),
]


@pytest.mark.parametrize(("q", "q_pref"), CASES)
def test_same_qdot_as_mink_at_zero_pose_error(setup, q: np.ndarray, q_pref: np.ndarray) -> None:
    model, mj = setup
    model.update(q)
    ours, theirs = solve_both(model, mj, q, model.frame_pose("left_gripper"), q_pref)
    assert np.abs(ours).max() > 0.1  # a non-trivial step
    np.testing.assert_allclose(ours, theirs, atol=1e-6)


@pytest.mark.parametrize(("q", "q_pref"), CASES)
def test_same_feedback_as_mink_near_zero_pose_error(setup, q: np.ndarray, q_pref: np.ndarray) -> None:
    # mink's jlog couples the error with the commanded motion: the two differ by O(‖e‖·‖qdot‖), while the
    # feedback response to the error (the change from the zero-error step) must agree.
    model, mj = setup
    model.update(q)
    pose = model.frame_pose("left_gripper")
    error = np.array([2e-4, -1e-4, 1e-4, 2e-4, -1e-4, 1e-4])
    target = pin.SE3(pin.exp3(error[3:]) @ pose.rotation, pose.translation + error[:3])
    ours_0, theirs_0 = solve_both(model, mj, q, pose, q_pref)
    ours, theirs = solve_both(model, mj, q, target, q_pref)
    np.testing.assert_allclose(ours, theirs, atol=np.linalg.norm(error) * np.abs(ours).max())
    response, their_response = ours - ours_0, theirs - theirs_0
    assert np.linalg.norm(response) > 1e-3
    assert np.linalg.norm(response - their_response) <= 0.05 * np.linalg.norm(response)
