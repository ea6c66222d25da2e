"""Self-collision avoidance (tasks.collision): distances against MuJoCo and analytic spheres, rows against
finite differences, bad input, and the HQP keeping a gripper out of the torso."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import baxter
from taskctl import RobotModel, Stack, State, Status
from taskctl.hqp import HQP
from taskctl.teleop.sinks import MujocoSim, SelfCollisionMonitor
from tasks import JointVelocityLimits, Posture, SelfCollisionAvoidance

LEFT = baxter.load("left")
BOTH = baxter.load("both")
MJ = baxter.mujoco_model(scene=False)


def state(model: RobotModel, q: np.ndarray) -> State:
    model.update(q)
    return State(model, q, np.zeros(model.nq), 0.01)


def random_q(model: RobotModel, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(model.q_min, model.q_max)


def mujoco_geom(name: str) -> int:
    """The MuJoCo geom of a Pinocchio MJCF geometry ``<body>Geom_<k>`` (the body's k-th geom)."""
    body, k = name.rsplit("Geom_", 1)
    return int(MJ.body_geomadr[MJ.body(body).id]) + int(k)


@pytest.mark.parametrize("seed", range(6))
def test_distances_match_mujoco(seed: int) -> None:
    """coal's distance of every pair within 0.3 m equals MuJoCo's ``mj_geomDistance`` on the MJCF's geoms
    (boxes, cylinders, a sphere; negative when they penetrate)."""
    model = BOTH
    q = random_q(model, seed)
    task = SelfCollisionAvoidance(model)
    names, d = task.distances(state(model, q), below=0.3)
    data = mujoco.MjData(MJ)
    baxter.JointMap(MJ, model.joint_names).set_qpos(data, q)
    mujoco.mj_kinematics(MJ, data)
    assert len(names) > 10
    expected = [mujoco.mj_geomDistance(MJ, data, mujoco_geom(a), mujoco_geom(b), 1.0, None) for a, b in names]
    np.testing.assert_allclose(d, expected, atol=2e-4)
    assert np.all(np.diff(d) >= 0)  # nearest first


def test_broad_phase_keeps_every_near_pair() -> None:
    """The pairs the broad phase keeps below 5 cm are exactly those whose exact distance is below 5 cm."""
    task = SelfCollisionAvoidance(BOTH)
    for seed in range(20):
        s = state(BOTH, random_q(BOTH, seed))
        near, d_near = task.distances(s, below=0.05)
        names, d = task.distances(s)
        assert set(near) == {n for n, x in zip(names, d, strict=True) if x < 0.05}


def witness_velocity_rows(task: SelfCollisionAvoidance, q: np.ndarray, v: np.ndarray, eps: float = 1e-6):
    """Per near pair, the task's ``A·v`` and ``normalᵀ(ṗ_b − ṗ_a)`` with the witness points moved rigidly with
    their bodies (central differences of the joint placements)."""
    model = task.model
    s = state(model, q)
    near, _, normal, p_a, p_b = task.nearest(s, task.influence_distance)
    A = task.rows(s).A
    objects = task._geometry.geometryObjects
    pairs = task._geometry.collisionPairs

    def placements(at: np.ndarray) -> list[np.ndarray]:
        model.update(at)
        return [model.data.oMi[j].homogeneous.copy() for j in range(model.model.njoints)]

    plus, minus, here = placements(q + eps * v), placements(q - eps * v), placements(q)
    rates = []
    for i, k in enumerate(near):
        pair = pairs[int(k)]
        velocity = []
        for joint, p in (
            (objects[pair.first].parentJoint, p_a[i]),
            (objects[pair.second].parentJoint, p_b[i]),
        ):
            local = np.linalg.solve(here[joint], np.append(p, 1.0))
            velocity.append((plus[joint] - minus[joint])[:3] @ local / (2 * eps))
        rates.append(normal[i] @ (velocity[1] - velocity[0]))
    return A @ v, np.array(rates)


@pytest.mark.parametrize("model", [LEFT, BOTH], ids=["left", "both"])
def test_rows_are_the_witness_point_velocity_along_the_normal(model: RobotModel) -> None:
    task = SelfCollisionAvoidance(model, influence_distance=0.3)
    rng = np.random.default_rng(3)
    checked = 0
    for seed in range(8):
        q, v = random_q(model, seed), rng.normal(size=model.nq)
        predicted, rates = witness_velocity_rows(task, q, v)
        np.testing.assert_allclose(predicted, rates, atol=1e-7)
        checked += rates.size
    assert checked > 20


def test_rows_predict_the_change_of_the_distance() -> None:
    """``A·v`` is the derivative of the separated pairs' distances along v (central differences; coal's
    distances are exact to about 1e-6 m, hence the step and the tolerance)."""
    model = LEFT
    task = SelfCollisionAvoidance(model, influence_distance=0.3)
    rng = np.random.default_rng(5)
    for seed in range(10):
        q, v = random_q(model, seed), rng.normal(size=model.nq)
        v /= np.linalg.norm(v)
        s = state(model, q)
        names, d = task.distances(s, below=0.3)
        rate = task.rows(s).A @ v
        eps = 1e-3
        after = [
            dict(zip(*task.distances(state(model, q + sign * eps * v)), strict=True)) for sign in (1, -1)
        ]
        model.update(q)
        for name, x, r in zip(names, d, rate, strict=True):
            if x > 0.005:  # (separated: the distance is smooth there)
                assert (after[0][name] - after[1][name]) / (2 * eps) == pytest.approx(r, abs=0.01)


def sphere_model(radius: float = 0.05, arm: float = 0.5) -> RobotModel:
    """One revolute joint about z carrying a sphere at ``arm`` on its x axis; a fixed sphere (0.1 m) at
    (0.5, 0.4, 0)."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "spin")
    model.addBodyFrame("link", joint, pin.SE3.Identity(), 0)
    geometry = pin.GeometryModel()
    moving = pin.SE3(np.eye(3), np.array([arm, 0.0, 0.0]))
    fixed = pin.SE3(np.eye(3), np.array([0.5, 0.4, 0.0]))
    link = model.getFrameId("link")
    geometry.addGeometryObject(pin.GeometryObject("ball", link, joint, moving, pin.coal.Sphere(radius)))
    geometry.addGeometryObject(pin.GeometryObject("post", 0, 0, fixed, pin.coal.Sphere(0.1)))
    geometry.addCollisionPair(pin.CollisionPair(0, 1))
    return RobotModel(model, [-np.pi], [np.pi], [1.0], ["link"], "spinner", collision_model=geometry)


@pytest.mark.parametrize("theta", [0.0, 0.3, 0.7, 1.2])
def test_sphere_pair_matches_the_analytic_distance_and_rate(theta: float) -> None:
    model = sphere_model()
    task = SelfCollisionAvoidance(model, influence_distance=1.0, security_distance=0.05, approach_speed=0.2)
    q = np.array([theta])
    centre = 0.5 * np.array([np.cos(theta), np.sin(theta)])
    gap = centre - np.array([0.5, 0.4])
    d = np.linalg.norm(gap) - 0.15
    rate = gap @ (0.5 * np.array([-np.sin(theta), np.cos(theta)])) / np.linalg.norm(gap)
    rows = task.rows(state(model, q))
    assert rows.m == 1
    assert task.distances(state(model, q))[1][0] == pytest.approx(d, abs=1e-9)
    assert rows.A[0, 0] == pytest.approx(rate, abs=1e-9)
    plain = 0.05 + 0.95 / 4  # (the default plain distance: a quarter into the band)
    relaxed = (0.8 - 0.2) * np.sin(np.pi / 2 * max(d - plain, 0.0) / (1.0 - plain)) ** 2  # (v_e = 0.8 m/s)
    assert rows.lower[0] == pytest.approx(-0.2 * (d - 0.05) / (1.0 - 0.05) - relaxed, abs=1e-9)
    assert rows.upper[0] == np.inf


def test_rows_only_inside_the_influence_distance_with_a_rising_activation() -> None:
    model = sphere_model()
    task = SelfCollisionAvoidance(
        model, security_distance=0.02, influence_distance=0.1, approach_speed=0.3, entry_speed=0.3
    )  # (the plain damper: no relaxation at entry)
    # Distance as a function of theta (sphere gap): sweep from far to penetrating.
    seen = []
    for theta in np.linspace(0.0, 0.9, 200):
        s = state(model, np.array([theta]))
        rows = task.rows(s)
        _, d = task.distances(s)
        if d[0] >= 0.1:
            assert rows.m == 0 and rows.A.shape == (0, 1)
            continue
        assert rows.m == 1
        depth = (0.1 - d[0]) / 0.08
        expected = 0.5 - 0.5 * np.cos(np.pi * min(depth, 1.0))
        assert rows.activation[0] == pytest.approx(expected)
        assert rows.reference[0] == pytest.approx(max(rows.lower[0], 0.0))
        seen.append((d[0], rows.activation[0], rows.lower[0]))
    d, activation, lower = np.array(seen).T
    assert d.min() < 0.0 < 0.1 - d.max() < 0.01  # the sweep entered at d_i and went through the post
    assert activation[0] < 0.01 and activation.max() == 1.0  # from ≈0 on entering to 1 below d_s
    assert lower[0] == pytest.approx(-0.3, abs=0.01) and lower.max() > 0.0  # pushed apart below d_s
    by_distance = np.argsort(d)
    assert np.all(np.diff(activation[by_distance]) <= 0) and np.all(np.diff(lower[by_distance]) < 0)


def test_default_pairs_are_the_models_collision_pairs() -> None:
    names = {(a.split("Geom_")[0], b.split("Geom_")[0]) for a, b in SelfCollisionAvoidance(BOTH).pair_names}
    bodies = {frozenset(p) for p in names}
    assert frozenset({"torso", "left_hand_link"}) in bodies  # arm vs torso
    assert frozenset({"left_wrist", "right_upper_elbow"}) in bodies  # arm vs arm
    assert frozenset({"left_gripper_base_link", "left_upper_elbow"}) in bodies  # hand vs its upper arm
    assert frozenset({"left_upper_shoulder", "torso"}) not in bodies  # adjacent
    assert frozenset({"left_lower_elbow", "left_lower_forearm"}) not in bodies  # same arm, not the hand
    # With one arm, the other arm is fixed geometry: its pairs with the moving arm stay, its own with the
    # torso cannot move and are dropped.
    left = {
        frozenset((a.split("Geom_")[0], b.split("Geom_")[0]))
        for a, b in SelfCollisionAvoidance(LEFT).pair_names
    }
    assert frozenset({"left_wrist", "right_upper_elbow"}) in left
    assert frozenset({"right_wrist", "torso"}) not in left


def test_pairs_by_link_or_geometry_name() -> None:
    task = SelfCollisionAvoidance(
        LEFT, pairs=[("left_hand_link", "torso"), ("left_wristGeom_0", "headGeom_0")]
    )
    assert set(task.pair_names) == {(f"torsoGeom_{k}", "left_hand_linkGeom_0") for k in range(4)} | {
        ("headGeom_0", "left_wristGeom_0")
    }


def test_bad_input_is_a_clear_error_when_built() -> None:
    with pytest.raises(KeyError, match="left_elbo"):
        SelfCollisionAvoidance(LEFT, pairs=[("left_elbo", "torso")])
    with pytest.raises(ValueError, match="no pair"):
        SelfCollisionAvoidance(LEFT, pairs=[("torso", "head")])  # both fixed
    with pytest.raises(ValueError, match="security_distance"):
        SelfCollisionAvoidance(LEFT, security_distance=0.1, influence_distance=0.05)
    with pytest.raises(ValueError, match="approach_speed"):
        SelfCollisionAvoidance(LEFT, approach_speed=float("nan"))
    bare = RobotModel(LEFT.model, LEFT.q_min, LEFT.q_max, LEFT.v_max, ["left_gripper"])
    with pytest.raises(ValueError, match="collision_model"):
        SelfCollisionAvoidance(bare)


def failed_solve(model: RobotModel) -> str:
    """The message of the HQP's solve of a collision level over a posture level; asserts that it failed
    with a zero command."""
    stack = Stack(
        [[SelfCollisionAvoidance(model)], [Posture(np.array([1.0]))]], limits=[JointVelocityLimits()]
    )
    solution = HQP(stack).solve(state(model, np.array([0.55])))  # (7 mm apart)
    assert solution.status is not Status.OK
    assert np.isfinite(solution.qdot).all() and not solution.qdot.any()
    return solution.message


def test_a_nan_placement_is_a_failed_solve_not_a_nan_command() -> None:
    model = sphere_model()
    model.collision_model.geometryObjects[0].placement = pin.SE3(np.eye(3), np.array([np.nan, 0.0, 0.0]))
    assert "SelfCollisionAvoidance: non-finite geometry placements" in failed_solve(model)


def test_a_nan_distance_is_a_failed_solve_not_a_nan_command(monkeypatch: pytest.MonkeyPatch) -> None:
    model = sphere_model()
    result = pin.computeDistance
    broken = SimpleNamespace(min_distance=np.nan, normal=np.zeros(3))

    def distance(*args):
        found = result(*args)
        broken.getNearestPoint1, broken.getNearestPoint2 = found.getNearestPoint1, found.getNearestPoint2
        return broken

    monkeypatch.setattr(pin, "computeDistance", distance)
    assert "non-finite distance for pairs [('ball', 'post')]" in failed_solve(model)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=14, max_size=14))
def test_rows_are_finite_and_ordered(fractions: list[float]) -> None:
    model = BOTH
    q = 0.5 * (model.q_min + model.q_max) + 0.5 * np.asarray(fractions) * (model.q_max - model.q_min)
    task = SelfCollisionAvoidance(model)
    rows = task.rows(state(model, q))
    assert np.isfinite(rows.A).all() and np.isfinite(rows.lower).all()
    assert np.all(rows.upper == np.inf) and np.all(rows.lower < rows.upper)
    assert np.all((rows.activation >= 0) & (rows.activation <= 1))
    assert rows.lower.shape == rows.activation.shape == rows.reference.shape == (rows.m,)


def test_the_task_serves_its_own_model_only() -> None:
    task = SelfCollisionAvoidance(LEFT)
    other = baxter.load("left")
    with pytest.raises(ValueError, match="serves"):
        task.rows(state(other, other.neutral()))


def geom_name(geom: int) -> str:
    """The Pinocchio MJCF name ``<body>Geom_<k>`` of a MuJoCo geom."""
    body = MJ.geom_bodyid[geom]
    return f"{MJ.body(body).name}Geom_{geom - MJ.body_geomadr[body]}"


def test_the_simulator_collides_the_pairs_of_the_task() -> None:
    """The MJCF's contype/conaffinity and excludes make MuJoCo collide exactly the task's pairs of the two-arm
    model."""
    monitored = {frozenset(map(geom_name, pair)) for pair in SelfCollisionMonitor(MJ).pairs.tolist()}
    assert monitored == {frozenset(pair) for pair in SelfCollisionAvoidance(BOTH).pair_names}


@pytest.mark.parametrize("seed", range(4))
def test_the_monitor_measures_the_smallest_distance_of_the_task(seed: int) -> None:
    q = random_q(BOTH, seed)
    data = mujoco.MjData(MJ)
    baxter.JointMap(MJ, BOTH.joint_names).set_qpos(data, q)
    mujoco.mj_kinematics(MJ, data)
    _, d = SelfCollisionAvoidance(BOTH).distances(state(BOTH, q))
    expected = d[0] if d[0] < 0.2 else np.inf
    assert SelfCollisionMonitor(MJ).distance(data) == pytest.approx(expected, abs=2e-4)


def test_a_penetration_shows_in_physics_and_is_counted() -> None:
    """Servoing the left arm into the torso (no controller, one jump of the target): the hand hits the torso
    and the shoulder, the contacts stop it a little inside (MuJoCo's soft contacts), and every such period
    counts as a penetration."""
    model = LEFT
    q = model.neutral()
    q[0] = 0.9  # s0 swings the arm forward and inward, e1 and w1 fold the hand onto the torso
    q[3], q[5] = 2.4, 2.0
    _, d = SelfCollisionAvoidance(model).distances(state(model, q))
    assert d[0] < -0.02  # the commanded pose is deep inside
    sim = MujocoSim(model, baxter.mujoco_model(scene=False), period=0.01)
    sim.reset(model.neutral())
    for k in range(100):
        sim.apply(q, np.zeros(model.nq), 0.01 * k)
    assert sim.self_distances.penetrations > 50
    assert -0.005 < sim.self_distance < 0.0  # resting on the contacts (the impact went deeper)
    measured, _ = sim.read()
    assert np.abs(measured - q).max() > 0.05  # held off the commanded pose by the contact


SPINNER = sphere_model()


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0.0, 0.05),
    st.floats(0.005, 0.1),
    st.floats(0.0, 1.0),
    st.floats(0.05, 0.5),
    st.floats(0.0, 2.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_the_entry_bound_is_continuous_and_the_plain_damper_below_d_p(
    d_s: float, band: float, plain: float, xi: float, extra: float, u: float, w: float
) -> None:
    """The bound is Lipschitz in d (constant ``ξ/(d_i − d_s) + (π/2)(v_e − ξ)/(d_i − d_p)``) up to d_i, where
    it meets ``−v_e`` (a row appearing there is inactive for slower approaches); it never exceeds the plain
    damper and equals it at and below d_p."""
    d_i = d_s + band
    task = SelfCollisionAvoidance(
        SPINNER, security_distance=d_s, influence_distance=d_i, approach_speed=xi,
        entry_speed=xi + extra, plain_distance=d_s + 0.99 * plain * band,
    )  # fmt: skip
    d_p, v_e = task.plain_distance, task.entry_speed
    lipschitz = xi / band + 0.5 * np.pi * (v_e - xi) / (d_i - d_p)
    a, b = d_i * u, d_i * w
    assert abs(task.bound(a) - task.bound(b)) <= lipschitz * abs(a - b) + 1e-12
    assert task.bound(d_i) == pytest.approx(-v_e, abs=1e-12)
    assert abs(task.bound(d_i - 1e-9) + v_e) <= lipschitz * 1e-9 + 1e-12
    damper = -xi * (a - d_s) / (d_i - d_s)  # (as the task computes it: exact equality below)
    assert task.bound(a) <= damper + 1e-12
    if a <= d_p:
        assert task.bound(a) == damper


@pytest.mark.parametrize("theta", [0.51, 0.54, 0.6])
def test_rows_at_or_below_the_plain_distance_are_the_original_damper(theta: float) -> None:
    """Near the post (below d_p = 20 mm, and below d_s = 10 mm) the smooth task's rows are exactly those of
    the plain damper (``entry_speed = approach_speed``)."""
    model = sphere_model()
    s = state(model, np.array([theta]))
    smooth, hard = SelfCollisionAvoidance(model), SelfCollisionAvoidance(model, entry_speed=0.15)
    assert smooth.distances(s)[1][0] <= smooth.plain_distance
    new, old = smooth.rows(s), hard.rows(s)
    for field in ("A", "lower", "upper", "activation", "reference"):
        np.testing.assert_array_equal(getattr(new, field), getattr(old, field))


def approach(entry_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The spinner driven at its speed limit (1 rad/s: the ball at 0.5 m/s) into the post by a posture task
    under the collision level, HQP closed loop at 100 Hz: the commands (rad/s) and distances (m)."""
    model = sphere_model()
    task = SelfCollisionAvoidance(model, entry_speed=entry_speed)
    stack = Stack([[task], [Posture(np.array([1.2]), gain=50.0)]], limits=[JointVelocityLimits()])
    solver, q, qdot = HQP(stack), np.array([0.0]), np.zeros(1)
    commands, distances = [], []
    for k in range(80):
        s = State(model, q, qdot, 0.01, t=0.01 * k)
        model.update(q)
        distances.append(task.distances(s)[1][0])
        solution = solver.solve(s)
        assert solution.ok
        qdot = solution.qdot
        commands.append(qdot[0])
        q = q + 0.01 * qdot
    return np.array(commands), np.array(distances)


def test_hqp_takes_a_fast_pair_in_without_a_step() -> None:
    """Entering d_i at about 0.35 m/s (over twice ξ): with the plain damper the HQP's command drops at once
    by more than half the speed limit; with the smooth entry the command follows the bound (``q̇ = lower/A``
    once it binds), which a tick moves by at most its Lipschitz constant L times the tick's distance change
    ``|A|·q̇·dt``: so no step exceeds ``L·1 rad/s·dt`` (0.38 rad/s; to first order in the change of A).
    Both keep d_s."""
    task = SelfCollisionAvoidance(sphere_model())
    lipschitz = 0.15 / 0.04 + 0.5 * np.pi * (task.entry_speed - 0.15) / (0.05 - task.plain_distance)
    smooth, d_smooth = approach(task.entry_speed)
    hard, d_hard = approach(0.15)
    entered = int(np.argmax(d_hard < 0.05))
    assert (d_hard[entered - 1] - d_hard[entered]) / 0.01 > 0.3  # (approaching at over 2ξ)
    assert np.abs(np.diff(hard)).max() > 0.5
    step_bound = lipschitz * 1.0 * 0.01
    assert np.abs(np.diff(smooth)).max() <= step_bound < 0.5
    assert d_smooth.min() >= 0.01 - 1e-6 and d_hard.min() >= 0.01 - 1e-6


@pytest.mark.parametrize("model", [LEFT, BOTH, sphere_model()], ids=["left", "both", "spinner"])
def test_the_compiled_joint_placements_are_pinocchios(model: RobotModel) -> None:
    """The broad phase's forward kinematics of the revolute chain equals Pinocchio's ``oMi`` (to 1e-12)."""
    task = SelfCollisionAvoidance(model)
    broad = task._broad
    assert broad.chain is not None
    for seed in range(5):
        q = random_q(model, seed)
        model.update(q)
        broad.candidates(q, model.data, 0.05)
        for slot, joint in broad._slots:
            np.testing.assert_allclose(
                broad._placements[slot], model.data.oMi[joint].homogeneous[:3], atol=1e-12
            )


def test_the_broad_phase_falls_back_to_pinocchio_for_other_joints() -> None:
    """A prismatic joint: no compiled chain; the candidates still come from Pinocchio's placements."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    model.addBodyFrame("link", joint, pin.SE3.Identity(), 0)
    geometry = pin.GeometryModel()
    link = model.getFrameId("link")
    geometry.addGeometryObject(
        pin.GeometryObject("ball", link, joint, pin.SE3.Identity(), pin.coal.Sphere(0.05))
    )
    post = pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0]))
    geometry.addGeometryObject(pin.GeometryObject("post", 0, 0, post, pin.coal.Sphere(0.1)))
    geometry.addCollisionPair(pin.CollisionPair(0, 1))
    slider = RobotModel(model, [-1.0], [1.0], [1.0], ["link"], "slider", collision_model=geometry)
    task = SelfCollisionAvoidance(slider)
    assert task._broad.chain is None
    for x, expected in ((0.0, 0.35), (0.32, 0.03)):
        names, d = task.distances(state(slider, np.array([x])))
        assert d[0] == pytest.approx(expected, abs=1e-9)
    assert (
        task.rows(state(slider, np.array([0.32]))).m == 1 and task.rows(state(slider, np.array([0.0]))).m == 0
    )


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.0, 0.3), st.integers(1, 4))
def test_skipping_pairs_that_stayed_far_changes_no_row(seed: int, step: float, moves: int) -> None:
    """Rows after a few random moves are exactly those of a task that measures every candidate anew, and no
    pair comes closer than its last distance less its bound on how far its points moved."""
    model = BOTH
    rng = np.random.default_rng(seed)
    remembering, measuring = SelfCollisionAvoidance(model), SelfCollisionAvoidance(model)
    measuring._broad.seen.MARGIN = np.inf  # (no pair is ever proved far: every candidate is measured)
    seen = remembering._broad.seen
    q = random_q(model, seed)
    _, before = measuring.distances(state(model, q))  # (every pair, nearest first)
    order_before = measuring.nearest(state(model, q), np.inf)[0]
    for _ in range(moves):
        q_next = np.clip(q + step * rng.uniform(-1.0, 1.0, model.nq), model.q_min, model.q_max)
        a, b = remembering.rows(state(model, q_next)), measuring.rows(state(model, q_next))
        np.testing.assert_array_equal(a.A, b.A)
        np.testing.assert_array_equal(a.lower, b.lower)
        pairs, after = measuring.nearest(state(model, q_next), np.inf)[:2]
        moved = seen.reach @ np.abs(q_next - q)
        last = np.empty_like(before)
        last[order_before] = before
        now = np.empty_like(after)
        now[pairs] = after
        assert np.all(now >= last - moved - 1e-6)
        q, before, order_before = q_next, after, pairs


def test_a_pair_that_cannot_have_come_near_is_not_measured_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """At the bench's start pose the broad phase keeps a torso-shoulder pair 69 mm apart (d_i = 50 mm): after
    a small move coal is not asked again; after a large one it is."""
    model = baxter.load("left")
    task = SelfCollisionAvoidance(model)
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    assert task._broad.candidates(model.update(q), model.data, task.influence_distance).size == 1
    calls = []
    measure = pin.computeDistance

    def counted(*args):
        calls.append(args[2])
        return measure(*args)

    monkeypatch.setattr(pin, "computeDistance", counted)
    assert task.rows(state(model, q)).m == 0 and calls == [6]
    small = q + np.array([0.01, -0.01, 0.0, 0.0, 0.0, 0.0, 0.0])  # (its points may have moved 5 mm)
    assert task.rows(state(model, small)).m == 0 and calls == [6]
    large = q + np.array([-0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # (its points may have moved 77 mm)
    task.rows(state(model, large))
    assert calls == [6, 6]


def test_a_pair_within_coal_s_margin_of_the_distance_is_measured_again() -> None:
    """A pair last measured less than ``MARGIN`` beyond the asked distance is measured again even when the
    joints have not moved (coal's error could hide that it is nearer); one farther is not."""
    broad = SelfCollisionAvoidance(LEFT)._broad
    seen, q, below = broad.seen, LEFT.neutral(), 10.0  # (every pair is within 10 m: all are candidates)
    seen.record(3, q, below + 0.5 * seen.MARGIN)
    seen.record(4, q, below + 2.0 * seen.MARGIN)
    found = broad.candidates(LEFT.update(q), LEFT.data, below)
    assert 3 in found and 4 not in found and found.size == len(broad.pairs) - 1
