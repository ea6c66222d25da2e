"""Benchmark scenarios: start states, references consistent with them, determinism, what each one asks for."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import scenarios
from benchmarks.scenarios import ReachScenario, ScenarioOptions, ScenarioUnavailableError, TrackingScenario
from robots import baxter
from taskctl.geometry import pose_error
from taskctl.task import State
from tasks import SelfCollisionAvoidance

TRACKING = [name for name in scenarios.names() if name not in ("random-reach", "phone", "bimanual")]


@pytest.fixture(scope="module")
def model():
    return baxter.load()


@pytest.mark.parametrize("name", TRACKING)
def test_tracking_scenario_starts_at_its_start_pose(model, name: str) -> None:
    scenario = scenarios.build(name, model)
    assert isinstance(scenario, TrackingScenario) and scenario.name == name
    assert np.all(scenario.q0 >= model.q_min) and np.all(scenario.q0 <= model.q_max)
    assert 3.0 < scenario.duration < 15.0
    model.update(scenario.q0)
    start = scenario.source.at(0.0)
    assert np.allclose(pose_error(start.pose, model.frame_pose(scenario.frame)), 0.0, atol=1e-9)
    assert np.allclose(start.twist, 0.0, atol=1e-4)  # 0, or csv-smooth's not-a-knot spline start: 3e-5 m/s
    end = scenario.source.at(scenario.duration)
    assert np.allclose(end.twist, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", TRACKING)
def test_tracking_scenarios_are_deterministic(model, name: str) -> None:
    a, b = scenarios.build(name, model), scenarios.build(name, model)
    for t in np.linspace(0.0, a.duration, 23):
        ra, rb = a.source.at(t), b.source.at(t)
        assert np.array_equal(ra.pose.homogeneous, rb.pose.homogeneous)
        assert np.array_equal(ra.twist, rb.twist)


def test_halfcircle_is_the_2020_sweep(model) -> None:
    scenario = scenarios.build("halfcircle", model)
    assert not scenario.q0.any()
    end = scenario.source.at(scenario.duration)
    q_end = np.zeros(7)
    q_end[0] = 1.2  # ideal solution: only s0 moves, by 1.2 rad (research/sofar.md §4.1)
    model.update(q_end)
    assert np.allclose(pose_error(end.pose, model.frame_pose("left_gripper")), 0.0, atol=1e-9)


def test_retract_moves_back_along_the_arm_axis(model) -> None:
    scenario = scenarios.build("retract", model)
    start, end = scenario.source.at(0.0).pose, scenario.source.at(scenario.duration).pose
    step = end.translation - start.translation
    assert np.linalg.norm(step) == pytest.approx(0.3)
    yaw45 = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0])  # left_s0 frame x (mount yaw 45°)
    assert np.allclose(step / 0.3, -yaw45, atol=1e-6)
    assert np.allclose(start.rotation, end.rotation)


def test_joint_limit_path_needs_a_joint_beyond_its_limit(model) -> None:
    scenario = scenarios.build("joint-limit", model)
    s0 = model.joint_names.index("left_s0")
    peak = scenario.source.joint_state(0.5 + 2.5)[0]
    assert peak[s0] == pytest.approx(model.q_max[s0] + 0.5)


def test_singularity_path_reaches_the_stretched_arm(model) -> None:
    scenario = scenarios.build("singularity", model)
    q_mid = scenario.source.joint_state(0.5 + 3.0)[0]
    model.update(q_mid)
    stretched = np.linalg.svd(model.frame_jacobian("left_gripper"), compute_uv=False)
    model.update(scenario.q0)
    bent = np.linalg.svd(model.frame_jacobian("left_gripper"), compute_uv=False)
    # Baxter's shoulder and elbow offsets keep it from an exact singularity; two directions nearly vanish.
    assert stretched[-2] < 0.05 and stretched[-1] < 0.2 * bent[-1]


def test_figure8_stays_within_the_speed_limits_of_a_feasible_motion(model) -> None:
    scenario = scenarios.build("figure8", model)
    speeds = [
        np.linalg.norm(scenario.source.at(t).twist[:3]) for t in np.arange(0.0, scenario.duration, 0.01)
    ]
    assert 0.5 < max(speeds) < 0.8


def test_random_reach_goals_are_reachable_and_seeded(model) -> None:
    options = ScenarioOptions(reach_count=25, seed=3)
    a = scenarios.build("random-reach", model, options)
    b = scenarios.build("random-reach", model, options)
    c = scenarios.build("random-reach", model, ScenarioOptions(reach_count=25, seed=4))
    assert isinstance(a, ReachScenario) and a.starts.shape == (25, 7) and len(a.goals) == 25
    assert np.all(a.starts >= model.q_min) and np.all(a.starts <= model.q_max)
    assert np.array_equal(a.starts, b.starts)
    assert all(np.array_equal(x.homogeneous, y.homogeneous) for x, y in zip(a.goals, b.goals, strict=True))
    assert not np.array_equal(a.starts, c.starts)
    reach = max(np.linalg.norm(g.translation - np.array([0.064, 0.259, 0.130])) for g in a.goals)
    assert reach < 1.42  # within the arm's span from its mount (1.41 m at most over 20000 random q)


def test_random_reach_goals_and_starts_are_clear_of_self_collision(model) -> None:
    scenario = scenarios.build("random-reach", model, ScenarioOptions(reach_count=30, seed=5))
    task = SelfCollisionAvoidance(model)
    for q in scenario.starts:
        model.update(q)
        assert len(task.distances(State(model, q, np.zeros(7), 0.01), task.influence_distance)[1]) == 0
    clear = scenarios._clear(model)  # (what the goals' configurations are drawn through)
    assert clear(scenarios.configuration(model, scenarios.READY))
    assert not clear(scenarios.configuration(model, scenarios.INTO_TORSO))


def test_random_reach_restarts_are_seeded_per_goal_and_attempt(model) -> None:
    a = scenarios.build("random-reach", model, ScenarioOptions(reach_count=25, seed=3))
    more = scenarios.build("random-reach", model, ScenarioOptions(reach_count=40, seed=3))
    other = scenarios.build("random-reach", model, ScenarioOptions(reach_count=25, seed=4))
    assert np.array_equal(a.start(5, 0), a.starts[5])
    restart = a.start(5, 1)
    assert np.array_equal(restart, a.start(5, 1)) and np.array_equal(restart, more.start(5, 1))
    for different in (a.start(5, 2), a.start(6, 1), other.start(5, 1), a.starts[5]):
        assert not np.array_equal(restart, different)
    restarts = np.array([a.start(goal, k) for goal in range(25) for k in range(1, 5)])
    assert np.all(restarts >= model.q_min) and np.all(restarts <= model.q_max)
    assert np.all(np.ptp(restarts, axis=0) > 0.8 * (model.q_max - model.q_min))  # spread over the range


def test_random_reach_goals_avoid_the_joint_limit_band(model) -> None:
    band = scenarios.limit_band(model)
    assert band == pytest.approx(0.1)  # the standard stack's JointLimitTask margin
    scenario = scenarios.build("random-reach", model, ScenarioOptions(reach_count=50))
    rng, span, clear = np.random.default_rng(0), model.q_max - model.q_min, scenarios._clear(model)
    scenarios._draw(rng, 50, model.q_min, span, clear)  # the builder's draws: the starts, then the goals
    goal_q = scenarios._draw(rng, 50, model.q_min + band, span - 2 * band, clear)
    assert np.all(goal_q >= model.q_min + band) and np.all(goal_q <= model.q_max - band)
    for q, goal in zip(goal_q, scenario.goals, strict=True):  # each goal is the FK of q in the narrowed range
        model.update(q)
        assert np.allclose(pose_error(goal, model.frame_pose(scenario.frame)), 0.0, atol=1e-12)


def test_random_reach_counts(model) -> None:
    assert len(scenarios.build("random-reach", model, ScenarioOptions(quick=True)).goals) == 40
    with pytest.raises(ValueError):
        scenarios.build("random-reach", model, ScenarioOptions(reach_count=-1))


def test_unknown_names_are_rejected(model) -> None:
    with pytest.raises(KeyError, match="scenarios:"):
        scenarios.build("moonwalk", model)
    with pytest.raises(KeyError, match="joints"):
        scenarios.configuration(model, {"left_elbow": 1.0})


def test_phone_is_skipped_without_its_recording(model, tmp_path) -> None:
    with pytest.raises(ScenarioUnavailableError, match="absent"):
        scenarios.build("phone", model, ScenarioOptions(data_dir=str(tmp_path)))


@pytest.mark.slow
def test_phone_replays_the_broad_translation_trial(model, shared_data) -> None:
    scenario = scenarios.build("phone", model, ScenarioOptions(quick=True, data_dir=str(shared_data)))
    assert isinstance(scenario, TrackingScenario) and scenario.duration == pytest.approx(10.0)
    model.update(scenario.q0)
    start = model.frame_pose(scenario.frame)
    first = scenario.source.at(0.0)
    assert np.linalg.norm(first.pose.translation - start.translation) < 0.01  # still at rest at 35 s
    path = np.array([scenario.source.at(t).pose.translation for t in np.arange(0.0, 10.0, 0.01)])
    assert np.all(np.isfinite(path))
    assert np.ptp(path, axis=0).max() > 0.05  # the hand moves once the trial's movement starts (36.8 s)
    assert scenarios.build("phone", model, ScenarioOptions(quick=True, data_dir=str(shared_data))).source is (
        scenario.source
    )  # recorded once per process


def test_self_collision_drives_the_gripper_into_the_torso_and_the_right_arm(model) -> None:
    scenario = scenarios.build("self-collision", model)
    task = SelfCollisionAvoidance(model)
    nearest = {}
    for label, angles in (("torso", scenarios.INTO_TORSO), ("across", scenarios.ACROSS)):
        q = scenarios.configuration(model, angles)
        names, d = task.distances(State(model, q, np.zeros(7), 0.01), below=0.0)
        nearest[label] = {name.split("Geom_")[0] for pair in names for name in pair}
        assert d[0] < -0.04  # deep inside
    assert "torso" in nearest["torso"] and "right_lower_elbow" in nearest["across"]
    free = np.array([scenario.free(t) for t in np.linspace(0.0, scenario.duration, 106)])
    assert free[:5].all() and free[-10:].all() and not free[30:40].any()  # at READY free, at the torso not
