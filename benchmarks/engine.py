"""Where the parts of a benchmark grid run: in this process, in a local process pool, or as Ray tasks.

An engine maps a pure function over items and yields one ``Outcome`` per item as it finishes, in any order.
A call that raises is an outcome carrying the error (the run goes on). A call whose worker process died
(killed, out of memory, its node lost) is submitted again up to ``retries`` times, and its outcome counts the
resubmissions; both engines resubmit from the driver, so that the count is exact (Ray's own ``max_retries``
retries a task without telling the caller how often). Closing the iterator early, as ``KeyboardInterrupt``
does, cancels every call that has not finished and stops the workers running them.

``LocalEngine`` runs in this process (``workers`` 1) or in a ``ProcessPoolExecutor``: when one of its worker
processes dies the pool breaks as a whole, so every unfinished call is resubmitted to a new pool and counted
as retried. ``RayEngine`` runs each call as one Ray task (one CPU each) on the cluster at ``address``
(``"auto"``: the one ``ray start`` runs on this machine), or on a local instance of ``num_cpus`` CPUs that it
starts and stops; an already initialised Ray is used as it is. Ray is imported only by ``RayEngine``.
"""

from __future__ import annotations

import logging
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

DEFAULT_RETRIES = 2
ENGINES = ("local", "ray")


@dataclass(frozen=True)
class Outcome(Generic[R]):
    """What one call produced.

    Attributes:
        index: the item's position in the submitted sequence.
        value: the function's return value (None when it failed).
        error: ``"<ExceptionType>: <message>"`` when the call raised or its worker died too often, else "".
        retries: how often the call was resubmitted after its worker died.
    """

    index: int
    value: R | None = None
    error: str = ""
    retries: int = 0


class Engine(Protocol):
    """Maps a pure, picklable function over items (see the module docstring)."""

    name: str
    workers: int

    def imap(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome[R]]:
        """One outcome per item, as each finishes."""
        ...


def describe(exc: BaseException) -> str:
    """``"<ExceptionType>: <message>"`` of an exception."""
    return f"{type(exc).__name__}: {exc}"


def _ignore_interrupts() -> None:
    """Pool worker initialiser: Ctrl-C reaches the whole process group, and only the driver handles it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalEngine:
    """This process (``workers`` 1) or a pool of ``workers`` processes on this machine."""

    name = "local"

    def __init__(self, workers: int = 1, retries: int = DEFAULT_RETRIES) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        if retries < 0:
            raise ValueError(f"retries must be at least 0, got {retries}")
        self.workers = workers
        self.retries = retries

    def imap(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome[R]]:
        """One outcome per item, as each finishes (see the class and module docstrings)."""
        if self.workers == 1:
            yield from self._inline(fn, items)
        else:
            yield from self._pooled(fn, items)

    @staticmethod
    def _inline(fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome[R]]:
        for index, item in enumerate(items):
            try:
                value = fn(item)
            except Exception as exc:
                yield Outcome(index, error=describe(exc))
            else:
                yield Outcome(index, value)

    def _pooled(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome[R]]:
        retries = dict.fromkeys(range(len(items)), 0)
        while retries:
            broken = yield from self._one_pool(fn, items, retries)
            for index in broken:
                if retries[index] == self.retries:
                    del retries[index]
                    yield Outcome(
                        index, error="BrokenProcessPool: a worker process died", retries=self.retries
                    )
                else:
                    retries[index] += 1

    def _one_pool(
        self, fn: Callable[[T], R], items: Sequence[T], retries: dict[int, int]
    ) -> Iterator[Outcome[R]]:
        """Run the calls of ``retries`` (index → resubmissions so far) in a new pool, removing each that
        finishes; returns the indices whose calls the pool lost when it broke."""
        pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_ignore_interrupts)
        futures: dict[Future[R], int] = {pool.submit(fn, items[index]): index for index in retries}
        broken: list[int] = []
        try:
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    index = futures.pop(future)
                    try:
                        value = future.result()
                    except BrokenProcessPool:
                        broken.append(index)
                        continue
                    except Exception as exc:
                        outcome = Outcome(index, error=describe(exc), retries=retries.pop(index))
                    else:
                        outcome = Outcome(index, value, retries=retries.pop(index))
                    yield outcome
        finally:
            if futures:  # interrupted, or the consumer stopped early: stop the workers too
                for process in list(pool._processes.values()):  # the executor has no public kill
                    process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
        return broken


class RayEngine:
    """Each call one Ray task of one CPU, on the cluster at ``address`` or on a local instance.

    Args:
        address: a Ray cluster's address (``"auto"``: the one started on this machine); None: a local
            instance of ``num_cpus`` CPUs (default all of this machine's).
        num_cpus: CPUs of the local instance (ignored with an address).
        retries: resubmissions of a call whose worker died.
    """

    name = "ray"

    def __init__(
        self, address: str | None = None, num_cpus: int | None = None, retries: int = DEFAULT_RETRIES
    ) -> None:
        if retries < 0:
            raise ValueError(f"retries must be at least 0, got {retries}")
        if num_cpus is not None and num_cpus < 1:
            raise ValueError(f"num_cpus must be at least 1, got {num_cpus}")
        self.address = address
        self.num_cpus = num_cpus
        self.retries = retries
        self.workers = 0  # known once connected

    def imap(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome[R]]:
        """One outcome per item, as each finishes (see the class and module docstrings)."""
        ray = _import_ray()
        started = not ray.is_initialized()
        if started:
            _init(ray, self.address, self.num_cpus)
        self.workers = int(ray.cluster_resources().get("CPU", 0))
        try:
            yield from self._tasks(ray, fn, items)
        finally:
            if started:
                ray.shutdown()

    def _tasks(self, ray: Any, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome[R]]:
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        item_refs = [ray.put(item) for item in items]
        pending = {remote.remote(ref): (index, 0) for index, ref in enumerate(item_refs)}
        died = (
            ray.exceptions.WorkerCrashedError,
            ray.exceptions.NodeDiedError,
            ray.exceptions.OutOfMemoryError,
            ray.exceptions.LocalRayletDiedError,
            ray.exceptions.ObjectLostError,
        )
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                index, retries = pending.pop(ready[0])
                try:
                    value = ray.get(ready[0])
                except died as exc:
                    if retries < self.retries:
                        pending[remote.remote(item_refs[index])] = (index, retries + 1)
                        continue
                    yield Outcome(index, error=describe(exc).splitlines()[0], retries=retries)
                except ray.exceptions.RayTaskError as exc:
                    cause = exc.cause if exc.cause is not None else exc
                    yield Outcome(index, error=describe(cause), retries=retries)
                else:
                    yield Outcome(index, value, retries=retries)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise RuntimeError("the ray engine needs Ray: pip install 'taskctl[ray]'") from None
    return ray


def _init(ray: Any, address: str | None, num_cpus: int | None) -> None:
    """Connect to the cluster at ``address``, or start a local instance of ``num_cpus`` CPUs (whose workers
    inherit this process's environment, ``PYTHONPATH`` included; a cluster's nodes must have the project
    installed)."""
    if address is not None:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    else:
        ray.init(
            address="local",  # (a new instance, even where a cluster runs on this machine)
            _node_ip_address="127.0.0.1",  # (its processes talk over loopback only)
            num_cpus=num_cpus or os.cpu_count(),
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )


def make(
    engine: str, workers: int | None = None, address: str | None = None, retries: int = DEFAULT_RETRIES
) -> Engine:
    """The engine called ``engine`` (one of ``ENGINES``): ``local`` with ``workers`` processes (default 1),
    or ``ray`` at ``address`` (without one, a local instance of ``workers`` CPUs, default all)."""
    if engine == "local":
        if address is not None:
            raise ValueError("--address needs --engine ray")
        return LocalEngine(workers or 1, retries)
    if engine == "ray":
        return RayEngine(address, workers, retries)
    raise ValueError(f"unknown engine {engine!r}; engines: {', '.join(ENGINES)}")
