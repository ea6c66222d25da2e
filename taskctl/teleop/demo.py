"""``taskctl demo [--out DIR] [--video] [--solver NAME] [--kinematic]``: the 2020 half-circle test on the
MuJoCo Baxter: the left gripper swept 1.2 rad about joint s0's axis at 0.3 rad/s from the zero pose, tracked
by the standard stack. Writes ``log.csv``, the figures of ``taskctl log plot``, ``summary.json`` (the keys of
``taskctl track``) and, with ``--video``, ``demo.mp4``.

The default limit set is the official URDF's; ``--limits sofar`` runs with the 2020 system's. At q = 0 the
elbow e1 sits 0.05 rad above its URDF lower limit, inside the stack's 0.1 rad joint-limit band: the band task
keeps it from going deeper without pushing it out, so the sweep is tracked the same with either set.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering for --video; must precede importing mujoco

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from robots import baxter  # noqa: E402
from taskctl.teleop.bimanual import mirrored_halfcircles  # noqa: E402
from taskctl.teleop.joint_log import read_joint_log  # noqa: E402
from taskctl.teleop.logplot import plot_log  # noqa: E402
from taskctl.teleop.sources import HalfCircle  # noqa: E402
from taskctl.teleop.track import add_common_arguments, format_summary, run_headless, write_summary  # noqa: E402
from tasks.bimanual import GRIPPERS, bimanual_stack  # noqa: E402


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    parser.add_argument("--video", action="store_true", help="also render demo.mp4 (offscreen)")
    add_common_arguments(parser)
    parser.add_argument("--limits", default="urdf", choices=sorted(baxter.LIMIT_SETS), help="joint limit set")
    parser.add_argument(
        "--arms",
        default="left",
        choices=["left", "both"],
        help="both: the half-circle on the left gripper and its mirror image on the right one",
    )


def run(args: argparse.Namespace) -> int:
    both = args.arms == "both"
    model = baxter.load("both" if both else "left", limits=args.limits)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    mode = "kinematic" if args.kinematic else "physics"
    what = "mirrored half-circles on both arms" if both else "half-circle"
    print(
        f"{what} on the MuJoCo Baxter ({mode}, solver {args.solver}, limits {args.limits}, "
        f"{args.integration} integration); warming up first (a first run compiles the kernels, 10–25 s)",
        flush=True,
    )
    try:
        if both:
            make_source = lambda q0: mirrored_halfcircles(model, q0)  # noqa: E731
            bimanual = {"frames": GRIPPERS, "stack": bimanual_stack(model)}
        else:
            make_source, bimanual = (lambda q0: HalfCircle.from_model(model, q0)), {}
        result = run_headless(
            model,
            make_source,
            solver=args.solver,
            q0=np.zeros(model.nq),
            log_path=out / "log.csv",
            kinematic=args.kinematic,
            video=out / "demo.mp4" if args.video else None,
            integration=args.integration,
            **bimanual,
        )
    except (ValueError, KeyError) as exc:
        print(f"taskctl demo: error: {exc}", file=sys.stderr)
        return 2
    write_summary(result.summary, out / "summary.json")
    plots = plot_log(read_joint_log(result.log_path), out, args.limits)
    print(format_summary(result))
    print("summary          ", out / "summary.json")
    print("figures          ", ", ".join(str(p) for p in plots))
    if args.video:
        print("video            ", out / "demo.mp4")
    return 0
