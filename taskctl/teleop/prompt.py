"""``taskctl teleop --source SOURCE [--solver NAME] [--viewer]``: the interactive teleoperation session.

The control loop runs in real time (``--rate`` Hz, measured timestamps) in the main thread; a reader thread
takes one command per line from stdin (``help`` lists them) and hands it to ``Session.command``. End of
input or Ctrl-C exits in order: the joint log is flushed and closed, the loop statistics are printed.
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import TextIO

from robots import baxter
from taskctl.cli import numbers
from taskctl.sim import MujocoSim
from taskctl.teleop import phone
from taskctl.teleop.joint_log import JointLogWriter
from taskctl.teleop.loop import RateLoop
from taskctl.teleop.session import HELP, Session, SessionState
from taskctl.teleop.sources import SourceError, make_source
from taskctl.teleop.track import RATE_HZ, add_common_arguments, parse_q
from taskctl.teleop.tracker import ControllerTracker


def read_commands(session: Session, stream: TextIO) -> None:
    """Feed ``stream``'s lines to the session until it exits; end of input means ``exit``."""
    for line in stream:
        session.command(line)
        if session.state is SessionState.EXITED:
            return
    session.command("exit")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--source",
        required=True,
        help="halfcircle | trajectory:FILE | sofar-mat:DIR | replay:FILE | phone | sensorlogger",
    )
    add_common_arguments(parser)
    parser.add_argument("--viewer", action="store_true", help="open MuJoCo's viewer (needs a display)")
    parser.add_argument("--q0", type=numbers, help="start configuration Q1,…,Q7 [rad] (default: neutral)")
    parser.add_argument("--limits", default="urdf", choices=sorted(baxter.LIMIT_SETS), help="joint limit set")
    parser.add_argument("--rate", type=_positive, default=RATE_HZ, help="control rate [Hz]")
    parser.add_argument("--log", type=Path, default=Path("out/teleop/log.csv"), help="joint log CSV")
    phone.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    model = baxter.load(limits=args.limits)
    live: phone.PhoneTeleop | None = None
    try:
        q0 = baxter.neutral() if args.q0 is None else parse_q(args.q0, model)
        if args.source in phone.LIVE_SOURCES:
            live = phone.PhoneTeleop.from_args(args, model)
            factory, notify = live.make_source, live.notify
        else:
            make_source(args.source, model, q0)  # fail before opening anything
            factory, notify = (lambda q: make_source(args.source, model, q)), _say
        tracker = ControllerTracker(model, args.solver, period=1.0 / args.rate, integration=args.integration)
        sim = MujocoSim(model, baxter.mujoco_model(), 1.0 / args.rate, args.kinematic, viewer=args.viewer)
    except (SourceError, ValueError, KeyError, RuntimeError) as exc:
        print(f"taskctl teleop: error: {exc}", file=sys.stderr)
        return 2
    log = JointLogWriter(args.log, model.joint_names)
    session = Session(model, tracker, sim, factory, q0, log, notify)
    print(
        f"teleop: source {args.source}, solver {args.solver}, {args.rate:g} Hz, log {args.log}\n{HELP}",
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


def _positive(text: str) -> float:
    value = float(text)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive rate in Hz, got {text}")
    return value


def _say(message: str) -> None:
    print(message, flush=True)
