"""Jacobian-transpose IK with error-norm-dependent gains (Buss 2004; the 2020 report's version, sofar §3.14).

For every pose-tracking task of the stack, with ``e = [p_ref − p; ρ]`` (base frame, m and rad) and the
velocity error ``ė = v_ref − J·q̇_prev`` (m/s, rad/s)::

    qdot = Σ Jᵀ·(Kp·e + Kd·ė)
    Kp = diag(wp₁₋₃·‖e_p‖, wp₄₋₆·‖e_o‖) / dt,   Kd = diag(wd₁₋₃·‖ė_p‖, wd₄₋₆·‖ė_o‖) / dt

i.e. ``Jᵀ·K·e`` is a joint displacement per control period ``dt``. The proportional term is off while ``‖e‖``
is within ``dead_band``; the command is then clamped joint by joint to the stack's hard bounds, as the 2020
``sat(·, −1, 1)`` (a gradient step gains nothing from keeping its direction: scaling it made the
``joint-limit`` scenario's worst error 0.29 m instead of 0.08 m). The 2020 defaults are
``wp = (20, 20, 20, 2, 2, 2)`` and no velocity term. Unlike the 2020 node (which returned zeros, B12) this
moves the robot; because the gain grows with the error, it lags a moving target by about a centimetre.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from taskctl.solvers.base import ClosedFormSolver, pose_rows, pose_tasks
from taskctl.stack import Stack
from taskctl.task import State

WP_2020 = (20.0, 20.0, 20.0, 2.0, 2.0, 2.0)


def _weights(values: Sequence[float], label: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{label} must be six finite non-negative values [x y z rx ry rz], got {values!r}")
    return arr


def norm_gains(weights: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Diagonal of ``diag(w₁₋₃·‖v_linear‖, w₄₋₆·‖v_angular‖)`` for a 6-vector ``v = [linear; angular]``."""
    return weights * np.repeat([np.linalg.norm(vector[:3]), np.linalg.norm(vector[3:])], 3)


class JacobianTranspose(ClosedFormSolver):
    """Jacobian-transpose solver (module docstring).

    Args:
        stack: hard limits and the pose-tracking task(s) to follow.
        task: name of the pose-tracking task (default: every task of the stack that names a frame).
        weights: wp, the six weights ``[x y z rx ry rz]`` of the proportional gain (2020: 20 and 2).
        velocity_weights: wd, the six weights of the velocity-error gain (0: no velocity term).
        dead_band: 6-D error norm (m and rad mixed, as in 2020) below which the proportional term is off.
    """

    name = "jtranspose"
    keep_direction = False

    def __init__(
        self,
        stack: Stack,
        *,
        task: str | None = None,
        weights: Sequence[float] = WP_2020,
        velocity_weights: Sequence[float] = (0.0,) * 6,
        dead_band: float = 1e-4,
    ) -> None:
        super().__init__(stack)
        self.tasks = pose_tasks(stack, task)
        self.weights = _weights(weights, "weights")
        self.velocity_weights = _weights(velocity_weights, "velocity_weights")
        if not (np.isfinite(dead_band) and dead_band >= 0):
            raise ValueError(f"dead_band must be finite and non-negative, got {dead_band}")
        self.dead_band = float(dead_band)

    def command(self, state: State) -> np.ndarray:
        """``Σ Jᵀ(Kp·e + Kd·ė)`` over the pose tasks [rad/s]."""
        qdot = np.zeros(state.model.nq)
        for task in self.tasks:
            rows = pose_rows(task, state)
            J, error = rows.jacobian, rows.error
            velocity_error = rows.feedforward - J @ state.qdot_prev
            push = norm_gains(self.velocity_weights, velocity_error) * velocity_error
            if np.linalg.norm(error) > self.dead_band:
                push += norm_gains(self.weights, error) * error
            qdot += J.T @ push
        return qdot / state.dt
