"""The benchmark scenarios: named, deterministic tracking and reaching problems on the Baxter's left arm.

Each ``TrackingScenario`` holds a start configuration ``q0`` [rad] and a ``ReferenceSource`` for the
tracked frame (poses in the robot base frame); ``ReachScenario`` holds random start/goal pairs for the
convergence test.
Joints are addressed by name (``left_s0`` …), so the scenarios hold for any model that has the left arm.

- ``halfcircle``: the 2020 test (``research/sofar.md`` §4.1): from q = 0, the stretched arm's gripper swept
  1.2 rad about the ``left_s0`` axis at 0.3 rad/s (velocity steps at onset and stop). Generator: the sim's
  ``taskctl.teleop.sources.HalfCircle``.
- ``retract``: the 2020 report's second test: the gripper of the nearly stretched arm retracts 0.3 m on
  itself along the arm's x axis (the ``left_s0`` frame's x, the 2020 DH base x) at fixed orientation, over
  3 s (quintic, peak 0.19 m/s). It starts at q = (e1 = 0.3 rad, others 0), not at q = 0 as in 2020: at q = 0
  the first-order way to retract bends e1 negative, which the 2020 model allowed (e1 ≥ −0.3) and the URDF
  does not (e1 ≥ −0.05), so every differential solver stays stuck at the limit from there.
- ``figure8``: two figure-eights, 0.3 m wide and 0.2 m tall, in the vertical plane across the arm, in 9 s
  (peak 0.65 m/s, joint speeds up to ≈ 1.45 rad/s of the 1.5 allowed), with a ±0.35 rad orientation
  swing about the gripper's x axis.
- ``joint-limit``: the pose of a joint path that drives ``left_s0`` of the nearly stretched arm 0.5 rad past
  its upper limit and back (the other joints can make up only part of it): the solver must stop at the limit
  without violating it and keep tracking what it can.
- ``singularity``: the pose of a joint path that straightens elbow and wrist (``left_e1`` = ``left_w1`` = 0:
  the arm at its workspace boundary) and bends them back.
- ``self-collision``: the pose of a joint path from ``READY`` that drives the left gripper into the torso
  (``INTO_TORSO``: the gripper 0.15 m inside its front face), then across into the space of the right arm
  (held at q = 0; ``ACROSS``: the gripper at the right arm's lower elbow), and back, 3 s per segment. The
  reference is *free* where the path's own configuration keeps every self-collision pair of the standard
  stack at least its influence distance apart: there the tracking error is reported apart.
- ``random-reach``: N goals = FK of uniform random q within the joint limits narrowed by the standard stack's
  joint-limit band (0.1 rad: a pose whose only IK solutions need a joint inside the band is unreachable for
  that stack by design), each held as the reference until converged (≤ 1 mm and ≤ 1 mrad): success rate and
  time to converge, TRAC-IK style. The first attempt starts from the goal's own uniform random start; an
  attempt that stalls (a local minimum, in practice against joint limits) is restarted from a fresh uniform
  random configuration, seeded by (seed, goal, attempt) and so the same for every solver, until one converges
  or the goal's budget of 25 s simulated time (over all attempts) is spent. The time to converge counts
  every attempt; the first-attempt success rate and the attempts used are reported too.
- ``csv-smooth``: a smooth joint-space motion from the ``READY`` pose (every joint
  ``q0 + A·(1 − cos 2πkt/T)²/4``, k = 1…3 periods in T = 8 s: rest to rest, C², up to ≈ 0.6 rad/s), its
  gripper poses written by forward kinematics to a trajectory CSV at 50 Hz
  (``benchmarks.paths.write_trajectory_csv``) and read back as a ``trajectory:`` source: what
  ``taskctl track REF.csv`` does, interpolation included.
- ``phone``: the BROAD trial ``10_undisturbed_slow_translation_A`` (IMU at 285.7 Hz, slow translations)
  through the estimator pipeline and the teleop mapping (the sim's ``replay:`` source, clutch engaged
  throughout), recorded at 100 Hz from 35 s (the movement starts at 36.8 s) for 30 s (10 s with ``quick``),
  from the ``READY`` pose; skipped with a note when the recording is absent.
- ``bimanual``: both arms (14 joints, ``tasks.bimanual_stack``): from the grippers far apart, the left one
  reaches high across the body's midline while the right one reaches low toward it, so that their paths
  cross in the top view (0.52 m apart in height), and back (joint paths, 3 s each way). The arms never
  touch (the path keeps every pair ≥ 2.2 cm apart); tracking error is reported per arm.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import pinocchio as pin

from benchmarks.paths import (
    CurveReference,
    FigureEight,
    JointPathReference,
    Line,
    SampledReference,
    write_trajectory_csv,
)
from robots import baxter
from taskctl.model import RobotModel
from taskctl.reference import ReferenceSource
from taskctl.task import State
from taskctl.teleop.bimanual import PairSource
from taskctl.teleop.sources import EE_FRAME, HalfCircle, Trajectory, make_source
from tasks.bimanual import GRIPPERS
from tasks.collision import SelfCollisionAvoidance
from tasks.safety import JointLimitTask
from tasks.standard import standard_stack

DEFAULT_DATA_DIR = Path(__file__).resolve().parents[2] / "shared" / "data"
"""The shared data folder beside the repository (``../shared/data``), where the phone recording lives."""

PHONE_RECORDING = "broad/10_undisturbed_slow_translation_A.hdf5"
PHONE_START = 35.0  # [s]; the trial rests until 36.8 s
PHONE_WINDOW = 30.0
PHONE_QUICK_WINDOW = 10.0
PHONE_PERIOD = 0.01

REACH_COUNT = 1000
QUICK_REACH_COUNT = 40
REACH_POS_TOL = 1e-3
REACH_ROT_TOL = 1e-3
REACH_TIME = 25.0
REACH_STALL_WINDOW = 0.3
REACH_STALL_DROP = 0.1
REACH = "random-reach"

READY = {"left_s1": -0.55, "left_e1": 1.2, "left_w1": 0.9}
"""A well-conditioned left-arm pose [rad]: Baxter's neutral pose with elbow and wrist bent further, so that
the figure-eight stays clear of the stretched-elbow singularity (from the neutral e1 = 0.75 it does not)."""


class ScenarioUnavailableError(RuntimeError):
    """A scenario cannot be built here (e.g. its recording is absent); the message says why."""


STRETCHED = {"left_s0": 0.9, "left_s1": -0.3, "left_e1": 0.3, "left_w1": 0.3}
"""A nearly stretched left arm [rad], swung 0.9 rad about its shoulder: the start of ``joint-limit``."""
JOINT_LIMIT_OVERSHOOT = 0.5
"""How far past ``left_s0``'s upper limit the ``joint-limit`` target path goes [rad]."""


@dataclass(frozen=True)
class TrackingScenario:
    """Follow a reference from ``q0``.

    Attributes:
        name: scenario name.
        description: one line for reports.
        q0: start configuration [rad], ``model.joint_names`` order.
        source: the reference of ``frame`` (duration = the scenario's length).
        frame: the tracked frame.
        free: where the scenario knows it, whether the reference at time t [s] is free (reachable without
            the safety tasks having to act), else None.
    """

    name: str
    description: str
    q0: np.ndarray
    source: ReferenceSource
    frame: str = EE_FRAME
    free: Callable[[float], bool] | None = field(default=None, repr=False)

    @property
    def duration(self) -> float:
        """Length of the scenario [s]."""
        return float(self.source.duration)


@dataclass(frozen=True)
class ReachScenario:
    """Reach each goal pose, held as the reference, from its own start configuration, restarting a stalled
    attempt from a seeded random configuration (see ``start``) until one converges or the budget is spent.

    Attributes:
        name, description: as for ``TrackingScenario``.
        starts: (N, n) first-attempt start configurations [rad].
        goals: N goal poses of ``frame`` in the base frame (FK of reachable configurations).
        restart_range: (2, n) lower and upper joint values of the restart configurations [rad].
        seed: seed of the restart configurations.
        pos_tol, rot_tol: convergence thresholds [m], [rad].
        time_budget: simulated time allowed per goal, over all its attempts [s].
        stall_window, stall_drop: an attempt is given up (a stall) when its normalised error (the larger of
            the position and orientation errors over their tolerances) has not dropped by ``stall_drop`` of
            its value ``stall_window`` [s] earlier. With 10 % in 0.3 s that is a decay slower than ≈ 0.35/s,
            thirty times slower than the tracking gain's 10/s: the arm is stuck or creeping toward a local
            minimum of differential IK, in practice against a joint limit, and a restart is the quicker way.
            On 300 goals, against 1 % in 0.5 s, it raises the success (restarts included) of hqp and mink
            from 99.7 to 100 %, of iCAT from 98.0 to 99.3 %, of analytic6 from 85.3 to 91.3 %, in 12 to 21 %
            less time; it gives up more first attempts that would still have converged slowly (iCAT's
            first-attempt success drops from 53 to 28 %).
        frame: the controlled frame.
    """

    name: str
    description: str
    starts: np.ndarray
    goals: list[pin.SE3] = field(repr=False)
    restart_range: np.ndarray = field(repr=False)
    seed: int = 0
    pos_tol: float = REACH_POS_TOL
    rot_tol: float = REACH_ROT_TOL
    time_budget: float = REACH_TIME
    stall_window: float = REACH_STALL_WINDOW
    stall_drop: float = REACH_STALL_DROP
    frame: str = EE_FRAME

    def start(self, goal: int, attempt: int) -> np.ndarray:
        """The start configuration of attempt ``attempt`` (0, 1, …) at goal ``goal`` [rad]: ``starts[goal]``
        first, then uniform within ``restart_range``, seeded by ``(seed, goal, attempt)`` (the same for every
        solver and independent of the order the goals run in)."""
        if attempt == 0:
            return self.starts[goal]
        low, high = self.restart_range
        return low + (high - low) * np.random.default_rng((self.seed, goal, attempt)).random(len(low))


@dataclass(frozen=True)
class BimanualScenario:
    """Follow one reference per gripper with both arms from ``q0`` (14 joints, left arm first).

    Attributes:
        name, description: as for ``TrackingScenario``.
        q0: start configuration [rad] of the both-arm model.
        source: ``(left, right)`` references (a ``taskctl.teleop.bimanual.PairSource``).
    """

    name: str
    description: str
    q0: np.ndarray
    source: PairSource

    @property
    def duration(self) -> float:
        """Length of the scenario [s]."""
        return float(self.source.duration)


Scenario = TrackingScenario | ReachScenario | BimanualScenario


@dataclass(frozen=True)
class ScenarioOptions:
    """Knobs shared by every scenario builder.

    Attributes:
        quick: a smaller, faster variant (fewer random-reach goals, a shorter phone recording).
        reach_count: number of random-reach goals (default 1000; ``quick`` uses 40).
        seed: seed of every random draw [-].
        data_dir: the shared data folder (for ``phone``), or None.
    """

    quick: bool = False
    reach_count: int | None = None
    seed: int = 0
    data_dir: str | None = None


def configuration(model: RobotModel, angles: Mapping[str, float] | None = None) -> np.ndarray:
    """The configuration with the named joints at ``angles`` [rad] and every other joint at 0.

    ``KeyError`` names the model's joints when a name is unknown.
    """
    q = np.zeros(model.nq)
    for name, value in (angles or {}).items():
        if name not in model.joint_names:
            raise KeyError(f"unknown joint {name!r}; joints: {model.joint_names}")
        q[model.joint_names.index(name)] = value
    return q


def halfcircle(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """The 2020 half-circle test from q = 0."""
    q0 = configuration(model)
    source = HalfCircle.from_model(model, q0, EE_FRAME)
    return TrackingScenario(
        "halfcircle", "2020 test: 1.2 rad sweep of the stretched arm at 0.3 rad/s", q0, source
    )


def retract(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """The arm retracting on itself by 0.3 m along its x axis, from the elbow bent by 0.3 rad."""
    q0 = configuration(model, {"left_e1": 0.3})
    model.update(q0)
    start = model.frame_pose(EE_FRAME)
    arm_x = model.data.oMi[model.model.getJointId("left_s0")].rotation[:, 0]
    source = CurveReference(Line(start.translation, -0.3 * arm_x), start.rotation, move_duration=3.0)
    description = "2020 test 2: retract 0.3 m along the arm's x, elbow at 0.3 rad"
    return TrackingScenario("retract", description, q0, source)


def figure8(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """Two fast figure-eights across the arm with an orientation swing."""
    q0 = configuration(model, READY)
    model.update(q0)
    start = model.frame_pose(EE_FRAME)
    shoulder = model.data.oMi[model.model.getJointId("left_s0")].translation
    radial = start.translation - shoulder
    across = np.cross([0.0, 0.0, 1.0], radial)
    curve = FigureEight(
        start.translation,
        across / np.linalg.norm(across),
        np.array([0.0, 0.0, 1.0]),
        half_width=0.15,
        height=0.2,
        loops=2,
        tilt=0.35,
    )
    source = CurveReference(curve, start.rotation, move_duration=9.0, axis=np.array([1.0, 0.0, 0.0]))
    return TrackingScenario("figure8", "two 0.3 x 0.2 m figure-eights in 9 s, ±0.35 rad swing", q0, source)


def joint_limit(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """A path whose pose needs ``left_s0`` 0.5 rad beyond its upper limit, and back, with the arm nearly
    stretched so that the other joints can make up only part of the missing swing."""
    q0 = configuration(model, STRETCHED)
    beyond = q0.copy()
    s0 = model.joint_names.index("left_s0")
    beyond[s0] = model.q_max[s0] + JOINT_LIMIT_OVERSHOOT
    source = JointPathReference(model, EE_FRAME, [q0, beyond, q0], segment_duration=2.5)
    description = "pose needing left_s0 0.5 rad past its limit, and back"
    return TrackingScenario("joint-limit", description, q0, source)


def singularity(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """A path that straightens the arm to its workspace boundary and bends it back."""
    q0 = configuration(model, READY)
    straight = configuration(model, {**READY, "left_e1": 0.0, "left_w1": 0.0})
    source = JointPathReference(model, EE_FRAME, [q0, straight, q0], segment_duration=3.0)
    return TrackingScenario("singularity", "stretch elbow and wrist straight (boundary) and back", q0, source)


INTO_TORSO = {"left_s0": -0.36, "left_s1": -0.71, "left_e0": -0.26, "left_e1": 2.57, "left_w0": -0.48}
INTO_TORSO |= {"left_w1": 1.28}
"""A left arm folded inward [rad]: its gripper at (0.05, 0.05, 0.25) m in the base frame, inside the torso."""
ACROSS = {"left_s0": -1.29, "left_s1": -0.81, "left_e0": -0.52, "left_e1": 1.5, "left_w0": -1.47}
ACROSS |= {"left_w1": 0.7}
"""A left arm reaching across the body [rad]: its gripper at (0.40, −0.60, 0.33) m, in the elbow of the right
arm held at q = 0 (its fingers 55 mm inside)."""


def self_collision(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """Into the torso, across into the right arm, and back (see the module docstring)."""
    q0 = configuration(model, READY)
    waypoints = [q0, configuration(model, INTO_TORSO), configuration(model, ACROSS), q0]
    path = JointPathReference(model, EE_FRAME, waypoints, segment_duration=3.0)
    clearance = SelfCollisionAvoidance(_copy(model))
    description = "into the torso, across into the right arm, and back (3 s each)"
    return TrackingScenario("self-collision", description, q0, path, free=partial(_free, path, clearance))


def _copy(model: RobotModel) -> RobotModel:
    """A model of the same robot with its own kinematic state (for queries beside the controller's)."""
    return RobotModel(
        model.model, model.q_min, model.q_max, model.v_max, model.end_effectors, model.name,
        collision_model=model.collision_model,
    )  # fmt: skip


def _free(path: JointPathReference, task: SelfCollisionAvoidance, t: float) -> bool:
    """Whether the path's configuration at time ``t`` keeps every pair of ``task`` beyond its influence
    distance."""
    return _beyond_influence(task, path.joint_state(t)[0])


def _beyond_influence(task: SelfCollisionAvoidance, q: np.ndarray) -> bool:
    """Whether configuration ``q`` keeps every pair of ``task`` beyond its influence distance."""
    task.model.update(q)
    return len(task.distances(State(task.model, q, np.zeros_like(q), 0.01), task.influence_distance)[0]) == 0


def random_reach(model: RobotModel, options: ScenarioOptions) -> ReachScenario:
    """Random reachable goals (FK of uniform random q within the limits narrowed by the standard stack's
    joint-limit band) from uniform random starts within the limits; with collision geometry, goals and
    starts are drawn clear of self-collision (every pair of the standard stack's
    ``SelfCollisionAvoidance`` beyond its influence distance), since the stack keeps the arm out of the
    rest (restarts stay uniform: the stack pushes out of what they start in)."""
    count = options.reach_count or (QUICK_REACH_COUNT if options.quick else REACH_COUNT)
    if count < 1:
        raise ValueError(f"random-reach needs at least one goal, got {count}")
    rng = np.random.default_rng(options.seed)
    span = model.q_max - model.q_min
    band = limit_band(model)
    clear = _clear(model)
    starts = _draw(rng, count, model.q_min, span, clear)
    goal_q = _draw(rng, count, model.q_min + band, span - 2 * band, clear)
    goals = []
    for q in goal_q:
        model.update(q)
        goals.append(model.frame_pose(EE_FRAME))
    description = (
        f"{count} random reachable poses, ≤ 1 mm / 1 mrad within {REACH_TIME:g} s, restarts on a stall"
    )
    limits = np.stack([model.q_min, model.q_max])
    return ReachScenario(REACH, description, starts, goals, limits, options.seed)


def _clear(model: RobotModel) -> Callable[[np.ndarray], bool]:
    """Whether a configuration keeps every self-collision pair beyond its influence distance (always true
    for a model without collision geometry)."""
    if model.collision_model is None:
        return lambda q: True
    return partial(_beyond_influence, SelfCollisionAvoidance(_copy(model)))


def _draw(
    rng: np.random.Generator,
    count: int,
    low: np.ndarray,
    span: np.ndarray,
    keep: Callable[[np.ndarray], bool],
) -> np.ndarray:
    """``count`` configurations uniform in ``[low, low + span]`` that ``keep`` accepts (rejection) [rad]."""
    drawn: list[np.ndarray] = []
    while len(drawn) < count:
        q = low + span * rng.random(len(low))
        if keep(q):
            drawn.append(q)
    return np.array(drawn)


def limit_band(model: RobotModel) -> float:
    """The width of the standard stack's joint-limit band (its ``JointLimitTask`` margin) [rad]."""
    stack = standard_stack(model)
    return next(task.margin for task in stack.tasks() if isinstance(task, JointLimitTask))


CSV_MOTION = {  # joint: (amplitude [rad], periods in CSV_DURATION)
    "left_s0": (0.5, 1),
    "left_s1": (-0.3, 2),
    "left_e0": (0.4, 3),
    "left_e1": (-0.4, 2),
    "left_w0": (0.5, 3),
    "left_w1": (0.4, 1),
    "left_w2": (0.6, 2),
}
CSV_DURATION = 8.0  # [s]
CSV_REST = 1.0  # [s] at rest after the motion
CSV_PERIOD = 0.02  # [s] between CSV rows


def csv_smooth(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """A smooth joint-space motion's gripper poses, through a trajectory CSV (see the module docstring)."""
    q0 = configuration(model, READY)
    times = np.arange(0.0, CSV_DURATION + CSV_REST + 1e-9, CSV_PERIOD)
    phase = 2.0 * np.pi * np.minimum(times, CSV_DURATION) / CSV_DURATION
    amplitude, periods = (configuration(model, {j: v[i] for j, v in CSV_MOTION.items()}) for i in (0, 1))
    qs = q0 + amplitude * (1.0 - np.cos(np.outer(phase, periods))) ** 2 / 4.0
    with tempfile.TemporaryDirectory() as folder:
        path = write_trajectory_csv(Path(folder) / "smooth.csv", model, EE_FRAME, times, qs)
        source = Trajectory.from_csv(path)
    description = f"FK of a smooth 7-joint motion, {CSV_DURATION:g} s, as a 50 Hz trajectory CSV"
    return TrackingScenario("csv-smooth", description, q0, source)


def phone(model: RobotModel, options: ScenarioOptions) -> TrackingScenario:
    """The BROAD translation trial replayed through the estimator and teleop mapping (``replay:`` source),
    recorded at the control rate from 2 s before the movement starts."""
    path = Path(options.data_dir or DEFAULT_DATA_DIR) / PHONE_RECORDING
    if not path.is_file():
        raise ScenarioUnavailableError(f"skipped: the phone recording is absent ({path})")
    q0 = configuration(model, READY)
    window = PHONE_QUICK_WINDOW if options.quick else PHONE_WINDOW
    source = _recorded_phone(model, q0, str(path), window)
    description = (
        f"BROAD {path.stem}, {PHONE_START:g}–{PHONE_START + window:g} s through estimator and mapping"
    )
    return TrackingScenario("phone", description, q0, source)


_PHONE_CACHE: dict[tuple[str, str, bytes, float], SampledReference] = {}


def _recorded_phone(model: RobotModel, q0: np.ndarray, path: str, window: float) -> SampledReference:
    """The replayed references, computed once per process (the estimator runs at ≈ 0.7 ms per IMU sample)."""
    key = (model.name, path, q0.tobytes(), window)
    if key not in _PHONE_CACHE:
        replay = make_source(f"replay:{path}", model, q0)
        replay.clutch(True)  # hold-to-move held for the whole trial: translation follows the device
        _PHONE_CACHE[key] = SampledReference.record(replay, PHONE_START, window, PHONE_PERIOD)
    return _PHONE_CACHE[key]


_MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # (a left-arm configuration's mirror image)
BIMANUAL_APART = np.concatenate(
    [[0.3, -0.9, 0.0, 1.3, 0.0, 0.6, 0.0], _MIRROR * [0.3, -0.1, 0.0, 1.3, 0.0, 0.6, 0.0]]
)
BIMANUAL_CROSSED = np.concatenate(
    [[-1.2, -0.9, 0.0, 1.3, 0.0, 0.6, 0.0], _MIRROR * [-1.2, -0.1, 0.0, 1.3, 0.0, 0.6, 0.0]]
)
"""Both arms [rad], left arm raised (s1 −0.9), right one lowered (s1 −0.1): apart, and swung inward (the left
gripper past the midline, the right one up to it)."""


def bimanual(model: RobotModel, options: ScenarioOptions) -> BimanualScenario:
    """Crossing paths of both grippers (see the module docstring); builds its own both-arm model."""
    both = baxter.load("both", limits="urdf")
    waypoints = [BIMANUAL_APART, BIMANUAL_CROSSED, BIMANUAL_APART]
    left, right = (JointPathReference(both, frame, waypoints, segment_duration=3.0) for frame in GRIPPERS)
    description = "both grippers on crossing paths (left high, right low) and back, 3 s each"
    return BimanualScenario("bimanual", description, BIMANUAL_APART.copy(), PairSource(left, right))


Builder = Callable[[RobotModel, ScenarioOptions], Scenario]

BUILDERS: dict[str, Builder] = {
    "halfcircle": halfcircle,
    "retract": retract,
    "figure8": figure8,
    "joint-limit": joint_limit,
    "singularity": singularity,
    "self-collision": self_collision,
    "bimanual": bimanual,
    REACH: random_reach,
    "csv-smooth": csv_smooth,
    "phone": phone,
}


def names() -> list[str]:
    """Every scenario name, in report order."""
    return list(BUILDERS)


def build(name: str, model: RobotModel, options: ScenarioOptions | None = None) -> Scenario:
    """The scenario called ``name`` for ``model``; ``KeyError`` listing the names otherwise."""
    try:
        builder = BUILDERS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; scenarios: {', '.join(names())}") from None
    return builder(model, options or ScenarioOptions())
