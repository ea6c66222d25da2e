"""Every legacy solver closed-loop on a reachable moving target with the standard stack: tracking error at
rest, limits never violated, no failures."""

from __future__ import annotations

import numpy as np
import pytest
from solver_cases import FRAME, closed_loop, track

import robots.baxter as baxter
from taskctl import solvers
from taskctl.solution import Solution
from taskctl.task import State
from taskctl.teleop.sources import SofarMat
from tasks import standard_stack

VARIANTS = ["icat-ik1-minvel", "icat-ik1-posture", "icat-ik2-minvel", "icat-ik2-posture"]
EXACT = ["icat", *VARIANTS, "analytic6", "weighter"]


def _registry(name: str):
    return lambda stack: solvers.make(name, stack)


@pytest.mark.parametrize("name", EXACT)
def test_converges_below_a_millimetre_and_a_milliradian_at_rest(name: str) -> None:
    result = closed_loop(_registry(name))
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12
    assert result.position_error[-1] < 1e-3 and result.orientation_error[-1] < 1e-3
    # while moving the CLIK laws lag by well under a centimetre / 10 mrad (measured: 0.2–0.5 mm)
    assert result.position_error.max() < 5e-3 and result.orientation_error.max() < 5e-3


def test_jacobian_transpose_converges_below_a_millimetre_and_a_milliradian_at_rest() -> None:
    # Buss's step shrinks the error by a fixed factor per tick once the target stops (measured: below 1 mm and
    # 1 mrad 2.7 s after the stop, at most 0.13 mm / 0.17 mrad over the last second); while the target moves
    # it lags by up to 17 mm / 24 mrad (no feed-forward).
    result = closed_loop(_registry("jtranspose"), rest=5.0)
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12
    last_second = slice(-100, None)
    assert result.position_error[last_second].max() < 1e-3
    assert result.orientation_error[last_second].max() < 1e-3
    assert result.target_travel > 0.2 and result.position_error.max() < 0.1 * result.target_travel


def test_2020_jacobian_transpose_law_moves_and_keeps_converging_at_rest() -> None:
    # The 2020 error-norm gain makes the error decay like 1/t near the target, so it does not reach 1 mm in
    # seconds (measured: 12 mm after 3 s of rest, 2 mm after 30 s): check it follows, settles.
    result = closed_loop(lambda stack: solvers.make("jtranspose", stack, law="norm"), rest=3.0)
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12
    stop = 200  # end of the motion
    assert result.target_travel > 0.2 and result.position_error.max() < 0.1 * result.target_travel
    assert result.position_error[-1] < 0.7 * result.position_error[stop]
    assert result.orientation_error[-1] < 0.7 * result.orientation_error[stop]
    assert np.all(np.diff(result.position_error[stop + 50 :]) <= 1e-9)
    assert result.position_error[-1] > 5e-3  # the slow tail Buss's step removes


class FailsAfter:
    """Wraps a solver and makes it fail (or raise) from tick ``start`` on."""

    def __init__(self, solver, start: int, raises: bool = False) -> None:
        self.solver, self.start, self.raises, self.ticks = solver, start, raises, 0
        self.name = solver.name

    def solve(self, state: State) -> Solution:
        self.ticks += 1
        if self.ticks <= self.start:
            return self.solver.solve(state)
        if self.raises:
            raise RuntimeError("injected")
        return Solution.failed(state.model.nq, self.name, "injected failure")

    def reset(self) -> None:
        self.solver.reset()


@pytest.mark.parametrize("raises", [False, True])
def test_weighter_falls_back_mid_motion_and_keeps_tracking(raises: bool) -> None:
    chains = []

    def build(stack):
        first = FailsAfter(solvers.make("icat-ik1-minvel", stack), start=100, raises=raises)
        chain = solvers.Weighter(stack, [first, solvers.make("analytic6", stack)])
        chains.append(chain)
        return chain

    result = closed_loop(build)
    weighter = chains[0]
    assert result.failures == 0 and result.solvers_used == {"icat-ik1-minvel", "analytic6"}
    assert weighter.fallbacks == 300 and weighter.used == {"icat-ik1-minvel": 100, "analytic6": 300}
    assert result.position_error[-1] < 1e-3 and result.orientation_error[-1] < 1e-3
    assert result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12


@pytest.mark.parametrize("name", [*EXACT, "jtranspose"])
def test_target_beyond_a_joint_limit_never_violates_it(name: str) -> None:
    # The target needs s0 0.4 rad beyond its upper limit: every solver stops at the limit (hard bounds); the
    # iCAT variants, whose top level keeps s0 out of the limit band, stay within a few centimetres of it.
    offset = np.zeros(7)
    offset[0] = 1.70168 + 0.4
    result = closed_loop(_registry(name), offset=offset)
    assert result.failures == 0
    assert result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12
    if name.startswith("icat"):
        assert result.position_error[-1] < 0.05


# sofar §6.3, "fixed" iCAT (V·P·Vᵀ), HEAD analytic and pre-HEAD JT on the recorded half-circle (limit set
# "sofar", q0 = 0, 100 Hz, Euler-then-trapezoid integrator in 2020, the default euler here): onset max ‖η‖
# [mm] and ‖ρ‖ [rad] in [1.0, 1.5) s, steady max/RMS ‖η‖ [mm] in [1.5, 4.95] s, ‖η‖ [mm] after the 1 s rest.
SOFAR_FIXED = {
    "icat-ik1-minvel": {
        "onset": 5.05,
        "onset_rot": 0.0033,
        "steady_max": 0.80,
        "steady_rms": 0.44,
        "rest": 2.1,
    },
    "jtranspose": {"onset": 11.4, "onset_rot": 0.010, "steady_max": 10.9, "steady_rms": 10.8, "rest": 1.4},
    "analytic6": {"onset": 5.1, "onset_rot": 0.0034, "rest": 1.2},
}
#: The 2020 constants of the solvers that have others by default.
SOFAR_OPTIONS = {"icat-ik1-minvel": {"regularization": solvers.SOFAR_2020}, "jtranspose": {"law": "norm"}}


@pytest.mark.parametrize("name", sorted(SOFAR_FIXED))
def test_recorded_half_circle_reproduces_the_2020_reference_numbers(name: str, shared_data) -> None:
    model = baxter.load("left", limits="sofar")
    q0 = np.zeros(7)
    stack = standard_stack(model, q_posture=q0)
    model.update(q0)
    source = SofarMat.from_dir(shared_data / "sofar", model.frame_pose(FRAME))
    result = track(solvers.make(name, stack, **SOFAR_OPTIONS.get(name, {})), stack, model, source, q0)
    t = np.arange(len(result.position_error)) * 0.01
    onset, steady = (t >= 1.0) & (t < 1.5), (t >= 1.5) & (t <= 4.95)
    measured = {
        "onset": 1e3 * result.position_error[onset].max(),
        "onset_rot": result.orientation_error[onset].max(),
        "steady_max": 1e3 * result.position_error[steady].max(),
        "steady_rms": 1e3 * np.sqrt(np.mean(result.position_error[steady] ** 2)),
        "rest": 1e3 * result.position_error[-1],
    }
    for key, expected in SOFAR_FIXED[name].items():
        if key.startswith("onset"):  # the 2020 onset, or better: see below
            assert measured[key] <= 1.1 * expected, key
        else:
            assert measured[key] == pytest.approx(expected, rel=0.1), key
    if name != "jtranspose":
        # The 2020 onset spike was the trapezoid's lost half tick at the velocity step; the default euler rule
        # and FramePose's period-mean twist halve it (measured 2.6 mm / 0.0011 rad for both).
        assert measured["onset"] < 0.6 * SOFAR_FIXED[name]["onset"]
    assert result.failures == 0 and result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12
    if name == "analytic6":  # the real arm's Jacobian (not the 2020 6-dof DH model) tracks better
        assert measured["steady_max"] < 0.3


def test_default_regularization_tracks_the_recorded_half_circle_far_better(shared_data) -> None:
    # Amplitude 1e−4 instead of the 2020's 1: the stretched arm's radial direction is no longer damped away.
    # Measured: onset 8.9 mm / 0.0076 rad (a sharper reaction to the onset sample), steady max 0.061 mm,
    # RMS 0.007 mm, 1e−4 mm after the rest (2020 constants: 5.1 / 0.0034, 0.82, 0.46, 2.1 mm).
    model = baxter.load("left", limits="sofar")
    q0 = np.zeros(7)
    stack = standard_stack(model, q_posture=q0)
    model.update(q0)
    source = SofarMat.from_dir(shared_data / "sofar", model.frame_pose(FRAME))
    result = track(solvers.make("icat-ik1-minvel", stack), stack, model, source, q0)
    t = np.arange(len(result.position_error)) * 0.01
    steady = (t >= 1.5) & (t <= 4.95)
    assert result.position_error[steady].max() < 1e-4 and result.position_error[-1] < 1e-5
    assert result.position_error[(t >= 1.0) & (t < 1.5)].max() < 1e-2
    assert result.failures == 0 and result.velocity_excess <= 1e-12 and result.bound_excess <= 1e-12
