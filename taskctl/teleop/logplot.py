"""``taskctl log plot LOG.csv [--out DIR]``: the 2020 report's figures from a joint log, as PNG files.

Figures: ``position_error.png`` (components and norm [mm]), ``orientation_error.png`` (rotation-vector
components and norm [mrad]), ``path.png`` (reference vs robot end-effector path: top view and coordinates
against time) and ``joint_velocities.png`` (commanded and measured joint velocities against their limits).
A log of both arms adds the first three for each other end effector, named ``<frame>_position_error.png`` …
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from robots.baxter import limit_vectors  # noqa: E402
from taskctl.teleop.joint_log import JointLog, read_joint_log  # noqa: E402

FIGURES = ("position_error.png", "orientation_error.png", "path.png", "joint_velocities.png")


def plot_log(log: JointLog, out: Path, limits: str = "urdf") -> list[Path]:
    """Write the four figures of ``log`` into ``out``; returns their paths. Joint velocity limits come from
    the Baxter limit set ``limits`` (left out for joints it does not know)."""
    out.mkdir(parents=True, exist_ok=True)
    if len(log) == 0:
        raise ValueError("the joint log has no rows to plot")
    paths = [out / name for name in FIGURES]
    _tracking(log, paths[:3])
    _velocities(log, limits, paths[3])
    for frame, other in log.others.items():
        named = [out / f"{frame}_{name}" for name in FIGURES[:3]]
        _tracking(other, named, f"{frame}: ")
        paths += named
    return paths


def _tracking(log: JointLog, paths: list[Path], title: str = "") -> None:
    """The error and path figures of one end effector."""
    _errors(log.t, log.pos_err * 1e3, "position error [mm]", ("x", "y", "z"), paths[0], title)
    _errors(log.t, log.ori_err * 1e3, "orientation error [mrad]", ("rx", "ry", "rz"), paths[1], title)
    _path(log, paths[2], title)


def _errors(
    t: np.ndarray, err: np.ndarray, label: str, names: tuple[str, ...], path: Path, title: str = ""
) -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, name in enumerate(names):
        ax.plot(t, err[:, k], lw=1, label=name)
    ax.plot(t, np.linalg.norm(err, axis=1), "k", lw=1.5, label="norm")
    ax.set(
        xlabel="t [s]", ylabel=label, title=title + label.split(" [")[0] + " (reference − robot, base frame)"
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    _save(fig, path)


def _path(log: JointLog, path: Path, title: str = "") -> None:
    fig = plt.figure(figsize=(11, 4.5))
    top = fig.add_subplot(1, 2, 1)
    top.plot(log.ref_pos[:, 0], log.ref_pos[:, 1], "C0", lw=3, alpha=0.5, label="reference")
    top.plot(log.ee_pos[:, 0], log.ee_pos[:, 1], "C3--", lw=1.2, label="robot")
    top.set(
        xlabel="x [m]",
        ylabel="y [m]",
        title=title + "end-effector path, top view (base frame)",
        aspect="equal",
    )
    top.grid(alpha=0.3)
    top.legend()
    coords = fig.add_subplot(1, 2, 2)
    for k, name in enumerate("xyz"):
        coords.plot(log.t, log.ref_pos[:, k], f"C{k}", lw=3, alpha=0.4, label=f"{name} reference")
        coords.plot(log.t, log.ee_pos[:, k], f"C{k}--", lw=1.2, label=f"{name} robot")
    coords.set(xlabel="t [s]", ylabel="position [m]", title="coordinates")
    coords.grid(alpha=0.3)
    coords.legend(fontsize=7, ncol=3)
    _save(fig, path)


def _velocities(log: JointLog, limits: str, path: Path) -> None:
    try:
        v_max = limit_vectors(limits, log.joint_names)[2]
    except KeyError:
        v_max = None
    n = len(log.joint_names)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.4 * n + 1), sharex=True, squeeze=False)
    measured = np.gradient(log.q_sim, log.t, axis=0) if len(log) > 1 else np.zeros_like(log.q_sim)
    for k, ax in enumerate(axes[:, 0]):
        ax.plot(log.t, log.qdot_cmd[:, k], "C0", lw=1, label="commanded")
        ax.plot(log.t, measured[:, k], "C1--", lw=0.8, label="measured")
        if v_max is not None:
            for sign in (-1, 1):
                ax.axhline(sign * v_max[k], color="r", lw=0.8, ls=":")
        ax.set_ylabel(f"{log.joint_names[k]}\n[rad/s]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("joint velocities (red: velocity limits)")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["plot"], help="what to do with the log")
    parser.add_argument("log", type=Path, help="joint log CSV (from taskctl demo/track/teleop)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: beside the log)")
    parser.add_argument("--limits", default="urdf", help="Baxter limit set for the velocity limits")


def run(args: argparse.Namespace) -> int:
    try:
        log = read_joint_log(args.log)
        paths = plot_log(log, args.out or args.log.parent, args.limits)
    except (OSError, ValueError) as exc:
        print(f"taskctl log: error: {exc}", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0
