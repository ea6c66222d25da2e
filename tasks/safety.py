"""Safety: hard joint limits (velocity box bounds) and the joint-limit inequality task of the top level.

All bounds are on the joint velocity ``qdot`` [rad/s] held over the control period ``dt`` [s], and never
exceed the joints' speed limits ``v_max``, also when ``q`` has drifted slightly outside its limits (then
they push it back in, at most at ``v_max``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from taskctl.model import RobotModel
from taskctl.task import Constraint, Limit, Rows, State
from tasks._arrays import frozen, identity, zeros


def approach_bounds(
    q: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray, fraction: float, dt: float, v_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity bounds that close at most ``fraction`` of the distance to ``[q_lo, q_hi]`` in one period.

    ``fraction·(q_lo − q)/dt ≤ qdot ≤ fraction·(q_hi − q)/dt``, both sides clipped to ``[−v_max, v_max]``:
    inside the interval they allow motion toward its edges, outside it they push back toward it [rad/s].
    """
    q, v_max = np.asarray(q, dtype=float), np.asarray(v_max, dtype=float)
    lower, upper = _approach(q, np.stack([q_lo, q_hi]).astype(float), fraction / dt, v_max)
    return lower, upper


@njit(cache=True)
def _approach(q: np.ndarray, interval: np.ndarray, rate: float, v_max: np.ndarray) -> np.ndarray:
    """:func:`approach_bounds` of a stacked interval ``[q_lo; q_hi]`` (2×n): rows ``[lower; upper]``
    [rad/s] (compiled: the hard limits and the top-level task compute it at every tick)."""
    bounds = np.empty((2, q.shape[0]))
    for side in range(2):
        for i in range(q.shape[0]):
            bounds[side, i] = _approach_side(q, interval, rate, v_max, side, i)
    return bounds


@njit(cache=True)
def _band_bounds(
    q: np.ndarray, interval: np.ndarray, rate: float, v_max: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> None:
    """The approach bounds of ``interval`` with their pushing side cut at 0 (``lower ≤ 0 ≤ upper``: the
    :class:`JointLimitTask`'s rows) into ``lower``, ``upper`` [rad/s]."""
    for i in range(q.shape[0]):
        lower[i] = min(_approach_side(q, interval, rate, v_max, 0, i), 0.0)
        upper[i] = max(_approach_side(q, interval, rate, v_max, 1, i), 0.0)


@njit(cache=True)
def _narrow_to_approach(
    q: np.ndarray, interval: np.ndarray, rate: float, v_max: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> None:
    """``lower``, ``upper`` intersected in place with the approach bounds of ``interval`` [rad/s]."""
    for i in range(q.shape[0]):
        lower[i] = _larger(lower[i], _approach_side(q, interval, rate, v_max, 0, i))
        upper[i] = _smaller(upper[i], _approach_side(q, interval, rate, v_max, 1, i))


@njit(cache=True)
def _intersect(lo: np.ndarray, hi: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    """``lower``, ``upper`` intersected in place with ``[lo, hi]``."""
    for i in range(lower.shape[0]):
        lower[i] = _larger(lower[i], lo[i])
        upper[i] = _smaller(upper[i], hi[i])


@njit(cache=True)
def _larger(a: float, b: float) -> float:
    """``numpy.maximum`` of two floats (NaN when either is)."""
    return a if a >= b or a != a else b


@njit(cache=True)
def _smaller(a: float, b: float) -> float:
    """``numpy.minimum`` of two floats (NaN when either is)."""
    return a if a <= b or a != a else b


@njit(cache=True)
def _approach_side(
    q: np.ndarray, interval: np.ndarray, rate: float, v_max: np.ndarray, side: int, i: int
) -> float:
    """Joint i's approach bound toward side ``side`` (0: lower, 1: upper) of ``interval`` [rad/s]."""
    return _approach_rate(rate * (interval[side, i] - q[i]), v_max[i])


@njit(cache=True)
def _approach_rate(value: float, v_max: float) -> float:
    """``value`` clipped to ``[−v_max, v_max]`` (by comparisons, so that NaN stays NaN)."""
    if value < -v_max:
        return -v_max
    if value > v_max:
        return v_max
    return value


class _Interval:
    """A model's joint interval narrowed by ``margin``, stacked ``[q_min + margin; q_max − margin]`` (2×n)
    [rad], with the limit arrays it was derived from (``source``: q_min, q_max, v_max) and a writable copy
    of v_max (``v_max``: a compiled call types a read-only array the slow way); derived once per model and
    margin (the model's limit arrays are read-only).

    Raises:
        ValueError: when the margin leaves no interval for some joint.
    """

    def __init__(self, model: RobotModel, margin: float) -> None:
        self.source = (model.q_min, model.q_max, model.v_max)
        self.v_max = model.v_max.copy()
        self.margin = margin
        self.bounds = np.stack([model.q_min + margin, model.q_max - margin])
        if np.any(self.bounds[0] >= self.bounds[1]):
            raise ValueError(f"margin {margin} rad leaves no safe interval for a joint of {model.name}")

    @classmethod
    def of(cls, model: RobotModel, margin: float, cached: _Interval | None) -> _Interval:
        """``cached`` when it belongs to this model and margin, else a new interval."""
        if cached is not None and cached.margin == margin:
            q_min, q_max, v_max = cached.source
            if model.q_min is q_min and model.q_max is q_max and model.v_max is v_max:
                return cached
        return cls(model, margin)

    def approach(self, q: np.ndarray, fraction: float, dt: float) -> np.ndarray:
        """:func:`approach_bounds` of this interval at ``q``: rows ``[lower; upper]`` (2×n) [rad/s]."""
        return _approach(q, self.bounds, fraction / dt, self.v_max)


def _check_fraction(fraction: float) -> float:
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    return float(fraction)


@dataclass(eq=False)
class JointPositionLimits(Limit):
    """Hard joint position limits as velocity bounds:
    ``fraction·(q_min − q)/dt ≤ qdot ≤ fraction·(q_max − q)/dt``.

    Attributes:
        fraction: fraction of the distance to a limit that may be closed in one control period, in (0, 1].
    """

    fraction: float = 0.5
    _interval: _Interval | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.fraction = _check_fraction(self.fraction)

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on qdot [rad/s], within ``±v_max``."""
        interval = self._interval = _Interval.of(state.model, 0.0, self._interval)
        bounds = interval.approach(state.q, self.fraction, state.dt)
        return bounds[0], bounds[1]

    def narrow(self, state: State, lower: np.ndarray, upper: np.ndarray) -> None:
        """:meth:`bounds` intersected into ``lower``, ``upper`` (n,) in place, in one compiled pass (a
        subclass's own ``bounds``: by :meth:`Limit.narrow`)."""
        if type(self).bounds is not JointPositionLimits.bounds:
            super().narrow(state, lower, upper)
            return
        interval = self._interval = _Interval.of(state.model, 0.0, self._interval)
        _narrow_to_approach(state.q, interval.bounds, self.fraction / state.dt, interval.v_max, lower, upper)


@dataclass(eq=False)
class JointVelocityLimits(Limit):
    """Hard joint velocity limits ``|qdot| ≤ scale·v_max`` [rad/s].

    Attributes:
        scale: fraction of the model's speed limits, in (0, 1].
    """

    scale: float = 1.0
    _source: tuple[np.ndarray, float] | None = field(default=None, init=False, repr=False)
    _box: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)
    _bounds: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.scale = _check_fraction(self.scale)

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """``(−scale·v_max, scale·v_max)`` [rad/s], read-only (kept while the model and scale stay)."""
        self._keep(state)
        return self._bounds

    def narrow(self, state: State, lower: np.ndarray, upper: np.ndarray) -> None:
        """:meth:`bounds` intersected into ``lower``, ``upper`` (n,) in place, in one compiled pass (a
        subclass's own ``bounds``: by :meth:`Limit.narrow`)."""
        if type(self).bounds is not JointVelocityLimits.bounds:
            super().narrow(state, lower, upper)
            return
        self._keep(state)
        _intersect(*self._box, lower, upper)

    def _keep(self, state: State) -> None:
        """The bounds of the state's model, kept while the model and scale stay: writable (``_box``, for the
        compiled pass: it types a read-only array the slow way) and as read-only views (``_bounds``)."""
        v_max, scale = state.model.v_max, self.scale
        if self._source is None or self._source[0] is not v_max or self._source[1] != scale:
            upper = scale * v_max
            lower = -upper
            self._box = (lower, upper)
            self._bounds = (frozen(lower.view()), frozen(upper.view()))
            self._source = (v_max, scale)


@dataclass(eq=False)
class JointLimitTask(Constraint):
    """Keep the joints out of a band of width ``margin`` inside their position limits (an inequality task).

    Rows: ``A = I``; ``lower``/``upper`` are the approach bounds (see :func:`approach_bounds`) of the
    safe interval ``[q_min + margin, q_max − margin]`` with their pushing side cut at 0: inside the interval
    a joint may approach its edge (closing at most ``fraction`` of the distance per period, up to ``v_max``);
    inside the band it may not move deeper, but is not pushed out either, so a lower level is never
    sacrificed just because it started in a band (e.g. Baxter's e1 at 0, 0.05 rad above its URDF limit).
    ``activation`` is the iCAT raised cosine of the band: 0 at its inner edge, 1 at (and beyond) the limit.
    ``reference`` is the rate back toward the safe interval (0 inside it, at most ``v_max``): closed-form
    solvers such as iCAT track it, weighted by the activation.

    Attributes:
        margin: band width [rad]; must be below half of every joint's range.
        fraction: fraction of the distance to the safe interval closed per control period, in (0, 1].
    """

    margin: float = 0.1
    fraction: float = 0.5
    _interval: _Interval | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not np.isfinite(self.margin) or self.margin <= 0:
            raise ValueError(f"margin must be positive, got {self.margin}")
        self.fraction = _check_fraction(self.fraction)

    def rows(self, state: State) -> Rows:
        """Inequality rows on qdot [rad/s] with their activations."""
        model, q = state.model, state.q
        approach = self._approach(state)
        lower, upper = approach[0], approach[1]
        eye = identity(model.nq)
        # lower ≤ upper, so lower·upper ≤ 0 exactly when 0 is in [lower, upper] (NaN: inactive too).
        if not np.multiply(lower, upper).max() > 0.0:
            inactive = zeros(model.nq)  # every joint in its safe interval: no row is active
            return Rows(eye, lower, upper, inactive, inactive, jacobian=eye)
        q_lo, q_hi = self._interval.bounds
        # In a band the bound that pushes back (upper < 0 or lower > 0) is the reference rate.
        reference = np.minimum(upper, 0.0) + np.maximum(lower, 0.0)
        lower, upper = np.minimum(lower, 0.0), np.maximum(upper, 0.0)
        depth = np.maximum(q - q_hi, q_lo - q)
        depth *= np.pi / self.margin
        np.clip(depth, 0.0, np.pi, out=depth)  # π·(depth into the band), 0 to π
        activation = 0.5 - 0.5 * np.cos(depth)
        return Rows(eye, lower, upper, activation, reference, jacobian=eye)

    def write_rows(self, state: State, out: Rows) -> bool:
        """Fast path (see :meth:`Task.write_rows`): the bounds into ``out`` (A stays I)."""
        if out.lower.shape != (state.model.nq,):
            return False
        interval = self._interval = _Interval.of(state.model, self.margin, self._interval)
        _band_bounds(state.q, interval.bounds, self.fraction / state.dt, interval.v_max, out.lower, out.upper)
        return True

    def _approach(self, state: State) -> np.ndarray:
        """The approach bounds ``[lower; upper]`` (2×n) of the safe interval at ``state.q`` [rad/s]."""
        interval = self._interval = _Interval.of(state.model, self.margin, self._interval)
        return interval.approach(state.q, self.fraction, state.dt)
