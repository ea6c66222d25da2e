"""``taskctl bench estimate [--json PATH] [--data DIR]``: estimator accuracy on the BROAD trials.

Orientation: BROAD's metric (Laidig et al., Data 2021): error quaternion ``q_est ⊗ q_opt⁻¹`` in the
earth frame, RMSE in degrees over the ``movement`` samples of its total angle, heading part and inclination
part. BROAD's optical orientation is already synchronised and aligned to the IMU frame and ENU, so no further
alignment is fitted. For 6D filters heading is unobservable: their inclination is the fair figure.

Translation: at each detected rest→motion onset, the position error after 1, 2, 3, 5 s of plain double
integration (v0 = 0) and of the translation filter (fed from the start of the rest before the onset, as the
live pipeline is, clutch engaged at the onset; its default and two variants: a 10 s velocity leak, rest bias
estimation), all on VQF 9D world acceleration, against the optical displacement. Last, the wall time of one
``Pipeline.update``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from rich.console import Console
from rich.table import Table

from estimators.gravity import RestDetector, gravity_magnitude
from estimators.mapping import Pipeline, PipelineConfig
from estimators.orientation import make_orientation_filter
from estimators.readers import BroadTrial, read_broad
from estimators.rotations import quat_conjugate, quat_multiply, quat_to_matrix
from estimators.samples import Recording
from estimators.translation import TranslationFilter

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
HORIZONS = (1.0, 2.0, 3.0, 5.0)  # s
TRANSLATION_METHODS = {  # label -> TranslationFilter options (None: plain double integration)
    "double integration": None,
    "translation filter": {},
    "translation filter, 10 s leak": {"leak_time": 10.0},
    "translation filter, rest bias": {"bias_walk": 1e-3},
}
LOOKBACK = 5.0  # s of the rest before an onset that the translation filter sees (disengaged)
ESTIMATORS = {  # label -> (filter name, options)
    "vqf 9D": ("vqf", {"magnetometer": True}),
    "vqf 6D": ("vqf", {}),
    "mekf 6D": ("mekf", {}),
    "gyro integration": ("gyro", {}),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder with BROAD .hdf5 trials")
    parser.add_argument("--json", type=Path, help="write the results as JSON here")
    parser.add_argument("--stop", type=int, help="use only the first STOP samples of each trial (quick runs)")


def run(args: argparse.Namespace) -> int:
    files = sorted(Path(args.data).glob("*.hdf5"))
    if not files:
        print(f"error: no BROAD .hdf5 trials in {args.data}")
        return 2
    trials = [read_broad(f, stop=args.stop) for f in files]
    results = {
        "orientation": orientation_results(trials),
        "translation": translation_results(trials),
        "pipeline_us_per_sample": pipeline_timing(trials[0].recording),
    }
    mekf, vqf = (results["orientation"][k]["mean"]["inclination"] for k in ("mekf 6D", "vqf 6D"))
    results["mekf_over_vqf6d_inclination"] = mekf / vqf
    print_tables(results, [t.name for t in trials])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


def broad_errors(quat: np.ndarray, opt_quat: np.ndarray, movement: np.ndarray) -> dict[str, float]:
    """BROAD's total/heading/inclination RMSE (deg) over the movement samples (NaN optical rows skipped)."""
    error = quat_multiply(quat, quat_conjugate(opt_quat))
    error /= np.linalg.norm(error, axis=1, keepdims=True)
    w, z = np.abs(error[:, 0]), error[:, 3]
    angles = {
        "total": 2.0 * np.arccos(np.clip(w, 0.0, 1.0)),
        "heading": 2.0 * np.arctan(np.abs(z / w)),
        "inclination": 2.0 * np.arccos(np.clip(np.sqrt(w**2 + z**2), 0.0, 1.0)),
    }
    return {k: float(np.degrees(np.sqrt(np.nanmean(v[movement] ** 2)))) for k, v in angles.items()}


def run_filter(name: str, options: dict, recording: Recording) -> np.ndarray:
    """The (N, 4) orientation of filter ``name`` over a recording, sample by sample with measured dt."""
    orientation_filter = make_orientation_filter(name, recording.sample_period, **options)
    quats = np.empty((len(recording), 4))
    previous = None
    for i, sample in enumerate(recording.samples()):
        dt = 0.0 if previous is None else sample.t - previous
        quats[i] = orientation_filter.update(sample, dt).quat
        previous = sample.t
    return quats


def orientation_results(trials: list[BroadTrial]) -> dict:
    results: dict = {}
    for label, (name, options) in ESTIMATORS.items():
        per_trial = {}
        for trial in trials:
            quats = run_filter(name, options, trial.recording)
            per_trial[trial.name] = broad_errors(quats, trial.opt_quat, trial.movement)
        undisturbed = [v for k, v in per_trial.items() if "undisturbed" in k]
        results[label] = {
            "trials": per_trial,
            "mean_all": _mean(list(per_trial.values())),
            "mean": _mean(undisturbed or list(per_trial.values())),
            "mean_over": "undisturbed" if undisturbed else "all",
        }
    return results


def _mean(rows: list[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]} if rows else {}


@dataclass(frozen=True)
class Onset:
    """A detected rest→motion transition: sample index, gravity from the rest before it [m/s²]."""

    index: int
    gravity: float


MIN_MOTION = 0.25  # s; an onset counts when the motion that follows lasts at least this long


def detect_onsets(recording: Recording) -> tuple[list[Onset], np.ndarray]:
    """Rest→motion onsets found by the pipeline's rest detector (followed by at least ``MIN_MOTION`` of
    motion, so a still device's noise spikes do not count), and the (N,) rest flags."""
    detector = RestDetector()
    rest = np.array([detector.update(s.t, s.gyro, s.accel) for s in recording.samples()])
    starts = np.flatnonzero(rest[:-1] & ~rest[1:]) + 1
    onsets = []
    per_second = int(round(1.0 / recording.sample_period))
    motion = int(round(MIN_MOTION / recording.sample_period))
    for index in starts:
        if rest[index : index + motion].any() or index + motion > rest.size:
            continue
        still = np.flatnonzero(rest[max(0, index - per_second) : index]) + max(0, index - per_second)
        onsets.append(Onset(int(index), gravity_magnitude(recording.accel[still])))
    return onsets, rest


def translation_results(trials: list[BroadTrial]) -> dict:
    errors: dict[str, dict[float, list[float]]] = {name: {} for name in TRANSLATION_METHODS}
    for trial in trials:
        recording = trial.recording
        quats = run_filter("vqf", {"magnetometer": True}, recording)
        specific_force = np.einsum("nij,nj->ni", quat_to_matrix(quats), recording.accel)
        onsets, rest = detect_onsets(recording)
        for onset in onsets:
            world = specific_force - np.array([0.0, 0.0, onset.gravity])
            for method, options in TRANSLATION_METHODS.items():
                if options is None:
                    path = _double_integration(recording.t, world, onset.index)
                else:
                    path = _filtered(recording.t, world, rest, onset.index, options)
                for horizon, error in _horizon_errors(recording.t, path, trial.opt_pos, onset.index).items():
                    errors[method].setdefault(horizon, []).append(error)
    summary: dict = {"onsets": 0, "methods": {}}
    for method, by_horizon in errors.items():
        summary["methods"][method] = {
            f"{h:g}s": {
                "median_cm": float(100 * np.median(v)),
                "p90_cm": float(100 * np.percentile(v, 90)),
                "n": len(v),
            }
            for h, v in sorted(by_horizon.items())
        }
        summary["onsets"] = max(summary["onsets"], max((len(v) for v in by_horizon.values()), default=0))
    return summary


def _window(t: np.ndarray, start: int) -> slice:
    return slice(start, int(np.searchsorted(t, t[start] + max(HORIZONS))) + 1)


def _double_integration(t: np.ndarray, world: np.ndarray, start: int) -> np.ndarray:
    """Positions (relative to the onset) of trapezoidal double integration from v0 = 0."""
    part = _window(t, start)
    tt, a = t[part], world[part]
    dt = np.diff(tt)[:, None]
    velocity = np.vstack([np.zeros(3), np.cumsum(0.5 * (a[1:] + a[:-1]) * dt, axis=0)])
    return np.vstack([np.zeros(3), np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) * dt, axis=0)])


def _filtered(t: np.ndarray, world: np.ndarray, rest: np.ndarray, start: int, options: dict) -> np.ndarray:
    """Positions (relative to the onset) of the translation filter: disengaged over the ``LOOKBACK`` before
    the onset (it sees the rest there, as the live pipeline does), engaged at the onset."""
    stop = min(_window(t, start).stop, t.size)
    first = max(int(np.searchsorted(t, t[start] - LOOKBACK)), 1)
    kf = TranslationFilter(**options)
    for i in range(first, start):
        kf.update(t[i] - t[i - 1], world[i], bool(rest[i]))
    kf.clutch(True)
    origin = kf.update(t[start] - t[start - 1], world[start], bool(rest[start])).position
    positions = np.zeros((stop - start, 3))
    for k, i in enumerate(range(start + 1, stop), start=1):
        positions[k] = kf.update(t[i] - t[i - 1], world[i], bool(rest[i])).position - origin
    return positions


def _horizon_errors(t: np.ndarray, path: np.ndarray, opt_pos: np.ndarray, start: int) -> dict[float, float]:
    out = {}
    for horizon in HORIZONS:
        k = int(np.searchsorted(t, t[start] + horizon))
        if k - start >= path.shape[0] or k >= t.size:
            continue
        truth = opt_pos[k] - opt_pos[start]
        if np.isfinite(truth).all():
            out[horizon] = float(np.linalg.norm(path[k - start] - truth))
    return out


def pipeline_timing(recording: Recording, samples: int = 5000) -> dict[str, float]:
    """Wall time of ``Pipeline.update`` [µs per sample] (calibrated, clutch engaged) for each estimator."""
    timings = {}
    stream = list(recording.window(0, samples).samples())
    for estimator in ("vqf", "mekf"):
        pipeline = Pipeline(PipelineConfig(estimator, recording.sample_period))
        pipeline.update(stream[0])
        pipeline.calibrate(pin.SE3.Identity())
        pipeline.clutch(True)
        start = time.perf_counter()
        for sample in stream[1:]:
            pipeline.update(sample)
        timings[estimator] = 1e6 * (time.perf_counter() - start) / (len(stream) - 1)
    return timings


def print_tables(results: dict, trial_names: list[str]) -> None:
    console = Console(width=132)
    table = Table(title="Orientation RMSE during movement (deg) (BROAD metric)")
    table.add_column("estimator")
    for name in trial_names:
        table.add_column(f"{name[:2]} incl", justify="right")
    group = next(iter(results["orientation"].values()))["mean_over"]
    for column in ("total", "heading", "inclination"):
        table.add_column(f"{group} {column}", justify="right")
    for label, entry in results["orientation"].items():
        cells = [f"{entry['trials'][n]['inclination']:.2f}" for n in trial_names]
        cells += [f"{entry['mean'][c]:.2f}" for c in ("total", "heading", "inclination")]
        table.add_row(label, *cells)
    console.print(table)
    console.print("trials: " + ", ".join(trial_names) + f" (last columns: mean over the {group} trials)")
    ratio = results["mekf_over_vqf6d_inclination"]
    console.print(f"mekf 6D / vqf 6D inclination ({group}): {ratio:.2f}")
    translation = results["translation"]
    table = Table(
        title=f"Position error after a detected rest→motion onset, cm ({translation['onsets']} onsets)"
    )
    table.add_column("method")
    for horizon in HORIZONS:
        table.add_column(f"{horizon:g} s median / p90", justify="right")
    for method, by_horizon in translation["methods"].items():
        cells = []
        for horizon in HORIZONS:
            entry = by_horizon.get(f"{horizon:g}s")
            cells.append("—" if entry is None else f"{entry['median_cm']:.1f} / {entry['p90_cm']:.1f}")
        table.add_row(method, *cells)
    console.print(table)
    timing = ", ".join(f"{k} {v:.0f} µs" for k, v in results["pipeline_us_per_sample"].items())
    console.print(f"Pipeline.update per sample (calibration → filter → translation → mapping): {timing}")
