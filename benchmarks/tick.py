"""``taskctl bench tick``: time one control tick (model update + task rows + solve) per solver configuration.

The standard stack (hard position and velocity limits; level 0 ``JointLimitTask`` and
``SelfCollisionAvoidance`` (``hqp-daqp-no-collision``: without it); level 1 ``FramePose`` of
``left_gripper`` following a moving target; level 2 ``Posture`` + ``MinJointVelocity``) on the Baxter left arm
is timed with every HQP backend and against mink's closest equivalent (FrameTask + PostureTask +
ConfigurationLimit + VelocityLimit, daqp, on the MuJoCo left arm; ``-collision``: with its
CollisionAvoidanceLimit on the standard stack's pairs), on a smooth circle the arm follows and,
``-saturated``, on one it cannot (a target running ahead: velocity limits active, levels going through their
QP; the share of HQP levels that did is reported). The goals compare like with like: the HQP without
collision avoidance against mink without, and with against with. ``hqp-daqp-qp-only`` solves every level
by its backend (no closed form, no compiled active-set method). A scaling sweep times the HQP (daqp) with
1 to 6 levels and with 7 vs 14 DoF (both arms, one FramePose per gripper). ``bimanual-collision`` is the
bimanual stack (``tasks.bimanual_stack``: both grippers, self-collision avoidance on both arms) with the
grippers 15 cm apart, so that arm-arm pairs are inside their influence distance and give rows at every tick;
``dof-7-collision`` is its left arm alone in the same reach (the standard stack; its arm-torso pairs give
about half the rows), the 7-DoF tick with as much collision work per arm. (``dof-7`` follows a circle where
no pair is near: the 14-DoF goal is checked against both.)

All configurations replay the same recorded trajectory (joint positions and targets of a closed-loop run) and
are interleaved round-robin, tick by tick, so that machine noise hits all of them alike. Target updates are
not timed (they happen between ticks in a real loop too).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mink
import mujoco
import numpy as np
import pinocchio as pin

from benchmarks.mink_solver import arm_model, collision_gain, collision_limit
from robots import baxter, catalog
from taskctl import HQP, Controller, RobotModel, Stack, State
from tasks import (
    FramePose,
    FrameTarget,
    JointLimitTask,
    JointPositionLimits,
    JointVelocityLimits,
    MinJointVelocity,
    Posture,
    bimanual_stack,
    standard_stack,
)
from tasks.bimanual import GRIPPERS
from tasks.collision import SelfCollisionAvoidance

DT = 0.01
RADIUS, FREQUENCY = 0.05, 0.5  # target circle [m], [Hz]
SATURATED = 0.25, 1.0  # a circle the arm cannot follow (1.6 m/s) [m], [Hz]
Q_START = {"left": np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])}
Q_START["right"] = Q_START["left"].copy()
#: Both arms reaching in front of the torso, grippers 15 cm apart (mirror images): arm-arm pairs active.
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
Q_CLOSE = np.concatenate(
    [[-1.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0], MIRROR * [-1.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0]]
)
FRAMES = {"left": "left_gripper", "right": "right_gripper"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CLI options of ``taskctl bench tick``."""
    parser.add_argument("--iterations", type=int, default=3000, help="timed ticks per configuration")
    parser.add_argument("--warmup", type=int, default=200, help="untimed ticks first")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    parser.add_argument(
        "--robot",
        choices=("baxter", *catalog.NAMES),
        default="baxter",
        help="baxter: every configuration below; another arm (robots.catalog): the HQP beside mink on it",
    )


@dataclass
class Trajectory:
    """Recorded joint positions and, per tracked frame, target poses and twists (base frame)."""

    q: list[np.ndarray]
    targets: dict[str, list[tuple[pin.SE3, np.ndarray]]]


def record(
    model: RobotModel,
    frames: tuple[str, ...],
    ticks: int,
    q0: np.ndarray | None = None,
    circle_size: tuple[float, float] = (RADIUS, FREQUENCY),
) -> Trajectory:
    """Closed-loop run of the standard stack following circles (``circle_size``: radius [m], frequency [Hz]):
    the states every configuration replays. It starts at ``q0`` (also the posture; default: Baxter's start
    pose of the arms of ``frames``)."""
    stack = standard_stack(model, frames, q0)
    controller = Controller(stack, HQP(stack), model, dt_nominal=DT)
    q = (
        np.concatenate([Q_START[side] for side in ("left", "right") if FRAMES[side] in frames])
        if q0 is None
        else q0
    )
    model.update(q)
    starts = {frame: model.frame_pose(frame) for frame in frames}
    trajectory = Trajectory([], {frame: [] for frame in frames})
    for k in range(ticks):
        t = k * DT
        for frame in frames:
            target = circle(starts[frame], t, *circle_size)
            stack.task(f"FramePose[{frame}]").set_target(*target)
            trajectory.targets[frame].append(target)
        trajectory.q.append(q)
        q = controller.step(q, t).q_next
    return trajectory


def circle(
    start: pin.SE3, t: float, radius: float = RADIUS, frequency: float = FREQUENCY
) -> tuple[pin.SE3, np.ndarray]:
    """A point moving on a circle in the base y-z plane through the start pose; orientation held."""
    w = 2 * np.pi * frequency
    offset = radius * np.array([0.0, np.sin(w * t), 1.0 - np.cos(w * t)])
    twist = np.concatenate([radius * w * np.array([0.0, np.cos(w * t), np.sin(w * t)]), np.zeros(3)])
    return pin.SE3(start.rotation, start.translation + offset), twist


# A configuration: ``prepare(k)`` sets tick k's targets (not timed) and returns the argument of ``tick``.
Config = tuple[Callable[[int], object], Callable[[object], None]]


def hqp_tick(model: RobotModel, stack: Stack, trajectory: Trajectory, **options: object) -> Config:
    """The HQP on ``stack``: a tick is the model update and the solve (which computes every task's rows).
    The tick function carries the solver (``tick.solver``: its counts of levels and of QP levels)."""
    solver = HQP(stack, **options)
    trackers = [task for task in stack.tasks() if isinstance(task, FrameTarget)]

    def prepare(k: int) -> State:
        for task in trackers:
            task.set_target(*trajectory.targets[task.frame][k])
        return State(model, trajectory.q[k], np.zeros(model.nq), DT, k * DT)

    def tick(state: State) -> None:
        model.update(state.q)
        solution = solver.solve(state)
        if not solution.ok:
            raise RuntimeError(f"{solver.name} failed during the benchmark: {solution.message}")

    tick.solver = solver
    return prepare, tick


def mink_tick(
    model: RobotModel,
    trajectory: Trajectory,
    spec: mujoco.MjSpec | None = None,
    ee: str = "left_gripper",
    q_posture: np.ndarray | None = None,
    collision: SelfCollisionAvoidance | None = None,
) -> Config:
    """mink's equivalent of the standard stack on the MuJoCo model ``spec`` (default: the Baxter MJCF)
    reduced to ``model``'s joints, tracking the site ``ee`` (see ``benchmarks.mink_solver``); with
    ``collision``, its ``CollisionAvoidanceLimit`` on that task's pairs too."""
    spec = mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)) if spec is None else spec
    mj = arm_model(spec, model.joint_names)
    configuration = mink.Configuration(mj)
    frame = mink.FrameTask(ee, "site", position_cost=1.0, orientation_cost=1.0, gain=min(1.0, 10 * DT))
    posture = mink.PostureTask(mj, cost=0.1, gain=DT)
    posture.set_target(model.neutral() if q_posture is None else q_posture)
    limits = [
        mink.ConfigurationLimit(mj, gain=0.5),
        mink.VelocityLimit(mj, dict(zip(model.joint_names, model.v_max, strict=True))),
    ]
    if collision is not None:
        limits.append(collision_limit(collision, mj))
        limits[-1].gain = collision_gain(collision, DT)
    targets = trajectory.targets[ee]

    def prepare(k: int) -> np.ndarray:
        frame.set_target(mink.SE3.from_matrix(targets[k][0].homogeneous))
        return trajectory.q[k]

    def tick(q: np.ndarray) -> None:
        configuration.update(q)
        mink.solve_ik(configuration, [frame, posture], DT, "daqp", damping=1e-6, limits=limits)

    return prepare, tick


def level_stack(model: RobotModel, levels: int) -> Stack:
    """1 to 6 levels of the standard tasks (from 4 levels on, tracking is split: position, orientation)."""
    frame = "left_gripper"
    safety = [JointLimitTask()]
    pose = [FramePose(frame)]
    position = [FramePose(frame, mask="position")]
    orientation = [FramePose(frame, mask="orientation", name="orientation")]
    comfort = [JointLimitTask(margin=0.3, name="comfort")]
    posture, minimum = [Posture(model.neutral())], [(MinJointVelocity(), 1e-2)]
    layouts = {
        1: [pose],
        2: [safety, pose],
        3: [safety, pose, posture + minimum],
        4: [safety, position, orientation, posture + minimum],
        5: [safety, position, orientation, posture, minimum],
        6: [safety, position, orientation, comfort, posture, minimum],
    }
    return Stack(layouts[levels], limits=[JointPositionLimits(fraction=0.5), JointVelocityLimits()])


def configurations(ticks: int) -> dict[str, Config]:
    """Every timed configuration: name -> (prepare, tick). Each has its own robot model, so that every tick
    pays its forward kinematics (a model shared by configurations would compute them for the first only)."""
    trajectory = record(baxter.load("left"), ("left_gripper",), ticks)
    trajectory_both = record(baxter.load("both"), ("left_gripper", "right_gripper"), ticks)
    saturated = record(baxter.load("left"), ("left_gripper",), ticks, circle_size=SATURATED)

    def standard(**options: object) -> Config:
        left = baxter.load("left")
        return hqp_tick(left, standard_stack(left), trajectory, **options)

    configs: dict[str, Config] = {}
    for backend in ("daqp", "proxqp", "osqp"):
        configs[f"hqp-{backend}"] = standard(backend=backend)
    configs["hqp-daqp-qp-only"] = standard(closed_form=False, active_set=False)
    no_collision = baxter.load("left")  # (the standard stack's SelfCollisionAvoidance left out: its cost)
    configs["hqp-daqp-no-collision"] = hqp_tick(
        no_collision, standard_stack(no_collision, collision=False), trajectory
    )
    configs["mink-daqp"] = mink_tick(baxter.load("left"), trajectory)
    pairs = standard_stack(baxter.load("left")).task("SelfCollisionAvoidance")
    configs["mink-daqp-collision"] = mink_tick(baxter.load("left"), trajectory, collision=pairs)
    left = baxter.load("left")
    configs["hqp-daqp-saturated"] = hqp_tick(left, standard_stack(left), saturated)
    left = baxter.load("left")
    configs["hqp-daqp-saturated-no-collision"] = hqp_tick(
        left, standard_stack(left, collision=False), saturated
    )
    configs["mink-daqp-saturated"] = mink_tick(baxter.load("left"), saturated)
    configs["mink-daqp-saturated-collision"] = mink_tick(baxter.load("left"), saturated, collision=pairs)
    for levels in range(1, 7):
        left = baxter.load("left")
        configs[f"levels-{levels}"] = hqp_tick(left, level_stack(left, levels), trajectory)
    configs["dof-7"] = standard()
    both = baxter.load("both")
    configs["dof-14"] = hqp_tick(
        both, standard_stack(both, ("left_gripper", "right_gripper")), trajectory_both
    )
    close = baxter.load("both")
    trajectory_close = record(close, GRIPPERS, ticks, Q_CLOSE)
    configs["bimanual-collision"] = hqp_tick(close, bimanual_stack(close), trajectory_close)
    left_close = baxter.load("left")
    trajectory_left_close = record(left_close, ("left_gripper",), ticks, Q_CLOSE[:7])
    configs["dof-7-collision"] = hqp_tick(left_close, standard_stack(left_close), trajectory_left_close)
    return configs


def arm_configurations(name: str, ticks: int) -> dict[str, Config]:
    """The HQP (standard stack, every backend; and a two-level stack: safety, pose) beside mink on an arm
    of ``robots.catalog``, replaying a circle of its end effector from its home pose."""
    recorded = catalog.load(name)
    trajectory = record(recorded.model, (recorded.ee,), ticks, recorded.home)

    def standard(**options: object) -> Config:
        arm = catalog.load(name)
        return hqp_tick(arm.model, standard_stack(arm.model, arm.ee, arm.home), trajectory, **options)

    configs: dict[str, Config] = {
        f"hqp-{backend}": standard(backend=backend) for backend in ("daqp", "proxqp")
    }
    configs["hqp-daqp-qp-only"] = standard(closed_form=False, active_set=False)
    arm = catalog.load(name)
    two_levels = Stack(
        [[JointLimitTask()], [FramePose(arm.ee)]],
        limits=[JointPositionLimits(fraction=0.5), JointVelocityLimits()],
    )
    configs["levels-2"] = hqp_tick(arm.model, two_levels, trajectory)
    arm = catalog.load(name)
    configs["mink-daqp"] = mink_tick(arm.model, trajectory, arm.mujoco_spec(), arm.ee, arm.home)
    return configs


def collision_rows(ticks: int, every: int = 10) -> dict[str, tuple[float, int]]:
    """Mean and smallest number of self-collision rows over the replayed states of ``bimanual-collision`` and
    of ``dof-7-collision`` (its left arm alone)."""
    counts: dict[str, tuple[float, int]] = {}
    for name, arms, frames, q0 in (
        ("bimanual-collision", "both", GRIPPERS, Q_CLOSE),
        ("dof-7-collision", "left", ("left_gripper",), Q_CLOSE[:7]),
    ):
        model = baxter.load(arms)
        trajectory = record(model, frames, ticks, q0)
        stack = bimanual_stack(model) if arms == "both" else standard_stack(model)
        task = stack.task("SelfCollisionAvoidance")
        rows = []
        for q in trajectory.q[::every]:
            model.update(q)
            rows.append(task.rows(State(model, q, np.zeros(model.nq), DT)).m)
        counts[name] = float(np.mean(rows)), int(min(rows))
    return counts


def measure(configs: dict[str, Config], iterations: int, warmup: int) -> dict[str, list[float]]:
    """Round-robin timing [µs]: at each tick every configuration runs once, in an order shuffled anew at
    every tick (seeded), so that no configuration always follows the same one (and inherits its cache
    state)."""
    names = list(configs)
    times: dict[str, list[float]] = {name: [] for name in names}
    clock = time.perf_counter
    rng = np.random.default_rng(0)
    for k in range(warmup + iterations):
        for index in rng.permutation(len(names)):
            name = names[index]
            prepare, tick = configs[name]
            argument = prepare(k)
            start = clock()
            tick(argument)
            elapsed = clock() - start
            if k >= warmup:
                times[name].append(elapsed * 1e6)
    return times


def summarise(times: dict[str, list[float]]) -> list[dict[str, float | str]]:
    """Median, p99 and mean per configuration [µs]."""
    rows = []
    for name, samples in times.items():
        ordered = sorted(samples)
        rows.append(
            {
                "name": name,
                "median_us": round(statistics.median(ordered), 2),
                "p99_us": round(ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))], 2),
                "mean_us": round(statistics.fmean(ordered), 2),
            }
        )
    return rows


def qp_shares(configs: dict[str, Config]) -> dict[str, float]:
    """Per HQP configuration, the share of its levels (over every tick run, warm-up included) that went
    through their QP."""
    shares = {}
    for name, (_, tick) in configs.items():
        solver = getattr(tick, "solver", None)
        if solver is not None and solver.levels_solved:
            shares[name] = solver.qp_levels / solver.levels_solved
    return shares


def checks(rows: list[dict[str, float | str]]) -> list[tuple[str, bool, str]]:
    """The speed goals, evaluated on this run."""
    med = {row["name"]: float(row["median_us"]) for row in rows}
    per_level = [med[f"levels-{k}"] for k in range(1, 7)]
    return [
        _ratio(med, "hqp-daqp-no-collision", "mink-daqp", 0.25),
        _ratio(med, "hqp-daqp", "mink-daqp-collision", 0.25),
        _ratio(med, "hqp-daqp-saturated-no-collision", "mink-daqp-saturated", 0.5),
        _ratio(med, "hqp-daqp-saturated", "mink-daqp-saturated-collision", 0.5),
        (
            "dof-14 ≤ 2 × dof-7",
            med["dof-14"] <= 2.0 * med["dof-7"],
            f"ratio {med['dof-14'] / med['dof-7']:.2f}",
        ),
        (
            "bimanual-collision ≤ 2 × dof-7",
            med["bimanual-collision"] <= 2.0 * med["dof-7"],
            f"ratio {med['bimanual-collision'] / med['dof-7']:.2f}",
        ),
        (
            "bimanual-collision ≤ 2 × dof-7-collision",
            med["bimanual-collision"] <= 2.0 * med["dof-7-collision"],
            f"ratio {med['bimanual-collision'] / med['dof-7-collision']:.2f}",
        ),
        (
            "levels: at most linear growth",
            per_level[-1] <= 6.0 * per_level[0],
            f"levels-6 / levels-1 = {per_level[-1] / per_level[0]:.2f} (linear: ≤ 6)",
        ),
    ]


def _ratio(med: dict[str, float], name: str, peer: str, goal: float) -> tuple[str, bool, str]:
    """The goal ``name ≤ goal × peer`` (medians of this run)."""
    ratio = med[name] / med[peer]
    return f"{name} ≤ {goal:g} × {peer}", ratio <= goal, f"ratio {ratio:.2f}"


def mink_ratio(rows: list[dict[str, float | str]]) -> list[tuple[str, bool, str]]:
    """The goal that applies to every robot: the HQP at most half mink's time."""
    med = {row["name"]: float(row["median_us"]) for row in rows}
    ratio = med["hqp-daqp"] / med["mink-daqp"]
    return [("hqp-daqp ≤ 0.5 × mink-daqp", ratio <= 0.5, f"ratio {ratio:.2f}")]


def run(args: argparse.Namespace) -> int:
    """Run the benchmark, print the table and the goals, optionally write JSON."""
    ticks = args.warmup + args.iterations
    robot = getattr(args, "robot", "baxter")
    configs = configurations(ticks) if robot == "baxter" else arm_configurations(robot, ticks)
    rows = summarise(measure(configs, args.iterations, args.warmup))
    shares = qp_shares(configs)
    header = f"{'configuration':<32} {'median µs':>10} {'p99 µs':>10} {'mean µs':>10} {'QP levels':>10}"
    print(f"{header}   ({robot})")
    for row in rows:
        share = shares.get(row["name"])
        row["qp_share"] = None if share is None else round(share, 4)
        shown = "" if share is None else f"{100 * share:.1f} %"
        times = f"{row['median_us']:>10.1f} {row['p99_us']:>10.1f} {row['mean_us']:>10.1f}"
        print(f"{row['name']:<32} {times} {shown:>10}".rstrip())
    if robot == "baxter":
        for name, (mean_rows, fewest) in collision_rows(ticks).items():
            print(f"{name}: {mean_rows:.1f} self-collision rows a tick on average (at least {fewest})")
    goals = checks(rows) if robot == "baxter" else mink_ratio(rows)
    for label, ok, detail in goals:
        print(f"{'PASS' if ok else 'MISS'}  {label}: {detail}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "robot": robot,
            "iterations": args.iterations,
            "results": rows,
            "goals": [{"goal": label, "met": ok, "value": detail} for label, ok, detail in goals],
        }
        args.json.write_text(json.dumps(payload, indent=2))
    return 0
