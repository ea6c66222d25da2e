"""Jacobian-transpose IK (Buss 2004; sofar §3.14) with two gain laws: Buss's optimal step, or the 2020 one.

For the pose-tracking tasks ``i`` of the stack, with ``e_i = [p_ref − p; ρ]`` (base frame, m and rad), their
frame Jacobians ``J_i`` and the task-space metric ``W = diag(wp)``, a joint displacement ``Δq`` leaves the
errors ``e_i − J_i·Δq`` to first order. The steepest-descent direction of ``½·Σ‖e_i − J_i·Δq‖²_W`` at
``Δq = 0`` is ``d = Σ J_iᵀ·W·e_i`` [rad].

``law="buss"`` (default) takes the step along ``d`` that minimises that linearised residual::

    α = argmin_α Σ‖e_i − α·J_i·d‖²_W = Σ⟨e_i, J_i·d⟩_W / Σ‖J_i·d‖²_W = ‖d‖² / Σ‖J_i·d‖²_W

(``Σ e_iᵀ·W·J_i·d = dᵀ·d``, so ``α > 0`` whenever ``d ≠ 0``), and commands ``qdot = β·α·d / dt``. With
``W = I`` and one task this is Buss's ``α = ⟨e, JJᵀe⟩ / ‖JJᵀe‖²``. α depends on the direction of the error,
not on its size, so the error at rest shrinks by a fixed factor per period (linear convergence) whose rate
is set by the condition number of ``W^½·J``. Only the ratios of ``wp`` matter. The default
``wp = (3, 3, 3, 1, 1, 1)`` weighs 1 mm of position like 1.7 mrad of orientation (a 0.58 m lever, the
arm's scale): over 500 configurations around Baxter's neutral pose it keeps the median condition number of
``W^½·J`` within 2 % of the best ratio (419, against 607 for ``W = I``). The step factor ``β = 0.8`` damps the
zig-zag of exact line searches: closed loop on eight targets that stop, the error is below 1 mm / 1 mrad
3.0 s after the stop on average, against 4.5 s with ``β = 1``; a smaller β lags more while the target moves.

``law="norm"`` is the 2020 law (after Buss's error-norm gains), ``qdot = Σ J_iᵀ·Kp·e_i / dt`` with
``Kp = diag(wp₁₋₃·‖e_p‖, wp₄₋₆·‖e_o‖)`` and ``wp = (20, 20, 20, 2, 2, 2)``: the gain vanishes with the error,
which then decays like 1/t at rest (12 mm 3 s after the target stops, 2 mm after 30 s).

Both laws add the velocity-error term ``Σ J_iᵀ·Kd·ė_i / dt``, ``ė_i = v_ref − J_i·q̇_prev`` (m/s, rad/s),
``Kd = diag(wd₁₋₃·‖ė_p‖, wd₄₋₆·‖ė_o‖)`` (default ``wd = 0``: none). A task whose 6-D error norm is within
``dead_band`` counts as on target (zero error). An error outside it that yields no joint motion (a zero
Jacobian, or an error orthogonal to every achievable twist) is a failed solve. The command is then clamped
joint by joint to the stack's hard bounds, as the 2020 ``sat(·, −1, 1)`` (a gradient step gains nothing from
keeping its direction: with Buss's gain, scaling it made the ``joint-limit`` scenario's worst error 0.31 m
instead of 0.11 m). Unlike the 2020 node (which returned zeros, B12) this moves the robot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from taskctl.solvers.base import PoseFollower, pose_rows
from taskctl.stack import Stack
from taskctl.task import Rows, State

WP_2020 = (20.0, 20.0, 20.0, 2.0, 2.0, 2.0)
WP_BUSS = (3.0, 3.0, 3.0, 1.0, 1.0, 1.0)
#: The default ``wp`` of each law.
DEFAULT_WEIGHTS = {"buss": WP_BUSS, "norm": WP_2020}


_ZERO_ERROR = np.zeros(6)
_ZERO_ERROR.flags.writeable = False


def _norm(vector: np.ndarray) -> float:
    """Euclidean norm of a small vector."""
    return math.sqrt(float(vector @ vector))


def _weights(values: Sequence[float], label: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{label} must be six finite non-negative values [x y z rx ry rz], got {values!r}")
    return arr


def norm_gains(weights: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Diagonal of ``diag(w₁₋₃·‖v_linear‖, w₄₋₆·‖v_angular‖)`` for a 6-vector ``v = [linear; angular]``."""
    return weights * np.repeat([np.linalg.norm(vector[:3]), np.linalg.norm(vector[3:])], 3)


def buss_step(
    jacobians: Sequence[np.ndarray], errors: Sequence[np.ndarray], weights: np.ndarray
) -> np.ndarray:
    """``α·d``: the joint displacement [rad] along ``d = Σ J_iᵀ·W·e_i`` minimising ``Σ‖e_i − α·J_i·d‖²_W``.

    ``jacobians`` are 6×n, ``errors`` 6-D (m and rad), ``weights`` the diagonal of ``W``. Zero when
    ``Σ‖J_i·d‖²_W = 0``, which implies ``d = 0`` (no division by zero).
    """
    direction = sum(J.T @ (weights * e) for J, e in zip(jacobians, errors, strict=True))
    moved = [J @ direction for J in jacobians]
    curvature = sum(float(v @ (weights * v)) for v in moved)
    if not curvature > 0.0:
        return np.zeros_like(direction)
    return (float(direction @ direction) / curvature) * direction


class JacobianTranspose(PoseFollower):
    """Jacobian-transpose solver (module docstring).

    Args:
        stack: hard limits and the pose-tracking task(s) to follow; its other tasks must be constraints
            (kept) or objectives (left out), see :class:`~taskctl.solvers.base.PoseFollower`.
        task: name of the pose task to follow (default: every :class:`~taskctl.task.PoseTask`).
        law: the proportional law, ``"buss"`` (optimal step along ``Jᵀ·W·e``) or ``"norm"`` (2020).
        weights: wp, six weights ``[x y z rx ry rz]``, not all zero (default: ``DEFAULT_WEIGHTS[law]``).
        velocity_weights: wd, the six weights of the velocity-error gain (0: no velocity term).
        dead_band: 6-D error norm (m and rad mixed, as in 2020) below which a task counts as on target.
        step: β, the fraction of Buss's optimal step taken, in (0, 1] (``law="buss"`` only).
    """

    name = "jtranspose"
    keep_direction = False

    def __init__(
        self,
        stack: Stack,
        *,
        task: str | None = None,
        law: str = "buss",
        weights: Sequence[float] | None = None,
        velocity_weights: Sequence[float] = (0.0,) * 6,
        dead_band: float = 1e-4,
        step: float = 0.8,
    ) -> None:
        super().__init__(stack, task)
        if law not in DEFAULT_WEIGHTS:
            raise ValueError(f"law must be one of {', '.join(DEFAULT_WEIGHTS)}, got {law!r}")
        self.law = law
        self.weights = _weights(DEFAULT_WEIGHTS[law] if weights is None else weights, "weights")
        if not np.any(self.weights > 0):
            raise ValueError("weights must not all be zero")
        self.velocity_weights = _weights(velocity_weights, "velocity_weights")
        if not (np.isfinite(dead_band) and dead_band >= 0):
            raise ValueError(f"dead_band must be finite and non-negative, got {dead_band}")
        if not 0 < step <= 1:
            raise ValueError(f"step must be in (0, 1], got {step}")
        self.dead_band = float(dead_band)
        self.step = float(step)

    def command(self, state: State) -> np.ndarray:
        """``(proportional displacement + Σ J_iᵀ·Kd·ė_i) / dt`` over the pose tasks [rad/s]."""
        rows = [pose_rows(task, state) for task in self.tasks]
        errors = [_ZERO_ERROR if _norm(row.error) <= self.dead_band else row.error for row in rows]
        displacement = self.proportional([row.jacobian for row in rows], errors)
        if not np.any(displacement) and any(np.any(error) for error in errors):
            raise ValueError("no descent direction: Jᵀ·W·e = 0 with the error outside the dead band")
        if self.velocity_weights.any():
            displacement = displacement + sum(self._velocity_push(row, state) for row in rows)
        return displacement / state.dt

    def proportional(self, jacobians: Sequence[np.ndarray], errors: Sequence[np.ndarray]) -> np.ndarray:
        """The proportional joint displacement of one period [rad] for the tasks' Jacobians and errors."""
        if self.law == "buss":
            return self.step * buss_step(jacobians, errors, self.weights)
        return sum(J.T @ (norm_gains(self.weights, e) * e) for J, e in zip(jacobians, errors, strict=True))

    def _velocity_push(self, rows: Rows, state: State) -> np.ndarray:
        """``Jᵀ·Kd·ė`` of one task, its joint displacement of one period [rad]."""
        velocity_error = rows.feedforward - rows.jacobian @ state.qdot_prev
        return rows.jacobian.T @ (norm_gains(self.velocity_weights, velocity_error) * velocity_error)
