"""Tracking-error summary of one run, shared by ``taskctl track``/``taskctl demo`` and the benchmark suite.

Keys of :func:`summarize` (units in the names): ``pos_err_max_m``, ``pos_err_rms_m``, ``ori_err_max_rad``,
``ori_err_rms_rad``, ``pos_limit_violations``, ``vel_limit_violations``, ``failures``, ``tick_median_us``,
``tick_p99_us``, ``pos_err_steady_max_m``, ``ori_err_steady_max_rad``; a simulated run adds the keys of
:class:`SelfDistance` (``min_distance_m``, ``penetrations``).

Steady-state window: every sample at least ``settle`` seconds (default 0.5 s) after the first sample and
after every *reference velocity step*, i.e. a change of the reference twist between two samples that implies
more than ``step_accel`` (default 5 m/s² on the linear part or 5 rad/s² on the angular part). Smooth
references have no steps; the half-circle has two (motion onset and stop).
"""

from __future__ import annotations

import numpy as np

SETTLE_S = 0.5
STEP_ACCEL = 5.0
LIMIT_TOL = 1e-9

SUMMARY_KEYS = (
    "pos_err_max_m",
    "pos_err_rms_m",
    "ori_err_max_rad",
    "ori_err_rms_rad",
    "pos_limit_violations",
    "vel_limit_violations",
    "failures",
    "tick_median_us",
    "tick_p99_us",
    "pos_err_steady_max_m",
    "ori_err_steady_max_rad",
)
SELF_DISTANCE_KEYS = ("min_distance_m", "penetrations")
"""The keys of :meth:`SelfDistance.summary`, which a simulated run adds to :data:`SUMMARY_KEYS`."""


def steady_mask(
    t: np.ndarray, ref_twist: np.ndarray, settle: float = SETTLE_S, step_accel: float = STEP_ACCEL
) -> np.ndarray:
    """Boolean mask of the samples in the steady-state window (see the module docstring).

    Args:
        t: (N,) sample times [s], non-decreasing.
        ref_twist: (N, 6) reference twists ``[v; ω]`` [m/s, rad/s].
        settle: time excluded after the start and after each step [s].
        step_accel: implied acceleration above which a twist change is a step [m/s², rad/s²].
    """
    t = np.asarray(t, dtype=float)
    twist = np.asarray(ref_twist, dtype=float).reshape(len(t), 6)
    mask = np.ones(len(t), dtype=bool)
    if len(t) == 0:
        return mask
    dt = np.maximum(np.diff(t), 1e-12)[:, None]
    rate = np.abs(np.diff(twist, axis=0)) / dt
    jumps = np.flatnonzero(
        (np.linalg.norm(rate[:, :3], axis=1) > step_accel)
        | (np.linalg.norm(rate[:, 3:], axis=1) > step_accel)
    )
    for onset in np.concatenate([[t[0]], t[jumps + 1]]):
        mask &= ~((t >= onset) & (t < onset + settle))
    return mask


def limit_violations(values: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = LIMIT_TOL) -> int:
    """Number of samples (rows of ``values``, (N, n)) with a joint outside ``[lower − tol, upper + tol]``."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    outside = (values < np.asarray(lower) - tol) | (values > np.asarray(upper) + tol) | ~np.isfinite(values)
    return int(np.count_nonzero(outside.any(axis=1)))


def summarize(
    *,
    t: np.ndarray,
    pos_err: np.ndarray,
    ori_err: np.ndarray,
    ref_twist: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    tick_us: np.ndarray,
    failures: int,
    settle: float = SETTLE_S,
) -> dict[str, float | int | None]:
    """Summary of a run.

    Args:
        t: (N,) tick times [s].
        pos_err: (N,) or (N, 3) position errors [m] (norms are taken of vectors).
        ori_err: (N,) or (N, 3) rotation-vector errors [rad].
        ref_twist: (N, 6) reference twists, for the steady window.
        q, qdot: (N, n) commanded joint positions [rad] and velocities [rad/s], checked against the limits.
        q_min, q_max, v_max: joint limits [rad, rad/s].
        tick_us: (M,) time spent in each control tick [µs].
        failures: number of ticks whose solve failed (the controller fell back or held).
        settle: steady-window settling time [s].

    Steady values are None when the steady window is empty.
    """
    pos = _norms(pos_err)
    ori = _norms(ori_err)
    steady = steady_mask(t, ref_twist, settle)
    v_max = np.asarray(v_max, dtype=float)
    ticks = np.asarray(tick_us, dtype=float)
    return {
        "pos_err_max_m": _max(pos),
        "pos_err_rms_m": _rms(pos),
        "ori_err_max_rad": _max(ori),
        "ori_err_rms_rad": _rms(ori),
        "pos_limit_violations": limit_violations(q, q_min, q_max),
        "vel_limit_violations": limit_violations(qdot, -v_max, v_max),
        "failures": int(failures),
        "tick_median_us": float(np.median(ticks)) if ticks.size else None,
        "tick_p99_us": float(np.percentile(ticks, 99)) if ticks.size else None,
        "pos_err_steady_max_m": _max(pos[steady]),
        "ori_err_steady_max_rad": _max(ori[steady]),
    }


def _norms(err: np.ndarray) -> np.ndarray:
    err = np.asarray(err, dtype=float)
    return np.linalg.norm(err, axis=1) if err.ndim == 2 else np.abs(err)


def _max(values: np.ndarray) -> float | None:
    return float(np.max(values)) if values.size else None


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values**2))) if values.size else None


class SelfDistance:
    """The robot's distance to itself over a run: ``min_distance_m``, the smallest over the ticks [m] (None
    when no tick resolved one, i.e. every pair stayed beyond the monitor's reach), and ``penetrations``, the
    ticks at which it was negative (geoms inside each other)."""

    def __init__(self) -> None:
        self.smallest = float("inf")
        self.penetrations = 0

    def add(self, distance: float) -> None:
        """One tick's smallest pair distance [m] (``inf``: none resolved)."""
        if distance < 0.0:
            self.penetrations += 1
        self.smallest = min(self.smallest, distance)

    def summary(self) -> dict[str, float | int | None]:
        """``{"min_distance_m": …, "penetrations": …}``."""
        finite = np.isfinite(self.smallest)
        smallest = float(self.smallest) if finite else None
        return dict(zip(SELF_DISTANCE_KEYS, (smallest, self.penetrations), strict=True))
