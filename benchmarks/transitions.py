"""Transitions: the joint-velocity step and the jerk of a clutch or orientation switch (ramped or hard) and of
a collision pair's entry (smooth or hard rows).

The left gripper follows a :class:`Sweep` from the neutral pose (6 cm/s up while turning at 0.15 rad/s
about the base x axis, both reached with a smooth 1 s onset; the standard stack, the
session at 100 Hz, commands sent open loop to a ``CallbackSink``). Mid-sweep the operator
releases a part of the pose (``clutch off`` or ``orientation off``: it holds) and engages it again
``gap`` seconds later (it follows the sweep from there). For each switch, over the ``window`` (0.5 s)
centred on it: the largest joint-velocity step ``max_k ‖q̇_k − q̇_{k−1}‖∞`` [rad/s] and the RMS over the
ticks of the jerk norm ``‖(q̇_{k+1} − 2q̇_k + q̇_{k−1})/dt²‖₂`` [rad/s³], with the session's ramp
(``transition`` s) and with a hard switch (0 s).

Collision entry: the left gripper's pose along a joint path from ``READY`` into the torso (the
``self-collision`` scenario's first segment, in ``ENTRY_SEGMENT`` s): a finger enters the influence distance
approaching at about 0.63 m/s, four times ``ξ``. The same measures over the window centred on the first
command solved with the pair inside ``d_i``, with the standard stack's ``SelfCollisionAvoidance`` (smooth
entry) and with its plain damper rows (``entry_speed = approach_speed``: the hard entry).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from benchmarks.paths import JointPathReference
from benchmarks.scenarios import INTO_TORSO, READY, configuration
from robots import baxter
from taskctl.reference import Reference
from taskctl.task import State
from taskctl.teleop.session import Session
from taskctl.teleop.sinks import CallbackSink
from taskctl.teleop.tracker import ControllerTracker
from taskctl.transition import DEFAULT_DURATION, Ramp
from tasks.collision import SelfCollisionAvoidance
from tasks.standard import standard_stack

RATE_HZ = 100.0
#: The switches measured: (session command part, first switch time [s]); the second comes ``gap`` later.
SWITCHES = (("clutch", 2.0), ("orientation", 2.0))
#: The collision entry's joint path segment time [s] (from ``READY`` into the torso).
ENTRY_SEGMENT = 1.5
ENTRY = "collision entry"


class Sweep:
    """A straight-line translation at ``speed`` [m/s] along ``direction`` with a rotation at ``rate`` [rad/s]
    about the base-frame ``axis`` (the frame's rotation ``R(t) = exp(axis·θ(t))·R₀``), both reaching their
    speed with the quintic profile of :class:`taskctl.transition.Ramp` over ``onset`` seconds."""

    duration = math.inf

    def __init__(
        self,
        start: pin.SE3,
        direction: tuple[float, float, float] = (0.0, 0.0, 1.0),
        speed: float = 0.06,
        axis: tuple[float, float, float] = (1.0, 0.0, 0.0),
        rate: float = 0.15,
        onset: float = 1.0,
    ) -> None:
        self.start = pin.SE3(start)
        self.velocity = speed * np.asarray(direction) / np.linalg.norm(direction)
        self.omega = rate * np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        self.ramp = Ramp(0.0, onset)

    def at(self, t: float) -> Reference:
        T = self.ramp.duration
        tau = min(t / T, 1.0)
        travel = T * tau**4 * (2.5 - 3.0 * tau + tau * tau) + max(t - T, 0.0)  # ∫₀ᵗ s
        s, rate = self.ramp.value(t), self.ramp.rate(t)
        rotation = pin.exp3(self.omega * travel) @ self.start.rotation
        pose = pin.SE3(rotation, self.start.translation + self.velocity * travel)
        twist = np.concatenate([self.velocity, self.omega]) * s
        accel = np.concatenate([self.velocity, self.omega]) * rate
        return Reference(t, pose, twist, accel)


@dataclass(frozen=True)
class SwitchMeasure:
    """One switch: the largest joint-velocity step [rad/s] and the jerk RMS [rad/s³] around it; ``smooth``:
    ramped over ``duration`` s (a switch) or the smooth rows (a collision entry, ``duration`` 0)."""

    switch: str
    duration: float
    max_step: float
    jerk_rms: float
    smooth: bool


def run_switches(
    solver: str, part: str, duration: float, t_off: float = 2.0, gap: float = 0.8, window: float = 0.5
) -> list[SwitchMeasure]:
    """Release ``part`` ("clutch" or "orientation") at ``t_off`` and engage it at ``t_off + gap`` [s]; the
    two switches' measures (see the module docstring)."""
    model = baxter.load()
    qdots: list[np.ndarray] = []
    sink = CallbackSink(model, lambda q, qdot, t: qdots.append(qdot))
    tracker = ControllerTracker(model, solver, period=1.0 / RATE_HZ)
    q0 = model.neutral()
    model.update(q0)
    start = model.frame_pose("left_gripper")
    session = Session(model, tracker, sink, lambda _: Sweep(start), q0, transition=duration)
    session.command("start")
    qdots.clear()  # (the reset's zero command)
    dt = 1.0 / RATE_HZ
    switch_ticks = {round(t_off * RATE_HZ): "off", round((t_off + gap) * RATE_HZ): "on"}
    ticks = round((t_off + gap + window) * RATE_HZ) + 2
    for k in range(ticks):
        if k in switch_ticks:
            session.command(f"{part} {switch_ticks[k]}")
        session.tick(k * dt)
    qdot = np.array(qdots)
    return [
        SwitchMeasure(f"{part} {state}", duration, *_around(qdot, k, window), smooth=duration > 0)
        for k, state in sorted(switch_ticks.items())
    ]


def run_entry(
    solver: str, smooth: bool, segment: float = ENTRY_SEGMENT, window: float = 0.5
) -> SwitchMeasure:
    """The collision entry (see the module docstring) with the smooth or the hard rows; its measures."""
    model = baxter.load()
    stack = standard_stack(model)
    task = stack.task("SelfCollisionAvoidance")
    if not smooth:
        hard = SelfCollisionAvoidance(model, entry_speed=task.approach_speed)
        stack = stack.replaced(task.name, hard)
    qs: list[np.ndarray] = []
    qdots: list[np.ndarray] = []
    sink = CallbackSink(model, lambda q, qdot, t: (qs.append(q), qdots.append(qdot)))
    tracker = ControllerTracker(model, solver, period=1.0 / RATE_HZ, stack=stack)
    q0 = configuration(model, READY)
    path = JointPathReference(model, "left_gripper", [q0, configuration(model, INTO_TORSO)], segment)
    session = Session(model, tracker, sink, lambda _: path, q0)
    session.command("start")
    qs.clear()
    qdots.clear()  # (the reset's zero command)
    for k in range(round(path.duration * RATE_HZ)):
        session.tick(k / RATE_HZ)
    d_i, dt = task.influence_distance, 1.0 / RATE_HZ
    inside = [len(task.distances(State(model, q, q * 0.0, dt), d_i)[0]) > 0 for q in qs]
    if not any(inside):
        raise RuntimeError(f"{solver}: the collision entry never came within {task.influence_distance} m")
    entered = inside.index(True) + 1  # (the first command solved from a configuration inside d_i)
    return SwitchMeasure(ENTRY, 0.0, *_around(np.array(qdots), entered, window), smooth=smooth)


def _around(qdot: np.ndarray, k: int, window: float) -> tuple[float, float]:
    """The largest step ``‖q̇_j − q̇_{j−1}‖∞`` [rad/s] and the jerk RMS [rad/s³] of the commands ``qdot`` (one
    row per tick at :data:`RATE_HZ`) over the ``window`` [s] centred on tick ``k``."""
    half = round(window / 2 * RATE_HZ)
    segment = qdot[max(k - half - 1, 0) : k + half + 1]
    jerk = np.linalg.norm(np.diff(segment, n=2, axis=0), axis=1) * RATE_HZ**2
    return float(np.abs(np.diff(segment, axis=0)).max()), float(np.sqrt(np.mean(jerk**2)))


def measure(solver: str = "hqp", duration: float = DEFAULT_DURATION) -> list[SwitchMeasure]:
    """Every switch of :data:`SWITCHES`, ramped over ``duration`` s and hard, and the collision entry, smooth
    and hard, for ``solver``."""
    out = []
    for part, t_off in SWITCHES:
        out += run_switches(solver, part, duration, t_off) + run_switches(solver, part, 0.0, t_off)
    return [*out, run_entry(solver, True), run_entry(solver, False)]


def section(solvers: list[str], duration: float = DEFAULT_DURATION) -> tuple[str, list[dict]]:
    """The report's ``transitions`` section for these registry solvers: its Markdown and its records."""
    rows = {solver: measure(solver, duration) for solver in solvers}
    records = [{"solver": solver, **asdict(m)} for solver, measures in rows.items() for m in measures]
    intro = (
        "\n## transitions\n\nA clutch and an orientation switch mid-sweep, and a collision pair entering its "
        "influence distance faster than ξ (`benchmarks/transitions.py`): the largest joint-velocity step and "
        f"the jerk RMS in the 0.5 s around each, ramped over {duration:g} s vs a hard switch, and with the "
        "smooth vs the plain damper rows.\n\n"
    )
    return intro + format_table(rows) + "\n", records


def format_table(rows: dict[str, list[SwitchMeasure]]) -> str:
    """Markdown table: per solver and switch, max step and jerk RMS, smooth (ramped) vs hard."""
    lines = [
        "| solver | switch | max q̇ step smooth [rad/s] | hard | jerk RMS smooth [rad/s³] | hard |",
        "|---|---|---|---|---|---|",
    ]
    for solver, measures in rows.items():
        ramped = [m for m in measures if m.smooth]
        hard = {m.switch: m for m in measures if not m.smooth}
        for m in ramped:
            h = hard[m.switch]
            steps = f"{m.max_step:.4f} | {h.max_step:.4f}"
            lines.append(f"| {solver} | {m.switch} | {steps} | {m.jerk_rms:.1f} | {h.jerk_rms:.1f} |")
    return "\n".join(lines)
