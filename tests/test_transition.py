"""Smooth transitions: the ramp, reference blending, solver blending for every solver, the closed loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.transitions import ENTRY, Sweep, run_entry, run_switches
from robots import baxter
from taskctl.controller import Controller
from taskctl.reference import Reference
from taskctl.solvers import make, names
from taskctl.task import State
from taskctl.teleop.gate import PoseGate
from taskctl.transition import BlendedSolver, Ramp, ReferenceBlend
from tasks import FramePose, Posture, standard_stack


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-5, 5), st.floats(0.01, 2.0), st.lists(st.floats(-6, 6), min_size=2, max_size=10, unique=True)
)
def test_ramp_is_monotone_bounded_and_its_rate_is_its_derivative(t0: float, duration: float, ts) -> None:
    ramp = Ramp(t0, duration)
    values = [ramp.value(t) for t in sorted(ts)]
    assert all(0.0 <= v <= 1.0 for v in values)
    assert all(b >= a - 1e-15 for a, b in zip(values, values[1:], strict=False))
    t = t0 + 0.37 * duration
    h = 1e-6 * duration
    assert ramp.rate(t) == pytest.approx((ramp.value(t + h) - ramp.value(t - h)) / (2 * h), rel=1e-5)
    assert ramp.value(t0) == 0.0 and ramp.value(t0 + duration) == 1.0
    assert ramp.rate(t0) == 0.0 and ramp.rate(t0 + duration) == 0.0


def test_a_zero_ramp_is_a_hard_switch_and_bad_ramps_are_refused() -> None:
    ramp = Ramp(1.0, 0.0)
    assert ramp.value(0.999) == 0.0 and ramp.value(1.0) == 1.0 and ramp.rate(1.0) == 0.0
    for bad in (-0.1, np.nan, np.inf):
        with pytest.raises(ValueError):
            Ramp(0.0, bad)


def test_reference_blend_is_continuous_and_its_twist_is_the_pose_derivative() -> None:
    start = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.1])), np.array([0.6, 0.4, 0.2]))
    last = Reference(1.0, start, np.array([0.1, -0.05, 0.02, 0.2, 0.0, -0.3]))
    held = Reference(1.0, pin.SE3(start))  # the new mode: hold (zero twist)
    blend = ReferenceBlend()
    blend.begin(last, 0.3)
    at_start = blend.apply(Reference(1.0, held.pose))
    np.testing.assert_allclose(at_start.pose.homogeneous, start.homogeneous, atol=1e-12)
    np.testing.assert_allclose(at_start.twist, last.twist, atol=1e-12)  # (no velocity step)
    h = 1e-6
    for t in (1.05, 1.15, 1.25):
        a, b = blend.apply(Reference(t, held.pose)), blend.apply(Reference(t + h, held.pose))
        v = (b.pose.translation - a.pose.translation) / h
        w = pin.log3(b.pose.rotation @ a.pose.rotation.T) / h
        np.testing.assert_allclose(a.twist[:3], v, atol=1e-5)
        np.testing.assert_allclose(a.twist[3:], w, atol=2e-3)  # (first order in ρ, ρ ≤ 0.1 rad here)
    end = blend.apply(Reference(1.3, held.pose))
    assert end.pose.isApprox(held.pose) and not blend.active


@pytest.fixture(scope="module")
def model():  # noqa: ANN201
    return baxter.load()


def _stacks(model):  # noqa: ANN001, ANN202
    """The standard stack, and a changed one: other tracking target and posture (tasks replaced)."""
    q0 = model.neutral()
    model.update(q0)
    old = standard_stack(model)
    old.task("FramePose[left_gripper]").set_target_from_model(model)
    moved = FramePose("left_gripper")
    pose = model.frame_pose("left_gripper")
    moved.set_target(pin.SE3(pose.rotation, pose.translation + np.array([0.004, -0.003, 0.005])))
    new = old.replaced("FramePose[left_gripper]", moved).replaced("Posture", Posture(q0 + 0.2))
    return old, new, q0


@pytest.mark.parametrize("solver", names())
def test_every_solver_is_blended_exactly(solver: str, model) -> None:  # noqa: ANN001
    old, new, q0 = _stacks(model)
    blended = BlendedSolver(make(solver, old), make(solver, new), 0.3)
    reference_old, reference_new = make(solver, old), make(solver, new)
    for t in (2.0, 2.06, 2.15, 2.24, 2.3, 2.4):
        state = State(model, q0, np.zeros(model.nq), 0.01, t)
        model.update(q0)
        a, b = reference_old.solve(state), reference_new.solve(state)
        got = blended.solve(state)
        assert a.ok and b.ok and got.ok
        s = Ramp(2.0, 0.3).value(t)
        np.testing.assert_allclose(got.qdot, (1 - s) * a.qdot + s * b.qdot, atol=1e-9)
    assert np.abs(a.qdot - b.qdot).max() > 1e-3  # (the change changes the command)
    assert blended.done(2.3)


def test_controller_switch_ramps_and_ends_on_the_new_solver(model) -> None:  # noqa: ANN001
    old, new, q0 = _stacks(model)
    controller = Controller(old, make("hqp", old), model)
    target = make("hqp", new)
    q, qdots = q0.copy(), []
    for k in range(60):
        if k == 20:
            controller.switch(target, 0.3)
            assert controller.stack is new
        step = controller.step(q, 0.01 * k)
        q = step.q_next
        qdots.append(step.qdot)
    assert controller.solver is target
    steps = np.abs(np.diff(np.array(qdots)[15:], axis=0)).max()
    hard = Controller(old, make("hqp", old), model)
    q, qdots = q0.copy(), []
    for k in range(40):
        if k == 20:
            hard.switch(make("hqp", new), 0.0)
        step = hard.step(q, 0.01 * k)
        q = step.q_next
        qdots.append(step.qdot)
    hard_steps = np.abs(np.diff(np.array(qdots)[15:], axis=0)).max()
    assert steps < 0.25 * hard_steps


def test_stack_edits_keep_limits_and_levels(model) -> None:  # noqa: ANN001
    stack = standard_stack(model, collision=False)
    without = stack.without("Posture")
    names = [t.name for t in without.tasks()]
    assert names == ["JointLimitTask", "FramePose[left_gripper]", "MinJointVelocity"]
    assert without.limits == stack.limits and len(stack.tasks()) == 4
    only = stack.without("Posture").without("MinJointVelocity")
    assert len(only.levels) == 2
    added = only.with_task(Posture(model.neutral()), 2, 0.5)
    assert added.levels[2].tasks[0][1] == 0.5 and added.levels[2].damping == stack.levels[2].damping
    with pytest.raises(KeyError):
        stack.replaced("nope", Posture(model.neutral()))
    with pytest.raises(ValueError):
        stack.with_task(Posture(model.neutral()), 5)


def test_gate_holds_and_reengages_relative() -> None:
    sweep = Sweep(pin.SE3(np.eye(3), np.array([0.5, 0.5, 0.2])), onset=0.1)
    gate = PoseGate()
    first = gate.apply(sweep.at(1.0))
    assert gate.set("translation", False) and not gate.set("translation", False)
    held = gate.apply(sweep.at(1.5))
    np.testing.assert_allclose(held.pose.translation, first.pose.translation)
    np.testing.assert_allclose(held.twist[:3], 0.0)
    np.testing.assert_allclose(held.pose.rotation, sweep.at(1.5).pose.rotation)  # (orientation still follows)
    gate.set("translation", True)
    again = gate.apply(sweep.at(1.5))
    np.testing.assert_allclose(again.pose.translation, first.pose.translation)  # (relative: no jump)
    later = gate.apply(sweep.at(2.0))
    np.testing.assert_allclose(later.pose.translation - again.pose.translation, 0.5 * sweep.velocity)
    gate.set("orientation", False)
    gate.apply(sweep.at(2.5))
    gate.set("orientation", True)
    resumed = gate.apply(sweep.at(2.5))
    np.testing.assert_allclose(resumed.pose.rotation, later.pose.rotation, atol=1e-12)
    with pytest.raises(ValueError):
        gate.set("elbow", True)


@pytest.mark.parametrize("solver", ["hqp", "icat"])
@pytest.mark.parametrize("part", ["clutch", "orientation"])
def test_session_switches_have_no_velocity_step(solver: str, part: str) -> None:
    ramped = run_switches(solver, part, 0.3)
    hard = run_switches(solver, part, 0.0)
    for r, h in zip(ramped, hard, strict=True):
        assert h.max_step > 0.05  # (a hard switch steps the command)
        assert r.max_step < 0.4 * h.max_step and r.jerk_rms < 0.3 * h.jerk_rms


def test_collision_entry_smooth_rows_halve_the_hqp_step() -> None:
    """A finger entering d_i at about 4ξ: the plain damper rows step the HQP's command by over 1 rad/s; the
    smooth rows by under half that, with half the jerk."""
    smooth, hard = run_entry("hqp", True), run_entry("hqp", False)
    assert smooth.switch == hard.switch == ENTRY and smooth.smooth and not hard.smooth
    assert hard.max_step > 1.0
    assert smooth.max_step < 0.5 * hard.max_step and smooth.jerk_rms < 0.5 * hard.jerk_rms


@pytest.mark.slow
def test_bench_track_writes_the_transitions_section(tmp_path) -> None:  # noqa: ANN001
    import json

    from taskctl.cli import main

    argv = ["bench", "track", "--scenario", "retract", "--solver", "icat", "--kinematic", "--quick"]
    assert main([*argv, "--transitions", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "## transitions" in report and "| icat | clutch off |" in report
    records = json.loads((tmp_path / "results.json").read_text())["transitions"]
    switches = {"clutch off", "clutch on", "orientation off", "orientation on"}
    assert {r["switch"] for r in records} == {*switches, ENTRY} and "| icat | collision entry |" in report
    assert {(r["duration"], r["smooth"]) for r in records} == {(0.0, False), (0.3, True), (0.0, True)}
