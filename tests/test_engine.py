"""The engines on plain functions: errors are outcomes, dead workers are resubmitted and counted, and an
interrupted grid keeps what finished (the Ray engine's own tests are in ``test_engine_ray.py``)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from benchmarks import engine
from benchmarks.engine import LocalEngine, Outcome
from benchmarks.runner import Job, run_grid
from benchmarks.scenarios import ScenarioOptions

QUICK = ScenarioOptions(quick=True)


def square_or_raise(x: int) -> int:
    if x == 3:
        raise ValueError("three is refused")
    return x * x


def die_once(marker: str) -> str:
    """Kill this worker process the first time it is called with ``marker`` (a file path), then succeed."""
    path = Path(marker)
    if not path.exists():
        path.write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return path.name


def always_die(_: str) -> str:
    os.kill(os.getpid(), signal.SIGKILL)
    return "unreachable"


def _by_index(outcomes: list[Outcome]) -> list[Outcome]:
    return sorted(outcomes, key=lambda o: o.index)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_raising_call_is_an_outcome_and_the_others_go_on(workers: int) -> None:
    outcomes = _by_index(list(LocalEngine(workers).imap(square_or_raise, range(6))))
    assert [o.index for o in outcomes] == list(range(6))
    assert [o.value for o in outcomes] == [0, 1, 4, None, 16, 25]
    assert outcomes[3].error == "ValueError: three is refused"
    assert all(not o.error and o.retries == 0 for i, o in enumerate(outcomes) if i != 3)


def test_a_dead_pool_worker_is_resubmitted_and_counted(tmp_path) -> None:
    markers = [str(tmp_path / f"m{i}") for i in range(3)]
    outcomes = _by_index(list(LocalEngine(2, retries=3).imap(die_once, markers)))
    assert [o.value for o in outcomes] == ["m0", "m1", "m2"] and not any(o.error for o in outcomes)
    # every call killed its worker once; a broken pool also resubmits the calls it had not finished
    assert all(1 <= o.retries <= 3 for o in outcomes)


def test_a_worker_that_always_dies_fails_after_its_retries() -> None:
    (outcome,) = LocalEngine(2, retries=1).imap(always_die, ["x"])
    assert outcome.value is None and outcome.retries == 1 and "worker process died" in outcome.error


def test_bad_engine_options() -> None:
    with pytest.raises(ValueError, match="workers"):
        LocalEngine(0)
    with pytest.raises(ValueError, match="retries"):
        LocalEngine(1, retries=-1)
    with pytest.raises(ValueError, match="--address needs --engine ray"):
        engine.make("local", 2, "auto")
    with pytest.raises(ValueError, match="unknown engine"):
        engine.make("dask")


def test_a_failing_job_is_reported_and_the_grid_goes_on() -> None:
    jobs = [Job("retract", "newton", True, QUICK), Job("retract", "jtranspose", True, QUICK)]
    grid = run_grid(jobs, LocalEngine(2))
    failed, ran = grid.results
    assert failed.error.startswith("ValueError: unknown solver 'newton'") and failed.skipped
    assert ran.metrics["ticks"] > 0 and not ran.error
    assert grid.errors == 1 and grid.retries == 0 and not grid.interrupted


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupt_keeps_the_finished_jobs(workers: int) -> None:
    jobs = [Job("retract", solver, True, QUICK) for solver in ("jtranspose", "analytic6", "hqp", "icat")]
    seen = []

    def interrupt(result) -> None:
        seen.append(result)
        raise KeyboardInterrupt

    grid = run_grid(jobs, LocalEngine(workers), interrupt)
    assert grid.interrupted and grid.results == seen and len(seen) == 1
    assert seen[0].metrics["ticks"] > 0
