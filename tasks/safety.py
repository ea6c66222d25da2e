"""Safety: hard joint limits (velocity box bounds) and the joint-limit inequality task of the top level.

All bounds are on the joint velocity ``qdot`` [rad/s] held over the control period ``dt`` [s], and never
exceed the joints' speed limits ``v_max``, also when ``q`` has drifted slightly outside its limits (then
they push it back in, at most at ``v_max``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskctl.task import Limit, Rows, State, Task
from tasks._arrays import identity, zeros


def approach_bounds(
    q: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray, gain: float, dt: float, v_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity bounds that close at most ``gain`` of the distance to ``[q_lo, q_hi]`` in one period.

    ``gain·(q_lo − q)/dt ≤ qdot ≤ gain·(q_hi − q)/dt``, both sides clipped to ``[−v_max, v_max]``: inside the
    interval they allow motion toward its edges, outside it they push back toward it [rad/s].
    """
    rate = gain / dt
    lower = np.minimum(np.maximum(rate * (q_lo - q), -v_max), v_max)
    upper = np.maximum(np.minimum(rate * (q_hi - q), v_max), -v_max)
    return lower, upper


def _check_gain(gain: float) -> float:
    if not 0.0 < gain <= 1.0:
        raise ValueError(f"gain must be in (0, 1], got {gain}")
    return float(gain)


@dataclass(eq=False)
class JointPositionLimits(Limit):
    """Hard joint position limits as velocity bounds: ``gain·(q_min − q)/dt ≤ qdot ≤ gain·(q_max − q)/dt``.

    Attributes:
        gain: fraction of the distance to a limit that may be closed in one control period, in (0, 1].
    """

    gain: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        self.gain = _check_gain(self.gain)

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on qdot [rad/s], within ``±v_max``."""
        model = state.model
        return approach_bounds(state.q, model.q_min, model.q_max, self.gain, state.dt, model.v_max)


@dataclass(eq=False)
class JointVelocityLimits(Limit):
    """Hard joint velocity limits ``|qdot| ≤ scale·v_max`` [rad/s].

    Attributes:
        scale: fraction of the model's speed limits, in (0, 1].
    """

    scale: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.scale = _check_gain(self.scale)

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """``(−scale·v_max, scale·v_max)`` [rad/s]."""
        upper = self.scale * state.model.v_max
        return -upper, upper


@dataclass(eq=False)
class JointLimitTask(Task):
    """Keep the joints out of a band of width ``margin`` inside their position limits (an inequality task).

    Rows: ``A = I``; ``lower``/``upper`` are the approach bounds (see :func:`approach_bounds`) of the safe
    interval ``[q_min + margin, q_max − margin]``: free motion inside it (up to ``v_max``), a push back toward
    it inside the band (at most ``v_max``). ``activation`` is the iCAT raised cosine of the band: 0 at its
    inner edge, 1 at (and beyond) the limit. ``reference`` is the rate toward the safe interval (0 inside it).

    Attributes:
        margin: band width [rad]; must be below half of every joint's range.
        gain: fraction of the distance to the safe interval closed per control period, in (0, 1].
    """

    margin: float = 0.1
    gain: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if not np.isfinite(self.margin) or self.margin <= 0:
            raise ValueError(f"margin must be positive, got {self.margin}")
        self.gain = _check_gain(self.gain)

    def rows(self, state: State) -> Rows:
        """Inequality rows on qdot [rad/s] with their activations."""
        model, q = state.model, state.q
        q_lo, q_hi = model.q_min + self.margin, model.q_max - self.margin
        if np.any(q_lo >= q_hi):
            raise ValueError(f"margin {self.margin} rad leaves no safe interval for a joint of {model.name}")
        lower, upper = approach_bounds(q, q_lo, q_hi, self.gain, state.dt, model.v_max)
        eye = identity(model.nq)
        if lower.max() <= 0.0 <= upper.min():  # every joint in its safe interval: no row is active
            inactive = zeros(model.nq)
            return Rows(eye, lower, upper, inactive, inactive, jacobian=eye)
        # In a band the bound that pushes back (upper < 0 or lower > 0) is the reference rate.
        reference = np.minimum(upper, 0.0) + np.maximum(lower, 0.0)
        depth = np.clip(np.maximum(q - q_hi, q_lo - q) / self.margin, 0.0, 1.0)
        activation = 0.5 - 0.5 * np.cos(np.pi * depth)
        return Rows(eye, lower, upper, activation, reference, jacobian=eye)
