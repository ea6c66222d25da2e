"""``taskctl model``: print the Baxter model summary and render one headless PNG of the robot at q = 0."""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
from matplotlib import image
from rich.console import Console
from rich.table import Table

import robots.baxter as baxter
from taskctl import RobotModel
from taskctl.geometry import matrix_to_quat

IMAGE_SIZE = (640, 480)
"""Width, height of the rendered PNG [px]."""

CAMERA = "front"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``taskctl model``."""
    parser.add_argument(
        "--arm", choices=baxter.ARMS, default="both", help="arm(s) of the model (default: both)"
    )
    parser.add_argument(
        "--limits", choices=sorted(baxter.LIMIT_SETS), default="urdf", help="joint limit set (default: urdf)"
    )
    parser.add_argument("--out", type=Path, default=Path("out/baxter.png"), help="PNG to write")


def run(args: argparse.Namespace) -> int:
    """Print the summary of ``args.arm`` with ``args.limits``, render the PNG to ``args.out``; returns 0."""
    robot = baxter.load(args.arm, args.limits)
    mj_model = baxter.mujoco_model()
    console = Console()
    console.print(
        f"[bold]Baxter[/bold] {args.arm} arm(s), limit set [bold]{args.limits}[/bold] — {baxter.MJCF_PATH}\n"
        f"{robot.nq} joints, {mj_model.nu} actuators, {mj_model.nbody - 1} bodies, "
        f"total mass {mj_model.body_subtreemass[0]:.2f} kg, timestep {mj_model.opt.timestep * 1e3:g} ms"
    )
    console.print(joint_table(robot, args.limits))
    console.print(gripper_table(robot))
    render_png(mj_model, args.out)
    console.print(f"rendered {IMAGE_SIZE[0]}×{IMAGE_SIZE[1]} view '{CAMERA}' at q = 0 to {args.out}")
    return 0


def joint_table(robot: RobotModel, limits: str) -> Table:
    """Joint limits of ``robot`` (rad and degrees, rad/s, N·m)."""
    table = Table(title=f"joints and '{limits}' limits")
    for column in (
        "joint",
        "lower [rad]",
        "upper [rad]",
        "lower [°]",
        "upper [°]",
        "v_max [rad/s]",
        "effort [N·m]",
    ):
        table.add_column(column, justify="left" if column == "joint" else "right")
    efforts = baxter.limit_set(limits)
    for name, lower, upper, speed in zip(
        robot.joint_names, robot.q_min, robot.q_max, robot.v_max, strict=True
    ):
        table.add_row(
            name,
            f"{lower:+.5f}",
            f"{upper:+.5f}",
            f"{np.degrees(lower):+.1f}",
            f"{np.degrees(upper):+.1f}",
            f"{speed:g}",
            f"{efforts[name].effort:g}",
        )
    return table


def gripper_table(robot: RobotModel) -> Table:
    """End-effector poses in the base frame at q = 0: position [m] and quaternion (w, x, y, z)."""
    robot.update(np.zeros(robot.nq))
    table = Table(title="end effectors at q = 0 (base frame)")
    for column in ("frame", "x [m]", "y [m]", "z [m]", "quaternion (w, x, y, z)"):
        table.add_column(column, justify="left" if column == "frame" else "right")
    for frame in robot.end_effectors:
        pose = robot.frame_pose(frame)
        quaternion = ", ".join(f"{v:+.4f}" for v in matrix_to_quat(pose.rotation))
        table.add_row(frame, *(f"{v:+.6f}" for v in pose.translation), f"({quaternion})")
    return table


def render_png(mj_model: mujoco.MjModel, path: Path) -> None:
    """Render the model at q = 0 from camera :data:`CAMERA`, shadows off, to the PNG ``path``."""
    data = mujoco.MjData(mj_model)
    mujoco.mj_forward(mj_model, data)
    width, height = IMAGE_SIZE
    with mujoco.Renderer(mj_model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=CAMERA)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        pixels = renderer.render()
    path.parent.mkdir(parents=True, exist_ok=True)
    image.imsave(path, pixels)
