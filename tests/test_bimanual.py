"""Both arms: the bimanual stack (oracle: the two 7-DoF standard stacks), the mirrored half-circle, the
two-arm joint log and ``taskctl demo --arms both``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robots import baxter
from taskctl.cli import main
from taskctl.hqp import HQP
from taskctl.reference import Reference
from taskctl.task import State
from taskctl.teleop.bimanual import PairSource, mirrored_halfcircles
from taskctl.teleop.joint_log import JointLogWriter, LogRow, read_joint_log
from tasks import bimanual_stack, standard_stack


@pytest.fixture(scope="module")
def both():  # noqa: ANN201
    return baxter.load("both")


def test_bimanual_stack_levels_and_bad_orders(both) -> None:  # noqa: ANN001
    shared = bimanual_stack(both)
    assert [len(level.tasks) for level in shared.levels] == [2, 2, 2]
    assert [t.name for t, _ in shared.levels[0].tasks] == ["JointLimitTask", "SelfCollisionAvoidance"]
    geometry = both.collision_model
    objects = [o.name for o in geometry.geometryObjects]
    names = [(objects[p.first], objects[p.second]) for p in geometry.collisionPairs]
    assert any(a.startswith("left_") and b.startswith("right_") for a, b in names)  # (the arms kept apart)
    ordered = bimanual_stack(both, order=("right_gripper", "left_gripper"), damping=(1e-5, 2e-5, 3e-5))
    assert [t.name for t in ordered.tasks()][2:4] == ["FramePose[right_gripper]", "FramePose[left_gripper]"]
    assert [level.damping for level in ordered.levels] == [1e-5, 2e-5, 2e-5, 3e-5]
    with pytest.raises(ValueError, match="once each"):
        bimanual_stack(both, order=("left_gripper", "left_gripper"))
    with pytest.raises(ValueError, match="needs both arms"):
        bimanual_stack(baxter.load("left"))
    with pytest.raises(KeyError):
        bimanual_stack(both, frames=("left_gripper", "nose"))


def _targets(model, q, offsets):  # noqa: ANN001, ANN202
    model.update(q)
    for frame, offset in offsets.items():
        pose = model.frame_pose(frame)
        yield (
            frame,
            pin.SE3(pin.exp3(np.array([0.05, -0.1, 0.02])) @ pose.rotation, pose.translation + offset),
        )


@pytest.mark.parametrize("order", [None, ("right_gripper", "left_gripper")])
def test_bimanual_hqp_is_the_two_one_arm_solves(both, order) -> None:  # noqa: ANN001
    """The arms share no joint, so each arm's part of the 14-DoF solve is that arm's 7-DoF standard solve."""
    q = baxter.neutral("both") + np.linspace(-0.2, 0.2, 14)
    offsets = {"left_gripper": np.array([0.02, -0.01, 0.03]), "right_gripper": np.array([-0.01, 0.02, 0.01])}
    stack = bimanual_stack(both, order=order)
    for frame, target in _targets(both, q, offsets):
        stack.task(f"FramePose[{frame}]").set_target(target)
    both.update(q)
    qdot = HQP(stack).solve(State(both, q, np.zeros(14), 0.01)).qdot
    for k, side in enumerate(("left", "right")):
        arm = baxter.load(side)
        q_arm = q[7 * k : 7 * k + 7]
        one = standard_stack(arm, f"{side}_gripper")
        for frame, target in _targets(arm, q_arm, {f"{side}_gripper": offsets[f"{side}_gripper"]}):
            one.task(f"FramePose[{frame}]").set_target(target)
        arm.update(q_arm)
        expected = HQP(one).solve(State(arm, q_arm, np.zeros(7), 0.01)).qdot
        np.testing.assert_allclose(qdot[7 * k : 7 * k + 7], expected, atol=1e-6)
    assert np.abs(qdot).max() > 0.1


def test_mirrored_halfcircles_are_mirror_images(both) -> None:  # noqa: ANN001
    source = mirrored_halfcircles(both, np.zeros(14))
    assert isinstance(source, PairSource) and source.duration == pytest.approx(6.0)
    mirror = np.diag([1.0, -1.0, 1.0])
    for t in (0.0, 1.5, 3.0, 5.9):
        left, right = source.at(t)
        np.testing.assert_allclose(mirror @ left.pose.translation, right.pose.translation, atol=1e-9)
        np.testing.assert_allclose(mirror @ left.twist[:3], right.twist[:3], atol=1e-9)
        # (a reflection maps an angular velocity to minus its reflection)
        np.testing.assert_allclose(-mirror @ left.twist[3:], right.twist[3:], atol=1e-9)


def test_pair_source_stalls_when_either_arm_has_nothing() -> None:
    class Stalled:
        duration = 1.0

        def at(self, t: float) -> None:
            return None

    class Holding:
        duration = 2.0

        def at(self, t: float) -> Reference:
            return Reference(t, pin.SE3.Identity())

    assert PairSource(Holding(), Stalled()).at(0.5) is None
    assert PairSource(Holding(), Holding()).duration == 2.0


def test_two_arm_log_round_trip(tmp_path: Path) -> None:
    names = baxter.joint_names("both")
    pose = pin.SE3(pin.exp3(np.array([0.1, 0.2, 0.3])), np.array([0.5, -0.4, 0.3]))
    other_ref = pin.SE3(pose.rotation, pose.translation + np.array([0.0, 0.0, 0.01]))
    with JointLogWriter(tmp_path / "log.csv", names, ("right_gripper",)) as log:
        row = LogRow(
            0.0, "running", "ok", 5.0, np.zeros(14), np.ones(14), np.zeros(14), pose, np.zeros(6), pose
        )
        with pytest.raises(ValueError, match="other end effectors"):
            log.write(row)
        twist = np.arange(6.0)
        log.write(replace(row, others=((other_ref, twist, pose),)))
    read = read_joint_log(tmp_path / "log.csv")
    assert read.frames == ("right_gripper",)
    right = read.others["right_gripper"]
    np.testing.assert_allclose(right.ref_twist[0], twist)
    np.testing.assert_allclose(right.pos_err[0], [0.0, 0.0, 0.01], atol=1e-9)
    np.testing.assert_allclose(read.pos_err[0], 0.0, atol=1e-12)
    assert len(read.running().others["right_gripper"]) == 1


@pytest.mark.slow
def test_demo_both_arms_tracks_both(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--arms", "both", "--kinematic", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for arm in ("left_gripper", "right_gripper"):
        s = summary["arms"][arm]
        assert s["pos_err_steady_max_m"] < 1e-4 and s["ori_err_steady_max_rad"] < 1e-4
    assert summary["pos_limit_violations"] == 0 and summary["failures"] == 0
    log = read_joint_log(tmp_path / "log.csv")
    assert log.q_sim.shape[1] == 14
    assert log.q_sim[-1, 0] == pytest.approx(1.2, abs=1e-3) and log.q_sim[-1, 7] == pytest.approx(
        -1.2, abs=1e-3
    )
    assert (tmp_path / "right_gripper_path.png").is_file()
    assert "right_gripper position error" in capsys.readouterr().out


def test_mirrored_and_reanchored_sources(both) -> None:  # noqa: ANN001
    from taskctl.teleop.bimanual import Mirrored, Reanchored, right_arm_source

    left = mirrored_halfcircles(both, np.zeros(14)).members[0]
    mirrored = Mirrored(left)
    _, reference = mirrored_halfcircles(both, np.zeros(14)).members
    for t in (0.5, 2.0, 4.5):  # (the mirror of the left half-circle is the right one built from its joint)
        a, b = mirrored.at(t), reference.at(t)
        assert a.pose.isApprox(b.pose, 1e-9)
        np.testing.assert_allclose(a.twist, b.twist, atol=1e-9)
    q0 = baxter.neutral("both")
    right = right_arm_source("halfcircle", both, q0)
    assert isinstance(right, Reanchored)
    both.update(q0)
    assert right.at(0.0).pose.isApprox(both.frame_pose("right_gripper"), 1e-9)
    start, later = right.at(0.0), right.at(2.0)  # (a rigid motion: the displacement keeps its length)
    src0, src2 = right.source.at(0.0), right.source.at(2.0)
    assert np.linalg.norm(later.pose.translation - start.pose.translation) == pytest.approx(
        np.linalg.norm(src2.pose.translation - src0.pose.translation)
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--source", "halfcircle", "--mirror"], "one arm takes one --source"),
        (["--arms", "both", "--source", "halfcircle"], "two --source"),
        (["--arms", "both", "--source", "halfcircle", "--source", "halfcircle", "--mirror"], "two --source"),
    ],
)
def test_teleop_rejects_source_combinations(argv, message, capsys) -> None:  # noqa: ANN001
    assert main(["teleop", *argv, "--kinematic"]) == 2
    assert message in capsys.readouterr().err


def test_two_arm_session_tracks_both_sources(both, tmp_path: Path) -> None:  # noqa: ANN001
    """Two sources through the session, the bimanual stack and a sink of both grippers."""
    from taskctl.teleop.bimanual import right_arm_source
    from taskctl.teleop.session import Session
    from taskctl.teleop.sinks import CallbackSink
    from taskctl.teleop.sources import make_source
    from taskctl.teleop.tracker import ControllerTracker
    from tasks.bimanual import GRIPPERS

    sink = CallbackSink(both, lambda *_: None, GRIPPERS)
    tracker = ControllerTracker(both, "hqp", 0.01, GRIPPERS, bimanual_stack(both))

    def sources(q):  # noqa: ANN001, ANN202
        return PairSource(make_source("halfcircle", both, q), right_arm_source("halfcircle", both, q))

    with JointLogWriter(tmp_path / "log.csv", both.joint_names, GRIPPERS[1:]) as log:
        session = Session(both, tracker, sink, sources, baxter.neutral("both"), log=log)
        session.command("start")
        for k in range(250):
            if k == 150:
                assert session.command("clutch off") == "clutch released"
            session.tick(0.01 * k)
    read = read_joint_log(tmp_path / "log.csv").running()
    for arm in (read, read.others["right_gripper"]):
        assert np.abs(arm.ref_twist[100:140, :3]).max() > 0.05  # (both move)
        assert np.linalg.norm(arm.pos_err, axis=1)[100:].max() < 5e-3
        assert np.abs(arm.ref_twist[-20:, :3]).max() < 1e-9  # (clutch released: both hold)


def test_bimanual_scenario_paths_cross_and_stay_apart(both) -> None:  # noqa: ANN001
    from benchmarks.scenarios import BimanualScenario, build
    from taskctl.task import State
    from tasks import SelfCollisionAvoidance

    scenario = build("bimanual", baxter.load())
    assert isinstance(scenario, BimanualScenario) and scenario.duration == pytest.approx(7.5)
    left0, right0 = scenario.source.at(0.0)
    left1, right1 = scenario.source.at(3.5)  # (crossed)
    assert left0.pose.translation[1] > right0.pose.translation[1] + 0.5
    assert left1.pose.translation[1] < 0.0  # (the left gripper is past the midline)
    assert left1.pose.translation[2] - right1.pose.translation[2] > 0.4  # (high and low: no contact)
    clearance = SelfCollisionAvoidance(both)
    path = scenario.source.members[0]
    for t in np.linspace(0.0, scenario.duration, 16):
        q = path.joint_state(t)[0]
        both.update(q)
        assert clearance.distances(State(both, q, np.zeros(14), 0.01), 1.0)[1].min() > 0.02


@pytest.mark.slow
def test_bench_track_bimanual_reports_both_arms(tmp_path: Path) -> None:
    argv = ["bench", "track", "--scenario", "bimanual", "--solver", "hqp", "--solver", "mink", "--kinematic"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    records = json.loads((tmp_path / "results.json").read_text())["results"]
    hqp = next(r for r in records if r["solver"] == "hqp")
    assert hqp["left_pos_err_rms_m"] < 1e-3 and hqp["right_pos_err_rms_m"] < 1e-3
    assert hqp["penetrations"] == 0 and hqp["min_distance_m"] > 0.01
    assert "no two-arm adapter" in next(r for r in records if r["solver"] == "mink")["note"]
    report = (tmp_path / "report.md").read_text()
    assert "| hqp |" in report and "PASS bimanual" in report
