"""Run a list of jobs on a local process pool or a Dask cluster, in job order (design.md §7.3).

``backend.run(fn, jobs)`` calls ``fn(job)`` for every job and returns one :class:`JobResult`
per job, **in job order** (never arrival order), so a batch's output depends only on the jobs:
the same bit for bit on the pool with 1 or N workers and on Dask. A job that raises, or whose
worker dies, is run once more; if that fails too it is recorded as failed (``error`` set,
``value`` None) and the batch goes on.

Backends: :class:`PoolBackend` (``concurrent.futures.ProcessPoolExecutor``, spawn context;
``--workers N``, default the machine's cores) and :class:`DaskBackend` (``--dask
tcp://HOST:8786`` a running scheduler, or ``--dask local`` a LocalCluster of ``--workers``
single-threaded worker processes). Both are context managers and keep their workers across
``run`` calls (a tuner runs one batch per generation).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = ["JobResult", "Backend", "PoolBackend", "DaskBackend", "make_backend", "MAX_ATTEMPTS",
           "default_workers", "DASK_CONFIG"]

#: Attempts per job: the first run and one retry.
MAX_ATTEMPTS = 2

#: Dask settings for the LocalCluster this module starts (scheduler and workers).
#:
#: ``allowed-failures`` 0: a task whose worker dies fails at once (KilledWorker) instead of
#: being re-run by the scheduler up to three times unseen, so that a job is run exactly as often
#: as its :class:`JobResult` ``attempts`` say, as on the pool: a job on a worker that dies is
#: counted one attempt (even one that had finished and not yet reported).
#:
#: The rest is speed. A flight is one long CPU-bound task, and on a machine whose every core
#: runs one, each cycle a worker's housekeeping takes is a cycle a flight loses. The statistical
#: profiler (a stack sample every 10 ms) only feeds the dashboard, which is off here; the
#: event-loop tick (20 ms) only detects a blocked loop; the memory and system monitors need not
#: poll ten times a second for flights of a few MB. Measured with ``python bench/tune.py``
#: (docs/tuning.md): Dask's per-flight wall time above the pool's with the defaults (11-25 %),
#: within the run-to-run noise with these. For a scheduler and ``dask worker`` processes on
#: other machines the same keys are set in the environment (docs/using.md).
DASK_CONFIG = {
    "distributed.scheduler.allowed-failures": 0,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "200ms",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


@dataclass(frozen=True)
class JobResult:
    """What ``fn(job)`` returned (``value``), or why it failed twice (``error``, "Type: message")."""

    index: int
    value: Any
    error: str | None
    attempts: int

    @property
    def ok(self) -> bool:
        return self.error is None


class Backend(Protocol):
    """Runs ``fn`` over ``jobs``; results in job order; ``on_done`` called as each job settles."""

    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any],
            on_done: Callable[[JobResult], None] | None = None) -> list[JobResult]: ...


def default_workers() -> int:
    """The machine's cores (the pool's default size)."""
    return max(1, os.cpu_count() or 1)


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


class _Tracker:
    """The retry bookkeeping both backends share."""

    def __init__(self, n: int, on_done):
        self.results: list[JobResult | None] = [None] * n
        self.attempts = [0] * n
        self.on_done = on_done

    def success(self, i: int, value) -> None:
        self.attempts[i] += 1
        self._settle(JobResult(i, value, None, self.attempts[i]))

    def failure(self, i: int, exc: BaseException) -> bool:
        """Record a failed attempt; True if the job should run again."""
        self.attempts[i] += 1
        if self.attempts[i] < MAX_ATTEMPTS:
            return True
        self._settle(JobResult(i, None, _describe(exc), self.attempts[i]))
        return False

    def _settle(self, r: JobResult) -> None:
        self.results[r.index] = r
        if self.on_done is not None:
            self.on_done(r)

    def done(self) -> list[JobResult]:
        assert all(r is not None for r in self.results)
        return list(self.results)  # type: ignore[arg-type]


class PoolBackend:
    """A local process pool of ``workers`` processes (spawned: no forked threads or state)."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or default_workers())
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        self._pool: ProcessPoolExecutor | None = None

    @property
    def name(self) -> str:
        return f"pool_{self.workers}"

    def _ensure(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def _discard(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def run(self, fn, jobs, on_done=None) -> list[JobResult]:
        track = _Tracker(len(jobs), on_done)
        pending = list(range(len(jobs)))
        while pending:
            pool = self._ensure()
            futures = {pool.submit(fn, jobs[i]): i for i in pending}
            pending, broken = [], False
            try:
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        value = fut.result()
                    except Exception as exc:  # noqa: BLE001 - any failure of the job is recorded
                        broken |= isinstance(exc, BrokenProcessPool)
                        if track.failure(i, exc):
                            pending.append(i)
                    else:
                        track.success(i, value)
            except BaseException:
                self._discard()
                raise
            if broken:  # a worker died: every job it took down was counted one attempt
                self._discard()
            pending.sort()
        return track.done()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DaskBackend:
    """Dask distributed: ``address`` "local" starts a LocalCluster of ``workers`` processes
    (one thread each), else ``tcp://HOST:PORT`` connects to a running scheduler."""

    def __init__(self, address: str = "local", workers: int | None = None,
                 config: dict | None = None):
        """``config``: the Dask settings of a LocalCluster (default :data:`DASK_CONFIG`;
        ``{}`` for Dask's own defaults, as ``bench/tune.py --dask-defaults`` compares)."""
        from distributed import Client, LocalCluster  # optional at import time of this module

        self.address = address
        self.workers = int(workers or default_workers())
        self._cluster = None
        if address == "local":
            import dask

            with dask.config.set(DASK_CONFIG if config is None else config):  # into every worker
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=logging.CRITICAL)
            self.client = Client(self._cluster)
        else:
            self.client = Client(address)

    @property
    def name(self) -> str:
        return f"dask_{self.workers}" if self._cluster is not None else f"dask({self.address})"

    def run(self, fn, jobs, on_done=None) -> list[JobResult]:
        from distributed import as_completed as dask_as_completed

        track = _Tracker(len(jobs), on_done)
        batch = uuid.uuid4().hex[:12]

        def submit(i: int):
            key = f"navig8-{batch}-{i}-{track.attempts[i]}"
            return self.client.submit(fn, jobs[i], key=key, pure=False, retries=0)

        # In rounds, as the pool: the retries of a round are submitted once it has settled, so a
        # retry never runs beside the first attempt of a job that kills its worker.
        pending = list(range(len(jobs)))
        while pending:
            futures = {submit(i): i for i in pending}
            pending = []
            try:
                for fut in dask_as_completed(list(futures)):
                    i = futures[fut]
                    try:
                        value = fut.result()
                    except Exception as exc:  # noqa: BLE001 - a raising job or a killed worker
                        if track.failure(i, exc):
                            pending.append(i)
                    else:
                        track.success(i, value)
                    fut.release()
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
            pending.sort()
        return track.done()

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def make_backend(workers: int | None = None, dask: str | None = None):
    """The backend of the command line: ``--dask ADDRESS|local`` or the pool of ``--workers``."""
    if dask:
        return DaskBackend(dask, workers)
    return PoolBackend(workers)
