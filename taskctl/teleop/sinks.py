"""Sinks: where joint commands go. ``MujocoSim`` (the MuJoCo Baxter, physics or kinematic) and
``CallbackSink`` (a user's function, e.g. a ROS publisher).

A sink implements ``apply(q_cmd, qdot_cmd, t)``, ``read() -> (q, ee_pose)`` and ``reset(q)`` (see
``taskctl.teleop.session.Sink``); a sink of several end effectors (both arms) reads a tuple of poses, in
the order they were named. Joints are matched by name; positions in rad, velocities in rad/s, poses
in the base (= MuJoCo world) frame.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots.baxter.mujoco_map import JointMap
from taskctl.metrics import SelfDistance
from taskctl.model import RobotModel

Poses = pin.SE3 | tuple[pin.SE3, ...]


class CallbackSink:
    """Sends every command to ``publish(q_cmd, qdot_cmd, t)`` and reports the commanded configuration back
    (open loop, end-effector pose by forward kinematics of ``model``). Use it to drive a real robot or a ROS
    node from the controller; ``reset(q)`` publishes ``q`` with zero velocity.

    Args:
        model: the robot model (joint order of the vectors given to ``publish``: ``model.joint_names``).
        publish: called once per tick with copies of the command.
        ee_frame: the frame whose pose ``read`` reports, or several (a tuple of poses).
    """

    def __init__(
        self,
        model: RobotModel,
        publish: Callable[[np.ndarray, np.ndarray, float], None],
        ee_frame: str | Sequence[str] = "left_gripper",
    ) -> None:
        self.model = model
        self.publish = publish
        self.ee_frame = ee_frame
        self._q = model.neutral()
        self._t = 0.0

    def apply(self, q_cmd: np.ndarray, qdot_cmd: np.ndarray, t: float) -> None:
        self._q = self.model.check_q(q_cmd).copy()
        self._t = t
        self.publish(self._q.copy(), np.array(qdot_cmd, dtype=float), t)

    def read(self) -> tuple[np.ndarray, Poses]:
        self.model.update(self._q)
        if isinstance(self.ee_frame, str):
            return self._q.copy(), self.model.frame_pose(self.ee_frame)
        return self._q.copy(), tuple(self.model.frame_pose(f) for f in self.ee_frame)

    def reset(self, q: np.ndarray) -> None:
        self.apply(q, np.zeros(self.model.nq), self._t)


class SelfCollisionMonitor:
    """The smallest distance between the robot's own geoms in a MuJoCo simulation [m] (negative: penetration).

    The pairs are those MuJoCo itself collides, by its rules: geoms of different bodies that are not welded
    together, nor a child and its parent (unless the parent is welded to the world), nor an excluded body
    pair, whose ``contype`` and ``conaffinity`` match; geoms of the world body (the floor) are left out.
    Distances are MuJoCo's ``mj_geomDistance``, for the pairs whose bounding spheres (``geom_rbound``) are
    less than ``reach`` apart.

    Args:
        mj_model: the MuJoCo model.
        reach: distances at or above it are not resolved [m].
    """

    def __init__(self, mj_model: mujoco.MjModel, reach: float = 0.2) -> None:
        self.mj_model = mj_model
        self.reach = float(reach)
        self.pairs = _self_pairs(mj_model)
        """(k, 2) geom ids of the monitored pairs."""
        self._rbound = mj_model.geom_rbound[self.pairs].sum(axis=1)
        self._robot = np.zeros(mj_model.ngeom, dtype=bool)
        self._robot[self.pairs.ravel()] = True

    def distance(self, data: mujoco.MjData) -> float:
        """The smallest pair distance at ``data``'s geom placements [m]; ``inf`` when no pair is nearer than
        ``reach``."""
        xpos = data.geom_xpos
        gaps = np.linalg.norm(xpos[self.pairs[:, 0]] - xpos[self.pairs[:, 1]], axis=1) - self._rbound
        nearest = float("inf")
        for a, b in self.pairs[gaps < self.reach].tolist():
            nearest = min(nearest, mujoco.mj_geomDistance(self.mj_model, data, a, b, self.reach, None))
        return nearest if nearest < self.reach else float("inf")

    def contact_depth(self, data: mujoco.MjData) -> float:
        """The smallest distance of the robot's self-contacts in ``data`` (≤ 0) [m]; ``inf`` without any."""
        count = data.ncon
        if count == 0:
            return float("inf")
        geoms = data.contact.geom[:count]
        own = self._robot[geoms[:, 0]] & self._robot[geoms[:, 1]]
        return float(data.contact.dist[:count][own].min()) if own.any() else float("inf")


def _self_pairs(mj_model: mujoco.MjModel) -> np.ndarray:
    """The geom pairs of :class:`SelfCollisionMonitor` as a (k, 2) array."""
    weld, parent = mj_model.body_weldid, mj_model.body_parentid
    body = mj_model.geom_bodyid
    contype, conaffinity = mj_model.geom_contype, mj_model.geom_conaffinity
    excluded = {frozenset(divmod(int(signature), 1 << 16)) for signature in mj_model.exclude_signature}
    pairs = []
    for a in range(mj_model.ngeom):
        for b in range(a + 1, mj_model.ngeom):
            wa, wb = weld[body[a]], weld[body[b]]
            if body[a] == 0 or body[b] == 0 or wa == wb:
                continue
            if (wa != 0 and wa == weld[parent[wb]]) or (wb != 0 and wb == weld[parent[wa]]):
                continue
            if frozenset((int(body[a]), int(body[b]))) in excluded:
                continue
            if contype[a] & conaffinity[b] or contype[b] & conaffinity[a]:
                pairs.append((a, b))
    return np.array(pairs, dtype=int).reshape(-1, 2)


class MujocoSim:
    """A MuJoCo robot driven by joint position targets.

    Physics mode (default): ``q_cmd`` is the configuration for the end of the control period; each ``apply``
    steps the physics (``mj_model.opt.timestep``, 2 ms for the Baxter MJCF = 500 Hz) until the simulation
    time reaches ``t + period``, moving the position target linearly from the previous command to ``q_cmd``
    (as a robot's joint interpolator does). The position actuators get ``q_cmd + lead·qdot_cmd``
    (``JointMap.ctrl_lead``), which turns their ``kp·(target − q) − kv·q̇`` into a PD law with velocity
    feed-forward; gravity is compensated by the MJCF's ``gravcomp``. Joints that ``model`` does not have
    (e.g. the other arm) hold their initial configuration.

    Kinematic mode: ``q_cmd`` is written into ``qpos`` and ``mj_kinematics`` runs (the poses are all that
    ``read`` needs; with a viewer or a video, the full ``mj_forward``).

    After each ``apply``, ``self_distance`` is the robot's smallest distance to itself [m] (see
    :class:`SelfCollisionMonitor`): at the end of the period, or the deepest self-contact of any physics
    step of it when that is smaller (negative: a penetration); ``inf`` when nothing is within 0.2 m.

    Args:
        model: the controller's robot model (joint names and order of every vector).
        mj_model: the MuJoCo model; joints and position actuators named like ``model.joint_names``.
        period: the control period [s].
        kinematic: kinematic instead of physics mode.
        ee_site: the MuJoCo site whose pose ``read`` reports, or several (a tuple of poses).
        viewer: open MuJoCo's passive viewer (needs a display).
        video: write an MP4 of the run there (offscreen rendering, ``MUJOCO_GL=egl``).
    """

    def __init__(
        self,
        model: RobotModel,
        mj_model: mujoco.MjModel,
        period: float = 0.01,
        kinematic: bool = False,
        ee_site: str | Sequence[str] = "left_gripper",
        viewer: bool = False,
        video: str | Path | None = None,
    ) -> None:
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self.model = model
        self.mj_model = mj_model
        self.data = mujoco.MjData(mj_model)
        self.period = float(period)
        self.kinematic = kinematic
        self._single = isinstance(ee_site, str)
        self.site_ids = [mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, s) for s in _names(ee_site)]
        for name, site in zip(_names(ee_site), self.site_ids, strict=True):
            if site < 0:
                raise KeyError(f"the MuJoCo model has no site named {name!r}")
        self.joints = JointMap(mj_model, model.joint_names)
        self.data.ctrl[:] = _all_position_targets(mj_model, self.data)
        self._q_target = self.joints.qpos(self.data)
        mujoco.mj_forward(mj_model, self.data)
        self.collisions = SelfCollisionMonitor(mj_model)
        self.self_distance = self.collisions.distance(self.data)
        """The robot's smallest distance to itself after the last ``apply`` or ``reset`` [m]."""
        self.self_distances = SelfDistance()
        """``self_distance`` of every ``apply`` so far (resets included)."""
        self._viewer = _open_viewer(mj_model, self.data) if viewer else None
        self._video = _VideoWriter(mj_model, video, 1.0 / period) if video is not None else None

    def apply(self, q_cmd: np.ndarray, qdot_cmd: np.ndarray, t: float) -> None:
        q_cmd = self.model.check_q(q_cmd)
        qdot_cmd = np.asarray(qdot_cmd, dtype=float)
        deepest = float("inf")  # (of the physics steps' self-contacts)
        if self.kinematic:
            self.joints.set_qpos(self.data, q_cmd)
            self.data.qvel[self.joints.dof_indices] = qdot_cmd
            self.data.time = t + self.period
            if self._viewer is None and self._video is None:
                mujoco.mj_kinematics(self.mj_model, self.data)
            else:
                mujoco.mj_forward(self.mj_model, self.data)
        else:
            self.data.time = min(
                self.data.time, t
            )  # a caller's clock that restarted rewinds the simulation's
            steps = max(1, round((t + self.period - self.data.time) / self.mj_model.opt.timestep))
            start = self._q_target
            for k in range(steps):  # the target of each step is the interpolated command at the step's start
                self.joints.set_ctrl(self.data, start + (q_cmd - start) * (k / steps), qdot_cmd)
                mujoco.mj_step(self.mj_model, self.data)
                deepest = min(deepest, self.collisions.contact_depth(self.data))
        self._q_target = q_cmd.copy()
        self.self_distance = min(self.collisions.distance(self.data), deepest)
        self.self_distances.add(self.self_distance)
        self._show()

    def read(self) -> tuple[np.ndarray, Poses]:
        q = self.joints.qpos(self.data)
        data = self.data
        poses = [
            pin.SE3(data.site_xmat[i].reshape(3, 3).copy(), data.site_xpos[i].copy()) for i in self.site_ids
        ]
        return q, poses[0] if self._single else tuple(poses)

    def reset(self, q: np.ndarray) -> None:
        q = self.model.check_q(q)
        self.joints.set_qpos(self.data, q)
        self.data.qvel[:] = 0.0
        self.joints.set_ctrl(self.data, q)
        self._q_target = q.copy()
        mujoco.mj_forward(self.mj_model, self.data)
        self.self_distance = self.collisions.distance(self.data)
        self._show()

    def close(self) -> None:
        """Close the viewer and finish the video."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._video is not None:
            self._video.close()
            self._video = None

    def _show(self) -> None:
        if self._viewer is not None:
            self._viewer.sync()
        if self._video is not None:
            self._video.add(self.data)


def _names(names: str | Sequence[str]) -> tuple[str, ...]:
    return (names,) if isinstance(names, str) else tuple(names)


def _all_position_targets(mj_model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Targets holding every joint-driven actuator at its joint's current position."""
    joints = mj_model.actuator_trnid[:, 0]
    return data.qpos[mj_model.jnt_qposadr[joints]].copy()


def _open_viewer(mj_model: mujoco.MjModel, data: mujoco.MjData):  # noqa: ANN202 - mujoco.viewer.Handle
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RuntimeError(
            "the MuJoCo viewer needs a display (DISPLAY/WAYLAND_DISPLAY is not set); use --video"
        )
    import mujoco.viewer

    return mujoco.viewer.launch_passive(mj_model, data)


class _VideoWriter:
    """Offscreen MP4 of the simulation, at most ``fps`` frames per second of simulated time (640×480 frames
    from above the left arm's workspace, shadows off)."""

    def __init__(self, mj_model: mujoco.MjModel, path: str | Path, rate: float, fps: float = 30.0) -> None:
        import imageio.v2 as imageio

        self.renderer = mujoco.Renderer(mj_model, height=480, width=640)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.camera = mujoco.MjvCamera()
        self.camera.lookat[:] = (0.3, 0.7, 0.0)
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 3.0, -160.0, -55.0
        self.every = max(1, round(rate / fps))
        self.writer = imageio.get_writer(str(path), fps=rate / self.every, macro_block_size=8)
        self.count = 0

    def add(self, data: mujoco.MjData) -> None:
        if self.count % self.every == 0:
            self.renderer.update_scene(data, self.camera)
            self.writer.append_data(self.renderer.render())
        self.count += 1

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
