"""mink (kevinzakka/mink 1.3, Apache-2.0) behind the ``taskctl.Solver`` interface: the peer baseline.

mink solves one weighted QP per tick in the displacement ``Δq = qdot·dt`` (no priority levels, no inequality
tasks). The stack is mapped onto its closest equivalents, task by task:

==========================================  ===========================================================
taskctl                                     mink
==========================================  ===========================================================
``FramePose`` (gain K [1/s]) /              ``FrameTask`` (site of the same name, position and orientation
``FramePoseSecondOrder`` (gain √kp)         cost 1) with ``gain = min(1, K·dt)``; its target is the
                                            reference pose pushed ahead by ``v̄_ref/K`` so that mink's
                                            ``v = (K·dt/dt)·e`` becomes ``v̄_ref + K·e``, the CLIK law
                                            (``v̄_ref``: ``FrameTarget.mean_twist``)
``Posture`` (gain g, weight w)              ``PostureTask`` (cost ``posture_cost·√w``, gain ``min(1, g·dt)``)
``MinJointVelocity`` + level damping        ``solve_ik``'s Tikhonov ``damping``: the tracking level's
(uniform + singular, see ``Level``)          damping plus ``UNIFORM_SINGULAR_DAMPING`` (mink damps uniformly)
``JointPositionLimits`` (gain g)            ``ConfigurationLimit`` (same gain)
``JointVelocityLimits`` (scale s)           ``VelocityLimit`` (``s·v_max`` per joint)
``JointLimitTask`` (safety band)            none: mink has no inequality tasks; the hard limits above apply
``SelfCollisionAvoidance`` (d_s, d_i, ξ)    ``CollisionAvoidanceLimit`` on the same geom pairs (MuJoCo's
                                            geoms of the MJCF; its own weld and parent filters drop the
                                            shoulder's pairs with bodies welded to the world), minimum
                                            distance d_s, detection distance d_i, gain ``ξ·dt²/(d_i − d_s)``
                                            per tick: the same velocity damper, as a hard limit (mink 1.3
                                            bounds the step's distance change by ``gain·(d − d_s)/dt``:
                                            it divides by dt though its variable is the step Δq); below
                                            d_s it asks ḋ ≥ 0, where the task pushes apart; it has no
                                            smooth entry (the task's rows with ``entry_speed = ξ``)
==========================================  ===========================================================

Strict priority has no mink equivalent: every task sits in the one weighted objective. The QP backend is daqp
(mink's default). mink works on its own MuJoCo model of the arm (``arm_model``: the robot's MJCF with every
joint that is not in the taskctl model removed, i.e. welded at 0), so its forward kinematics and Jacobians
(MuJoCo's) are part of its solve time, as they are in real use.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import lru_cache

import mink
import mujoco
import numpy as np
import pinocchio as pin

from robots import baxter
from taskctl.model import RobotModel
from taskctl.solution import Solution, Solver, Status
from taskctl.stack import Stack
from taskctl.task import Limit, State, Task
from tasks.collision import SelfCollisionAvoidance
from tasks.optimization import MinJointVelocity, Posture
from tasks.safety import JointLimitTask, JointPositionLimits, JointVelocityLimits
from tasks.tracking import FramePose, FramePoseSecondOrder, FrameTarget

POSTURE_COST = 1e-2
UNIFORM_SINGULAR_DAMPING = 2e-4
"""What mink adds to the tracking level's damping [(rad/s)⁻²]: it damps uniformly, so it cannot take the
stack's singular damping (1e-2, only near singular directions) without biasing every tick; 2e-4 uniform was
as robust through the ``singularity`` scenario."""
QP_SOLVER = "daqp"


def arm_model(spec: mujoco.MjSpec, joint_names: Sequence[str]) -> mujoco.MjModel:
    """Compile ``spec`` with only the joints ``joint_names`` (others welded at 0, actuators and the equality
    constraints of removed joints dropped).

    The returned model's ``qpos`` is exactly ``joint_names``, in that order; ``ValueError`` otherwise.
    """
    spec = spec.copy()
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    removed = {joint.name for joint in spec.joints if joint.name not in joint_names}
    for joint in list(spec.joints):
        if joint.name in removed:
            spec.delete(joint)
    for equality in list(spec.equalities):  # (e.g. a URDF mimic joint's coupling)
        if {equality.name1, equality.name2} & removed:
            spec.delete(equality)
    model = spec.compile()
    names = tuple(model.joint(j).name for j in range(model.njnt))
    if names != tuple(joint_names) or model.nq != len(joint_names):
        raise ValueError(f"MJCF joints {names} do not match the taskctl model's {tuple(joint_names)}")
    return model


def for_baxter(stack: Stack, model: RobotModel) -> MinkSolver:
    """A ``MinkSolver`` on the Baxter MJCF reduced to ``model``'s joints."""
    return MinkSolver(stack, model, _baxter_arm(model.joint_names))


@lru_cache(maxsize=4)
def _baxter_arm(joint_names: tuple[str, ...]) -> mujoco.MjModel:
    return arm_model(mujoco.MjSpec.from_file(str(baxter.MJCF_PATH)), joint_names)


def _frame_type(model: mujoco.MjModel, frame: str) -> str:
    for kind, obj in (("site", mujoco.mjtObj.mjOBJ_SITE), ("body", mujoco.mjtObj.mjOBJ_BODY)):
        if mujoco.mj_name2id(model, obj, frame) >= 0:
            return kind
    raise KeyError(f"the MuJoCo model has no site or body named {frame!r}")


def _tracking_gain(task: FrameTarget) -> float:
    """The first-order feedback gain [1/s] equivalent to a tracking task's gains."""
    if isinstance(task, FramePose):
        gain = np.asarray(task.gain, dtype=float)
    elif isinstance(task, FramePoseSecondOrder):
        gain = np.sqrt(np.asarray(task.kp, dtype=float))
    else:
        raise TypeError(f"no mink equivalent of tracking task {type(task).__name__}")
    return float(np.min(gain))


class MinkSolver(Solver):
    """``mink.solve_ik`` with the stack's tasks and limits mapped as in the module docstring.

    Args:
        stack: the taskctl stack (one frame-tracking task, optionally a posture task, limits).
        mj_model: MuJoCo model whose joints are the taskctl model's joints, in order (see ``arm_model``).
        posture_cost: mink cost of the posture task relative to the frame task's 1.
    """

    name = "mink"

    def __init__(
        self, stack: Stack, model: RobotModel, mj_model: mujoco.MjModel, posture_cost: float = POSTURE_COST
    ) -> None:
        super().__init__(stack)
        names = tuple(mj_model.joint(j).name for j in range(mj_model.njnt))
        if names != model.joint_names:
            raise ValueError(f"MuJoCo joints {names} differ from the taskctl model's {model.joint_names}")
        self._configuration = mink.Configuration(mj_model)
        self._frame_task: FrameTarget | None = None
        self._posture: tuple[Posture, mink.PostureTask] | None = None
        self._collisions: list[tuple[SelfCollisionAvoidance, mink.CollisionAvoidanceLimit]] = []
        self._damping = 1e-12
        for index, level in enumerate(stack.levels):
            for task, weight in level.tasks:
                damping = level.damping + UNIFORM_SINGULAR_DAMPING
                self._map_task(task, weight, index, damping, mj_model, posture_cost)
        if self._frame_task is None:
            raise ValueError("the stack has no frame-tracking task for mink to follow")
        frame = self._frame_task.frame
        self._frame = mink.FrameTask(
            frame, _frame_type(mj_model, frame), position_cost=1.0, orientation_cost=1.0
        )
        self._gain = _tracking_gain(self._frame_task)
        self._tasks: list[mink.Task] = [self._frame] + ([self._posture[1]] if self._posture else [])
        self._limits = [_mink_limit(limit, model, mj_model) for limit in stack.limits]
        self._limits += [limit for _, limit in self._collisions]

    def _map_task(
        self,
        task: Task,
        weight: float,
        level: int,
        damping: float,
        mj_model: mujoco.MjModel,
        posture_cost: float,
    ) -> None:
        if isinstance(task, FrameTarget):
            if self._frame_task is not None:
                raise ValueError("mink adapter: more than one frame-tracking task")
            self._frame_task = task
            self._damping = max(damping, 1e-12)
        elif isinstance(task, Posture):
            self._posture = (task, mink.PostureTask(mj_model, cost=posture_cost * np.sqrt(weight)))
        elif isinstance(task, SelfCollisionAvoidance):
            self._collisions.append((task, collision_limit(task, mj_model)))
        elif not isinstance(task, MinJointVelocity | JointLimitTask):
            raise TypeError(
                f"no mink equivalent of task {task.name} ({type(task).__name__}) at level {level}"
            )

    def solve(self, state: State) -> Solution:
        """One ``mink.solve_ik`` step at ``state`` (never raises on a solver failure)."""
        start = time.perf_counter()
        n = state.model.nq
        try:
            self._configuration.update(state.q)
            self._set_targets(state)
            qdot = mink.solve_ik(
                self._configuration,
                self._tasks,
                state.dt,
                QP_SOLVER,
                damping=self._damping,
                limits=self._limits,
            )
        except (mink.NoSolutionFound, ValueError, np.linalg.LinAlgError) as exc:
            return Solution.failed(n, self.name, f"mink: {exc}", _elapsed_us(start))
        elapsed = _elapsed_us(start)
        if qdot.shape != (n,) or not np.all(np.isfinite(qdot)):
            return Solution.failed(n, self.name, "mink returned a non-finite velocity", elapsed)
        return Solution(qdot, Status.OK, self.name, [], elapsed)

    def _set_targets(self, state: State) -> None:
        task = self._frame_task
        if task.target is None:
            task.set_target_from_model(state.model)
        alpha = min(1.0, self._gain * state.dt)
        self._frame.gain = alpha
        horizon = state.dt / alpha
        twist = task.mean_twist(state.dt)  # the same feed-forward as the stack's FramePose
        ahead = pin.SE3(
            pin.exp3(twist[3:] * horizon) @ task.target.rotation,
            task.target.translation + twist[:3] * horizon,
        )
        self._frame.set_target(mink.SE3.from_matrix(ahead.homogeneous))
        for collision, limit in self._collisions:
            limit.gain = collision_gain(collision, state.dt)
        if self._posture is not None:
            posture, mink_posture = self._posture
            mink_posture.gain = min(1.0, posture.gain * state.dt)
            mink_posture.set_target(posture.q_pref)


def _mink_limit(limit: Limit, model: RobotModel, mj_model: mujoco.MjModel) -> mink.Limit:
    if isinstance(limit, JointPositionLimits):
        return mink.ConfigurationLimit(mj_model, gain=limit.fraction)
    if isinstance(limit, JointVelocityLimits):
        speeds = limit.scale * model.v_max
        return mink.VelocityLimit(mj_model, dict(zip(model.joint_names, speeds, strict=True)))
    raise TypeError(f"no mink equivalent of limit {limit.name} ({type(limit).__name__})")


def collision_gain(task: SelfCollisionAvoidance, dt: float) -> float:
    """The gain of mink's ``CollisionAvoidanceLimit`` that makes it the task's velocity damper for the period
    ``dt`` [s] (see the module docstring)."""
    rate = task.approach_speed / (task.influence_distance - task.security_distance)
    return min(1.0, rate * dt**2)


def collision_limit(task: SelfCollisionAvoidance, mj_model: mujoco.MjModel) -> mink.CollisionAvoidanceLimit:
    """mink's limit on the task's pairs: each Pinocchio MJCF geometry ``<body>Geom_<k>`` is the k-th geom of
    that body in MuJoCo (the gain is set per tick, see ``_set_targets``)."""

    def geom(name: str) -> int:
        body, k = name.rsplit("Geom_", 1)
        return int(mj_model.body_geomadr[mj_model.body(body).id]) + int(k)

    pairs = [([geom(a)], [geom(b)]) for a, b in task.pair_names]
    return mink.CollisionAvoidanceLimit(
        mj_model,
        pairs,
        minimum_distance_from_collisions=task.security_distance,
        collision_detection_distance=task.influence_distance,
    )


def _elapsed_us(start: float) -> float:
    return (time.perf_counter() - start) * 1e6
