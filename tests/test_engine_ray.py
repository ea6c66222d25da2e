"""The Ray engine on a local instance of two CPUs (one per module): the same grid gives the local pool's
results, a killed worker is resubmitted and counted, a failing job is reported, and ``bench track --engine
ray`` writes its report."""

from __future__ import annotations

import json
import sys

import pytest
from test_engine import die_once

from benchmarks.engine import LocalEngine, RayEngine
from benchmarks.runner import Grid, Job, run_grid
from benchmarks.scenarios import ScenarioOptions
from taskctl.cli import main

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'taskctl[ray]')")
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]

OPTIONS = ScenarioOptions(quick=True, reach_count=5, seed=2)
JOBS = [
    Job("random-reach", "hqp", options=OPTIONS),  # five parts
    Job("retract", "hqp", options=OPTIONS),  # physics
    Job("halfcircle", "mink", kinematic=True, options=OPTIONS),
]
TIMING_KEYS = {"tick_median_us", "tick_p99_us", "converge_median_ms", "job_wall_s"}


@pytest.fixture(scope="module")
def pool_grid() -> Grid:
    """The grid on the local pool, run before Ray starts in this process (no fork after Ray's threads)."""
    return run_grid(JOBS, LocalEngine(2))


@pytest.fixture(scope="module")
def local_ray(pool_grid: Grid):
    ray.cloudpickle.register_pickle_by_value(sys.modules[die_once.__module__])  # a test module: by value
    ray.init(
        address="local",
        _node_ip_address="127.0.0.1",
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
    )
    yield
    ray.shutdown()


def test_ray_gives_the_local_pools_results_to_the_last_digit(pool_grid: Grid, local_ray) -> None:
    grid = run_grid(JOBS, RayEngine())
    assert grid.retries == 0 and grid.errors == 0 and not grid.interrupted
    assert len(grid.results) == len(pool_grid.results) == len(JOBS)
    for a, b in zip(pool_grid.results, grid.results, strict=True):
        assert (a.scenario, a.solver) == (b.scenario, b.solver)
        assert {k: v for k, v in a.metrics.items() if k not in TIMING_KEYS} == {
            k: v for k, v in b.metrics.items() if k not in TIMING_KEYS
        }
        assert a.series == b.series and a.series
        assert set(a.metrics) == set(b.metrics)


def test_a_failing_ray_job_is_reported_not_fatal(local_ray) -> None:
    jobs = [Job("retract", "jtranspose", True, OPTIONS), Job("retract", "newton", True, OPTIONS)]
    ran, failed = run_grid(jobs, RayEngine()).results
    assert failed.error.startswith("ValueError: unknown solver 'newton'") and failed.skipped
    assert ran.metrics["ticks"] > 0 and not ran.error


def test_bench_track_on_ray_writes_the_report(local_ray, tmp_path, capsys) -> None:
    out = tmp_path / "bench"
    argv = ["bench", "track", "--engine", "ray", "--scenario", "retract", "--solver", "jtranspose"]
    assert main([*argv, "--kinematic", "--quick", "--out", str(out)]) == 0
    assert "| retract | jtranspose |" in capsys.readouterr().out
    document = json.loads((out / "results.json").read_text())
    assert document["meta"]["engine"] == "ray" and document["meta"]["workers"] == 2
    assert document["meta"]["retries"] == 0 and document["meta"]["failed_jobs"] == 0
    assert [r["solver"] for r in document["results"]] == ["jtranspose"]


def test_a_killed_ray_worker_is_resubmitted_and_counted(local_ray, tmp_path) -> None:  # last: new workers
    markers = [str(tmp_path / "a"), str(tmp_path / "b")]
    outcomes = sorted(RayEngine(retries=2).imap(die_once, markers), key=lambda o: o.index)
    assert [(o.value, o.retries, o.error) for o in outcomes] == [("a", 1, ""), ("b", 1, "")]
    (tmp_path / "a").unlink()
    (given_up,) = RayEngine(retries=0).imap(die_once, markers[:1])
    assert given_up.value is None and given_up.retries == 0 and "WorkerCrashedError" in given_up.error
