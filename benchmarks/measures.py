"""Benchmark measures beyond the shared tracking summary (``taskctl.metrics.summarize``).

All inputs are per-tick series of one run sampled at times ``t`` [s] (non-decreasing). Positions are in the
robot base frame [m], joint values in rad, rad/s. Each function returns a plain float (or None when the
measure is undefined for the input, e.g. the lag of a reference that does not move).
"""

from __future__ import annotations

import numpy as np

ONSET_WINDOW_S = 0.5
MAX_LAG_S = 0.5
MOVING_TWIST = 1e-9
MIN_TRAVEL_M = 0.01


def motion_onset(t: np.ndarray, ref_twist: np.ndarray) -> float | None:
    """Time [s] of the first sample whose reference twist is non-zero, None if the reference never moves."""
    moving = np.flatnonzero(np.linalg.norm(np.asarray(ref_twist, dtype=float), axis=1) > MOVING_TWIST)
    return float(np.asarray(t)[moving[0]]) if moving.size else None


def onset_peak(
    t: np.ndarray, norms: np.ndarray, ref_twist: np.ndarray, window: float = ONSET_WINDOW_S
) -> float | None:
    """Largest of the error ``norms`` (N,) in the ``window`` seconds after the reference starts moving (the
    2020 report's "first peak"). None if the reference never moves."""
    onset = motion_onset(t, ref_twist)
    if onset is None:
        return None
    t = np.asarray(t, dtype=float)
    norms = np.asarray(norms, dtype=float)
    inside = (t >= onset) & (t < onset + window)
    return float(np.max(norms[inside]))


def tracking_lag(
    t: np.ndarray, ref_pos: np.ndarray, pos: np.ndarray, max_lag: float = MAX_LAG_S
) -> float | None:
    """The delay τ [s] in ``[0, max_lag]`` that best explains the measured path as the delayed reference:
    ``argmin_τ mean ‖p(t) − p_ref(t − τ)‖²`` over whole samples (resolution = the sample period).

    None when the reference travels less than 1 cm (a lag is meaningless for a nearly still target) or the
    samples are too few.
    """
    t = np.asarray(t, dtype=float)
    ref_pos = np.asarray(ref_pos, dtype=float)
    pos = np.asarray(pos, dtype=float)
    if len(t) < 3 or np.sum(np.linalg.norm(np.diff(ref_pos, axis=0), axis=1)) < MIN_TRAVEL_M:
        return None
    period = float(np.median(np.diff(t)))
    shifts = range(min(int(round(max_lag / period)), len(t) - 2) + 1)
    costs = [np.mean(np.sum((pos[k:] - ref_pos[: len(t) - k]) ** 2, axis=1)) for k in shifts]
    return float(np.argmin(costs)) * period


def limit_excess(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Worst excess of any joint beyond ``[lower, upper]`` over all samples (0 when always inside); inf for a
    non-finite value. Units of ``values``."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    if not np.all(np.isfinite(values)):
        return float("inf")
    excess = np.maximum(values - np.asarray(upper), np.asarray(lower) - values)
    return float(max(np.max(excess, initial=0.0), 0.0))


def command_jerk(t: np.ndarray, q: np.ndarray) -> tuple[float | None, float | None]:
    """RMS and maximum norm of the third time derivative of the commanded joint positions [rad/s³]
    (finite differences on the sample times); ``(None, None)`` with fewer than four samples."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if len(t) < 4:
        return None, None
    qd = np.diff(q, axis=0) / np.diff(t)[:, None]
    qdd = np.diff(qd, axis=0) / np.diff(t)[1:, None]
    jerk = np.linalg.norm(np.diff(qdd, axis=0) / np.diff(t)[2:, None], axis=1)
    return float(np.sqrt(np.mean(jerk**2))), float(np.max(jerk))
