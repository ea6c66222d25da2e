"""Analytic 6-dof IK: the 7-dof arm with its elbow roll ``e0`` locked, inverted by a damped SVD (sofar §3.13).

The 6×6 Jacobian is the real arm's pose-task Jacobian at the current ``q`` with the locked joint's column
removed (not a separate 6-dof DH model with wrong offsets, B13), so the locked joint may sit anywhere. It is
inverted with the bell-damped SVD ``V·diag(σ / (σ² + p(σ)²))·Uᵀ``, ``p(σ) = exp(−β σ²)`` (2020 HEAD:
β = −ln 0.5 / 1e−5, half damping at σ ≈ 3.2e−3) and applied to the pose task's desired twist (its own law,
e.g. ``v_ref + K·e``). The locked joint's velocity is 0; the command is scaled into the speed limits, then
clamped to the stack's hard bounds (see :class:`~taskctl.solvers.base.ClosedFormSolver`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from taskctl.solvers.base import PoseFollower, pose_rows
from taskctl.solvers.regpinv import damped_pinv
from taskctl.stack import Stack
from taskctl.task import State

#: β of the 2020 analytic IK (HEAD): p = ½ at σ = √1e−5 ≈ 3.2e−3, σ a singular value of the Jacobian.
BETA_ANALYTIC = -math.log(0.5) / 1e-5


class Analytic6Dof(PoseFollower):
    """Damped inverse of the 6×6 Jacobian with one joint locked (module docstring).

    Args:
        stack: hard limits and the (single) pose task; its other tasks must be constraints (kept, not
            moving the locked joint) or objectives (left out), see :class:`~taskctl.solvers.PoseFollower`.
        locked_joint: name of the locked joint (2020: joint 3 = ``left_e0``).
        task: name of the pose task (default: the stack's only :class:`~taskctl.task.PoseTask`).
        beta: bell constant of the damping [1/σ²], > 0.
    """

    name = "analytic6"

    def __init__(
        self,
        stack: Stack,
        *,
        locked_joint: str = "left_e0",
        task: str | None = None,
        beta: float = BETA_ANALYTIC,
    ) -> None:
        self.locked_joints = (locked_joint,)
        super().__init__(stack, task)
        if len(self.tasks) != 1:
            raise ValueError(f"analytic6 follows one pose task, the stack has {[t.name for t in self.tasks]}")
        if not (np.isfinite(beta) and beta > 0):
            raise ValueError(f"beta must be positive and finite, got {beta}")
        self.task, self.locked_joint, self.beta = self.tasks[0], locked_joint, float(beta)

    def command(self, state: State) -> np.ndarray:
        """The damped 6-dof solution with 0 on the locked joint [rad/s]."""
        names = state.model.joint_names
        if self.locked_joint not in names:
            raise ValueError(f"locked joint {self.locked_joint!r} is not a joint of {names}")
        rows = pose_rows(self.task, state)
        free = _free_joints(names, self.locked_joint)
        J6 = rows.A[:, free]
        if J6.shape != (6, 6):
            raise ValueError(f"analytic6 needs 6×6 once {self.locked_joint} is locked, got {J6.shape}")
        qdot = np.zeros(len(names))
        qdot[free] = damped_pinv(J6, self.beta) @ rows.lower  # (the desired twist)
        self._pose = (J6, rows.lower, free)
        return qdot

    def within(self, qdot: np.ndarray, held: np.ndarray, state: State) -> np.ndarray:
        """The pose task's damped least squares over the free joints' motions that keep the ``held``
        constraint rows at their values: ``x = x₀ + N·(J·N)^#·(v − J·x₀)``, N the null-space projector of
        the held rows (free joints only)."""
        J6, twist, free = self._pose
        x0, H = qdot[free], held[:, free]
        gram = H @ H.T
        gram[np.diag_indices_from(gram)] += 1e-12 * (1.0 + np.trace(gram))
        N = np.eye(len(free)) - H.T @ np.linalg.solve(gram, H)
        result = qdot.copy()
        result[free] = x0 + N @ (damped_pinv(J6 @ N, self.beta) @ (twist - J6 @ x0))
        return result


@lru_cache(maxsize=8)
def _free_joints(names: tuple[str, ...], locked: str) -> np.ndarray:
    """Indices of the joints other than ``locked`` (read-only)."""
    free = np.array([k for k, name in enumerate(names) if name != locked])
    free.flags.writeable = False
    return free
