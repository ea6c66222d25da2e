"""Smooth task transitions: a change of the stack or of a reference's mode ramps in over a set time.

A task switched on or off, a changed row mask (orientation tracking on/off) or a changed target mode (a
clutch engaged or released) would step the joint velocity command at the tick of the change. Here the change
is blended in over ``duration`` seconds with a quintic ramp ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` (τ = elapsed /
duration): ``s`` goes from 0 to 1 with zero rate and zero curvature at both ends, so the command's velocity
and acceleration stay continuous.

Why the blend is of solutions and references, not of row activations or weights: in a strict hierarchy a
level's optimum constrains every lower level, so scaling a level's rows by ``α > 0`` still freezes the
lower levels' freedom along them (only ``α = 0`` releases it, in one step), and a weight inside a level only
matters against the level's other tasks. Blending what two solves produce, ``qdot = (1 − s)·qdot_old +
s·qdot_new``, is exact for every solver (HQP, iCAT, Jacobian transpose, analytic, mink: each is solved as it
is) and keeps every linear constraint both solutions meet (hard bounds, safety inequality rows) because the
blend is a convex combination. It costs a second solve per tick while a ramp runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from taskctl.reference import Reference
from taskctl.solution import Solution, Solver, Status
from taskctl.task import State

#: The default transition time [s].
DEFAULT_DURATION = 0.3


@dataclass(frozen=True)
class Ramp:
    """A quintic ramp from 0 to 1 over ``duration`` seconds from ``t0`` (see the module docstring).

    A ``duration`` of 0 is a hard switch: ``s`` is 1 from ``t0`` on.
    """

    t0: float
    duration: float = DEFAULT_DURATION

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t0) and math.isfinite(self.duration) and self.duration >= 0):
            raise ValueError(f"a ramp needs a finite t0 and duration >= 0, got {self.t0}, {self.duration}")

    def value(self, t: float) -> float:
        """``s(t)`` in [0, 1] (0 before ``t0``, 1 from ``t0 + duration`` on)."""
        tau = self._tau(t)
        return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))

    def rate(self, t: float) -> float:
        """``ds/dt`` [1/s] (0 outside the ramp)."""
        if self.duration == 0:
            return 0.0
        tau = self._tau(t)
        return 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / self.duration

    def done(self, t: float) -> bool:
        """True once the ramp has reached 1."""
        return t >= self.t0 + self.duration

    def _tau(self, t: float) -> float:
        if t >= self.t0 + self.duration:
            return 1.0
        if t <= self.t0:
            return 0.0
        return min(max((t - self.t0) / self.duration, 0.0), 1.0)


class BlendedSolver(Solver):
    """Two solvers on two versions of a stack, blended by a ramp: ``qdot = (1 − s)·qdot_from + s·qdot_to``.

    The ramp starts at the first solve (its ``t0`` is that state's time). Both stacks should share their hard
    limits (the blend then respects them). When the ``to`` solve fails, the blend fails; when only the
    ``from`` solve fails, the ``to`` solution is used (the change is then a step, as without a ramp). The
    solution reports the ``to`` solver's levels.

    Args:
        source: the solver in use before the change.
        target: the solver of the changed stack.
        duration: ramp time [s] (0: a hard switch).
    """

    def __init__(self, source: Solver, target: Solver, duration: float = DEFAULT_DURATION) -> None:
        super().__init__(target.stack)
        self.source, self.target = source, target
        self.name = target.name
        self.duration = float(duration)
        Ramp(0.0, self.duration)  # (validates the duration)
        self.ramp: Ramp | None = None

    def solve(self, state: State) -> Solution:
        """The blended command of this tick (see the class docstring)."""
        if self.ramp is None:
            self.ramp = Ramp(state.t, self.duration)
        new = self.target.solve(state)
        s = self.ramp.value(state.t)
        if s >= 1.0 or not new.ok:
            return new
        old = self.source.solve(state)
        if not old.ok:
            return new
        qdot = old.qdot * (1.0 - s) + new.qdot * s
        message = f"blending {self.source.name} -> {self.target.name}, s = {s:.3f}"
        return Solution(qdot, Status.OK, self.name, new.levels, old.time_us + new.time_us, message)

    def done(self, t: float) -> bool:
        """True once the ramp (started by a solve) has reached 1 at time ``t``."""
        return self.ramp is not None and self.ramp.done(t)

    def reset(self) -> None:
        self.source.reset()
        self.target.reset()


class ReferenceBlend:
    """Smooths a step in a reference stream (e.g. the clutch released: the position holds from now on).

    At :meth:`begin` the last reference before the change is continued at constant twist (the motion the
    robot was following); :meth:`apply` then blends that continuation into the new references with a
    :class:`Ramp`: position ``p = p_a + s·(p_b − p_a)``, rotation ``R = exp(s·ρ)·R_a`` with
    ``ρ = log(R_b·R_aᵀ)``, twist ``v = v_a + s·(v_b − v_a) + ṡ·[p_b − p_a; ρ]`` (the angular part to first
    order in ρ), acceleration ``(1 − s)·a_a + s·a_b``. All in the base frame.
    """

    def __init__(self) -> None:
        self._ramp: Ramp | None = None
        self._last: Reference | None = None

    @property
    def active(self) -> bool:
        """True while a blend is running."""
        return self._ramp is not None

    def begin(self, last: Reference | None, duration: float = DEFAULT_DURATION) -> None:
        """Start a blend from ``last``, the reference tracked just before the change, at its time ``last.t``
        (None or a zero duration: no blend; a running blend is replaced, from where it was)."""
        if last is None or duration == 0:
            Ramp(0.0, duration)  # (validates the duration)
            self.cancel()
            return
        self._ramp, self._last = Ramp(last.t, duration), last

    def cancel(self) -> None:
        """Stop blending (references pass through unchanged)."""
        self._ramp = self._last = None

    def apply(self, ref: Reference) -> Reference:
        """The reference to track at ``ref.t`` (``ref`` itself once the ramp is over)."""
        ramp, last = self._ramp, self._last
        if ramp is None or last is None:
            return ref
        if ramp.done(ref.t):
            self.cancel()
            return ref
        s, rate = ramp.value(ref.t), ramp.rate(ref.t)
        elapsed = max(ref.t - ramp.t0, 0.0)
        p_a = last.pose.translation + last.twist[:3] * elapsed
        R_a = pin.exp3(last.twist[3:] * elapsed) @ last.pose.rotation
        dp = ref.pose.translation - p_a
        rho = pin.log3(ref.pose.rotation @ R_a.T)
        pose = pin.SE3(pin.exp3(s * rho) @ R_a, p_a + s * dp)
        twist = last.twist + s * (ref.twist - last.twist) + rate * np.concatenate([dp, rho])
        accel = (1.0 - s) * last.accel + s * ref.accel
        return Reference(ref.t, pose, twist, accel)
