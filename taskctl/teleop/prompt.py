"""``taskctl teleop --source SOURCE [--solver NAME] [--viewer]``: the interactive teleoperation session.

``--arms both`` drives both grippers (the 14-joint model, ``tasks.bimanual_stack``): ``--source`` given
twice (left, then right; the right one re-anchored at the right gripper, see
``taskctl.teleop.bimanual.right_arm_source``), or once with ``--mirror`` (the right arm follows the left's
motion mirrored across the body's plane of symmetry). Either or both of two sources may be ``phone``: one
server, one operator slot per phone arm (``&arm=left|right``); a stalled phone holds its own arm only.

The control loop runs in real time (``--rate`` Hz, measured timestamps) in the main thread; a reader thread
takes one command per line from stdin (``help`` lists them) and hands it to ``Session.command``. End of
input or Ctrl-C exits in order: the joint log is flushed and closed, the loop statistics are printed.
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import numpy as np

from robots import baxter
from taskctl.cli import numbers
from taskctl.model import RobotModel
from taskctl.reference import ReferenceSource
from taskctl.teleop import phone
from taskctl.teleop.bimanual import Mirrored, PairSource, right_arm_source
from taskctl.teleop.joint_log import JointLogWriter
from taskctl.teleop.loop import RateLoop
from taskctl.teleop.session import HELP, SIDES, Session, SessionState
from taskctl.teleop.sinks import MujocoSim
from taskctl.teleop.sources import EE_FRAME, SourceError, make_source
from taskctl.teleop.track import RATE_HZ, add_common_arguments, parse_q
from taskctl.teleop.tracker import ControllerTracker
from tasks.bimanual import GRIPPERS, bimanual_stack


def read_commands(session: Session, stream: TextIO) -> None:
    """Feed ``stream``'s lines to the session until it exits; end of input means ``exit``."""
    for line in stream:
        session.command(line)
        if session.state is SessionState.EXITED:
            return
    session.command("exit")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--source", required=True, action="append",
        help="halfcircle | trajectory:FILE | sofar-mat:DIR | replay:FILE | phone | sensorlogger "
        "(--arms both: left, then right)",
    )  # fmt: skip
    parser.add_argument("--arms", default="left", choices=["left", "both"], help="arms to drive")
    parser.add_argument("--mirror", action="store_true", help="--arms both: the right arm mirrors the left")
    add_common_arguments(parser)
    parser.add_argument("--viewer", action="store_true", help="open MuJoCo's viewer (needs a display)")
    parser.add_argument("--q0", type=numbers, help="start configuration Q1,…,Qn [rad] (default: neutral)")
    parser.add_argument("--limits", default="urdf", choices=sorted(baxter.LIMIT_SETS), help="joint limit set")
    parser.add_argument("--rate", type=_positive, default=RATE_HZ, help="control rate [Hz]")
    parser.add_argument("--log", type=Path, default=Path("out/teleop/log.csv"), help="joint log CSV")
    phone.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    both = args.arms == "both"
    model = baxter.load(args.arms, limits=args.limits)
    frames = GRIPPERS if both else (EE_FRAME,)
    live: phone.PhoneTeleop | None = None
    try:
        q0 = baxter.neutral(args.arms) if args.q0 is None else parse_q(args.q0, model)
        live = _live_source(args, model)
        sources = _source_maker(args, model, live)
        if live is None:
            sources(q0)  # fail before opening anything
        notify = _say if live is None else live.notify
        stack = bimanual_stack(model) if both else None
        tracker = ControllerTracker(
            model,
            args.solver,
            1.0 / args.rate,
            frames if both else EE_FRAME,
            stack,
            integration=args.integration,
        )
        sites = frames if both else EE_FRAME
        sim = MujocoSim(model, baxter.mujoco_model(), 1.0 / args.rate, args.kinematic, sites, args.viewer)
    except (SourceError, ValueError, KeyError, RuntimeError) as exc:
        print(f"taskctl teleop: error: {exc}", file=sys.stderr)
        return 2
    log = JointLogWriter(args.log, model.joint_names, frames[1:])
    session = Session(model, tracker, sim, sources, q0, log, notify)
    what = " + ".join(args.source) + (" (mirrored on the right)" if args.mirror else "")
    print(
        f"teleop: source {what}, solver {args.solver}, {args.rate:g} Hz, log {args.log}\n{HELP}",
        flush=True,
    )
    print(
        "warming up: one solve before the real-time loop (a first run compiles the kernels, 10–25 s) …",
        flush=True,
    )
    print(f"ready in {session.warm_up():.1f} s", flush=True)
    if live is not None:
        try:
            live.start(session)
        except OSError as exc:
            print(f"taskctl teleop: error: cannot listen on port {args.port}: {exc}", file=sys.stderr)
            session.close()
            sim.close()
            return 2
    threading.Thread(target=read_commands, args=(session, sys.stdin), daemon=True).start()
    loop = RateLoop(args.rate, realtime=True)
    try:
        loop.run(session.tick)
    except KeyboardInterrupt:
        session.command("exit")
    finally:
        session.close()
        sim.close()
        if live is not None:
            live.stop()
    stats = loop.stats
    print(
        f"{stats.ticks} ticks in {stats.elapsed:.2f} s ({stats.rate:.1f} Hz), {stats.budget_misses} over the "
        f"{1e3 / args.rate:g} ms budget, {session.failures} failed solves, {session.stalled_ticks} stalled "
        f"ticks; log {args.log}",
        flush=True,
    )
    return 0


def _live_source(args: argparse.Namespace, model: RobotModel) -> phone.PhoneTeleop | None:
    """The phone server when a ``--source`` is live (``phone`` or ``sensorlogger``). One arm, or both arms
    with ``--mirror``: its one source. Both arms with two sources: one server, one operator slot per live
    arm (``phone`` for either or both)."""
    live = [spec for spec in args.source if spec in phone.LIVE_SOURCES]
    if not live:
        return None
    if args.arms == "left" or args.mirror or len(args.source) != 2:
        if len(live) > 1 or args.source[0] not in phone.LIVE_SOURCES:
            raise ValueError("one live source per arm (with --mirror: the left arm's, given first)")
        return phone.PhoneTeleop.from_args(args, model, args.source[0])
    if "sensorlogger" in live:
        raise ValueError("--arms both with two sources: Sensor Logger has no hold button, use phone")
    arms = tuple(side for side, spec in zip(SIDES, args.source, strict=True) if spec in phone.LIVE_SOURCES)
    return phone.PhoneTeleop.from_args(args, model, arms)


def _source_maker(
    args: argparse.Namespace, model: RobotModel, live: phone.PhoneTeleop | None
) -> Callable[[np.ndarray], ReferenceSource]:
    """What builds the session's source at a start configuration, from ``--source``/``--arms``/``--mirror``;
    ``ValueError`` for a combination that does not fit."""
    specs = args.source
    if args.arms == "left":
        if len(specs) != 1 or args.mirror:
            raise ValueError("one arm takes one --source and no --mirror (use --arms both)")
        return live.make_source if live is not None else (lambda q: make_source(specs[0], model, q))
    if args.mirror == (len(specs) == 2) or len(specs) > 2:
        raise ValueError("--arms both takes two --source (left, right), or one --source and --mirror")
    if args.mirror:
        left = live.make_source if live is not None else (lambda q: make_source(specs[0], model, q))
        return lambda q: _mirrored_pair(left(q))
    arms = {} if live is None else live.arms

    def pair(q: np.ndarray) -> PairSource:
        left = live.arm_source("left", q) if "left" in arms else make_source(specs[0], model, q)
        right = live.arm_source("right", q) if "right" in arms else right_arm_source(specs[1], model, q)
        return PairSource(left, right, independent=live is not None)  # (a stalled phone holds its arm only)

    return pair


def _mirrored_pair(left: ReferenceSource) -> PairSource:
    return PairSource(left, Mirrored(left))


def _positive(text: str) -> float:
    value = float(text)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive rate in Hz, got {text}")
    return value


def _say(message: str) -> None:
    print(message, flush=True)
