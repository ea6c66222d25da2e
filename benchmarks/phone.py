"""``taskctl bench phone [--seconds S] [--solver NAME] [--json PATH]``: the live phone path end to end on
loopback. Headless Chromium opens the real page over TLS, its motion sensors are emulated through CDP (a
phone turning back and forth about its screen normal, hold pressed), and the rows go through the real server
to the session, the standard stack and the MuJoCo Baxter (kinematic) at 100 Hz.

Reported: the latency from each sample's timestamp on the page (mapped onto the server clock by the
round-trip clock sync, error ≤ half the fastest round trip) to the joint command that first used it being
sent to the simulator (median, p99, max); rows made on the page vs received, consumed and dropped (with
reasons: every loss is counted); the server thread's CPU time per row received.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

GOAL_P99_MS = 20.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=10.0, help="streaming time [s]")
    parser.add_argument("--solver", default="hqp", help="solver of the session")
    parser.add_argument("--json", type=Path, help="write the results as JSON here")


def _thread_cpu(thread: threading.Thread) -> float:
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))  # type: ignore[arg-type]


def measure(seconds: float, solver: str = "hqp") -> dict:
    """Run the loopback session for ``seconds`` of streaming; returns the measured numbers."""
    from taskctl.teleop.phone.browser import EmulatedPhone, PhoneRig, browser_missing

    missing = browser_missing()
    if missing is not None:
        raise RuntimeError(missing)
    with tempfile.TemporaryDirectory(prefix="taskctl-bench-phone-") as folder:
        rig = PhoneRig(Path(folder), solver=solver)
        phone = EmulatedPhone()
        try:
            gravity = np.array([0.0, 0.0, 9.80665])
            phone.set_motion(gravity, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
            phone.open(rig.url)
            phone.click("start")
            while rig.session.state.value != "running" or rig.teleop.link.received < 30:
                time.sleep(0.05)
            server = rig.teleop.server._thread  # noqa: SLF001 - the bench reads its CPU clock
            phone.hold(True)
            rig.probe.latencies.clear()
            received0, cpu0, t0 = rig.teleop.link.received, _thread_cpu(server), time.monotonic()
            while (now := time.monotonic()) < t0 + seconds:
                rate = 0.5 * math.sin(2 * math.pi * 0.25 * (now - t0))  # ±0.5 rad/s, 4 s period
                phone.set_motion(gravity, np.array([0.0, 0.0, rate]), np.array([1.0, 0.0, 0.0, 0.0]))
                time.sleep(0.05)
            cpu, received = _thread_cpu(server) - cpu0, rig.teleop.link.received - received0
            phone.hold(False)
            page = phone.script(  # stop making rows; the pending ones are never sent
                "const s = taskctlPhone.state; s.kind = 'off'; const n = s.rows.length; s.rows = [];"
                "return [s.sent, s.unsent, n];"
            )
            time.sleep(0.3)  # the rows in flight arrive
            latencies, from_arrival = (np.array(rig.probe.latencies).reshape(-1, 2) * 1e3).T
            ticks, misses = rig.loop.stats.ticks, rig.loop.stats.budget_misses
            link = rig.teleop.link
        finally:
            phone.close()
            counts = rig.close()
    sent, unsent, pending = (int(v) for v in page)  # type: ignore[union-attr]
    return {
        "seconds": seconds,
        "solver": solver,
        "latency_ms": {
            "median": float(np.median(latencies)),
            "p99": float(np.percentile(latencies, 99)),
            "max": float(latencies.max()),
            "samples": int(latencies.size),
            "arrival_to_command_median": float(np.median(from_arrival)),
            "arrival_to_command_p99": float(np.percentile(from_arrival, 99)),
        },
        "loop": {"ticks": ticks, "budget_misses": misses},
        "load_average_1min": os.getloadavg()[0],
        "rows": {
            "made_on_page": sent + unsent + pending,
            "sent": sent,
            "unsent": unsent + pending,
            "received": link.received,
            "dropped": dict(link.drops),
        },
        "server_cpu_us_per_row": cpu / max(received, 1) * 1e6,
        "rows_per_second": received / seconds,
        "server_counts": counts,
    }


def format_results(r: dict) -> str:
    lat, rows = r["latency_ms"], r["rows"]
    lost = rows["made_on_page"] - rows["received"] - sum(rows["dropped"].values()) - rows["unsent"]
    return "\n".join(
        [
            f"phone bench: {r['seconds']:g} s streaming, solver {r['solver']}, TLS on loopback, "
            "headless Chromium",
            f"latency page timestamp -> joint command sent to the simulator: median {lat['median']:.1f} ms, "
            f"p99 {lat['p99']:.1f} ms, max {lat['max']:.1f} ms over {lat['samples']} samples "
            f"(goal p99 < {GOAL_P99_MS:g} ms: {'met' if lat['p99'] < GOAL_P99_MS else 'missed'})",
            f"  of which server arrival -> command: median {lat['arrival_to_command_median']:.1f} ms, "
            f"p99 {lat['arrival_to_command_p99']:.1f} ms; control loop {r['loop']['ticks']} ticks, "
            f"{r['loop']['budget_misses']} over the 10 ms budget; machine load {r['load_average_1min']:.1f}",
            f"rows: {rows['made_on_page']} made on the page, {rows['sent']} sent, {rows['unsent']} not sent, "
            f"{rows['received']} received, dropped {rows['dropped'] or 'none'}; uncounted loss {lost}",
            f"server thread: {r['server_cpu_us_per_row']:.0f} µs CPU per row received "
            f"({r['rows_per_second']:.0f} rows/s)",
        ]
    )


def run(args: argparse.Namespace) -> int:
    try:
        results = measure(args.seconds, args.solver)
    except RuntimeError as exc:
        print(f"taskctl bench phone: error: {exc}")
        return 2
    print(format_results(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return 0
