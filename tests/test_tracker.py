"""Controller tracker: convergence to a pose, saturation and limits for any target, holds on failures."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import baxter
from taskctl.model import RobotModel
from taskctl.reference import Reference
from taskctl.solution import Solution
from taskctl.teleop.tracker import ControllerTracker

DT = 0.01


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return baxter.load()


def _pose(model: RobotModel, q: np.ndarray) -> pin.SE3:
    model.update(q)
    return model.frame_pose("left_gripper")


def test_converges_to_a_reachable_pose(model: RobotModel) -> None:
    tracker = ControllerTracker(model, "hqp")
    q = baxter.neutral()
    target = _pose(model, q + np.array([0.2, -0.1, 0.1, 0.2, -0.1, 0.1, 0.2]))
    tracker.reset(q)
    for k in range(300):
        command = tracker.track(q, k * DT, Reference(k * DT, target))
        assert command.status == "ok"
        q = command.q
    error = _pose(model, q).translation - target.translation
    assert np.linalg.norm(error) < 1e-4


@settings(max_examples=15, deadline=None)
@given(
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3), st.lists(st.floats(-3, 3), min_size=3, max_size=3)
)
def test_any_target_gives_a_saturated_command_inside_the_limits(
    model: RobotModel, offset: list[float], rotvec: list[float]
) -> None:
    tracker = ControllerTracker(model, "hqp")
    q = baxter.neutral()
    tracker.reset(q)
    start = _pose(model, q)
    target = pin.SE3(pin.exp3(np.array(rotvec)) @ start.rotation, start.translation + np.array(offset))
    for k in range(20):
        command = tracker.track(q, k * DT, Reference(k * DT, target, np.full(6, 5.0)))
        assert np.all(np.abs(command.qdot) <= model.v_max + 1e-12)
        assert np.all(command.q >= model.q_min) and np.all(command.q <= model.q_max)
        q = command.q


class _Raising:
    name = "broken"

    def solve(self, state):  # noqa: ANN001, ANN202
        raise IndexError("out of bounds")

    def reset(self) -> None:
        pass


class _Failing(_Raising):
    def solve(self, state):  # noqa: ANN001, ANN202
        return Solution.failed(state.model.nq, "failing", "infeasible")


@pytest.mark.parametrize(
    ("solver", "status"),
    [(_Raising(), "failed: IndexError: out of bounds"), (_Failing(), "failed: infeasible")],
)
def test_solver_trouble_holds_position(model: RobotModel, solver: object, status: str) -> None:
    tracker = ControllerTracker(model, "hqp")
    tracker.controller.solver = solver
    q = baxter.neutral()
    command = tracker.track(q, 0.0, Reference(0.0, _pose(model, q + 0.1)))
    assert command.status == status
    np.testing.assert_array_equal(command.q, q)
    np.testing.assert_array_equal(command.qdot, np.zeros(7))


def test_unknown_solver_is_refused(model: RobotModel) -> None:
    with pytest.raises(ValueError, match="unknown solver 'nope'"):
        ControllerTracker(model, "nope")


def test_drives_a_callback_sink_through_a_session(model: RobotModel) -> None:
    """The README's own-robot example: every tick reaches the user's callback, the sweep is tracked."""
    from taskctl.teleop import RateLoop, Session, make_source
    from taskctl.teleop.sinks import CallbackSink

    sent: list[np.ndarray] = []
    session = Session(
        model,
        ControllerTracker(model, "hqp"),
        CallbackSink(model, lambda q, qd, t: sent.append(q)),
        lambda q0: make_source("halfcircle", model, q0),
        baxter.neutral(),
        exit_when_done=True,
    )
    session.command("start")
    stats = RateLoop(100.0, realtime=False).run(session.tick)
    assert len(sent) == stats.ticks  # the reset at construction, then one per tick but the closing one
    final = _pose(model, sent[-1])
    target = make_source("halfcircle", model, baxter.neutral()).at(10.0).pose
    assert np.linalg.norm(final.translation - target.translation) < 1e-4
    assert session.failures == 0
