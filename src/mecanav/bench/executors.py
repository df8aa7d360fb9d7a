"""Where benchmark batches run: in this process, in a local process pool, or on Dask.

Every executor takes a pure function and a list of batch specs and yields the results as the
batches finish, in whatever order; the results are the same wherever a batch ran.

* :class:`InProcess`: one batch after the other in this process (``--workers 1``);
* :class:`ProcessPool`: ``concurrent.futures.ProcessPoolExecutor`` with ``--workers`` spawned
  processes, which ignore SIGINT so that Ctrl-C reaches only the command;
* :class:`DaskExecutor`: a ``dask.distributed`` client, of a ``LocalCluster`` it starts
  (``--scheduler local``) or of the scheduler at an address (``--scheduler tcp://host:8786``).
  The workers need mecanav installed, at the same version.
"""

from __future__ import annotations

import logging
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any, Protocol

from mecanav.bench.config import BenchError
from mecanav.threads import set_kernel_threads

Task = Callable[[Any], Any]


class Executor(Protocol):
    """Runs batches and yields their results as they finish."""

    def results(self, fn: Task, specs: Sequence[Any]) -> Iterator[Any]:
        """``fn(spec)`` for every spec, in order of completion."""
        ...

    def abort(self) -> None:
        """Drop what has not finished (after Ctrl-C)."""
        ...

    def close(self) -> None:
        """Release the workers."""
        ...


class InProcess:
    """Batches one after the other in this process."""

    def results(self, fn: Task, specs: Sequence[Any]) -> Iterator[Any]:
        """``fn(spec)`` for every spec, in order."""
        for spec in specs:
            yield fn(spec)

    def abort(self) -> None:
        """Nothing runs in the background."""

    def close(self) -> None:
        """Nothing to release."""


def _ignore_sigint() -> None:
    """Pool worker initializer: Ctrl-C is the command's to handle, not the workers'; each
    worker's kernels run on one thread (the workers share the cores already)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_kernel_threads(1)


class ProcessPool:
    """A pool of ``workers`` spawned processes (concurrent.futures)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        """The number of processes [-]."""
        self.pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=get_context("spawn"), initializer=_ignore_sigint
        )

    def results(self, fn: Task, specs: Sequence[Any]) -> Iterator[Any]:
        """``fn(spec)`` for every spec, in order of completion."""
        futures = [self.pool.submit(fn, spec) for spec in specs]
        for future in as_completed(futures):
            yield future.result()

    def abort(self) -> None:
        """Cancel the queued batches and stop the workers running the others."""
        processes = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5)

    def close(self) -> None:
        """Wait for the workers to exit."""
        self.pool.shutdown(wait=True, cancel_futures=True)


CONNECT_TIMEOUT_S = 3.0
"""How long to wait for a Dask scheduler to answer before giving up [s]."""


class DaskExecutor:
    """A dask.distributed client: of a new LocalCluster (address "local") or of a scheduler."""

    def __init__(self, address: str, workers: int) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:
            raise BenchError(
                "--scheduler needs dask.distributed: pip install 'mecanav[dask]'"
            ) from exc
        self.cluster = None
        try:
            if address == "local":
                self.cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = Client(self.cluster)
            else:
                self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            self._close_cluster()
            raise BenchError(f"--scheduler {address}: cannot connect ({exc})") from exc
        self.futures: list[Any] = []

    def results(self, fn: Task, specs: Sequence[Any]) -> Iterator[Any]:
        """``fn(spec)`` for every spec on the cluster, in order of completion."""
        from distributed import as_completed as dask_completed

        self.futures = [self.client.submit(fn, spec, pure=False) for spec in specs]
        for future in dask_completed(self.futures):
            yield future.result()
            future.release()

    def abort(self) -> None:
        """Cancel what has not finished."""
        if self.futures:
            self.client.cancel(self.futures)

    def _close_cluster(self) -> None:
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def close(self) -> None:
        """Close the client, and the LocalCluster if this executor started it."""
        self.client.close()
        self._close_cluster()


WORKER_MEMORY_BYTES = 400 * 2**20
"""Memory to allow for one local worker process [B]: one holding mecanav, numpy and numba's
kernels, running a batch, peaked at about 280 MiB (``/usr/bin/time -v``)."""


def available_memory_bytes() -> int | None:
    """The memory this machine has available now [B] (``MemAvailable``), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_local_workers(
    workers: int, available_bytes: int | None, requested: int | None = None
) -> None:
    """Refuse more local worker processes than the available memory holds.

    Args:
        workers: The processes that would start [-].
        available_bytes: The memory available [B], None if unknown (nothing is checked).
        requested: The ``--workers`` value the user gave, if it differs from ``workers``.

    Raises:
        BenchError: naming the count that fits, when ``workers`` processes would not.
    """
    if available_bytes is None or workers <= 1:
        return
    fit = max(1, available_bytes // WORKER_MEMORY_BYTES)
    if workers > fit:
        need = workers * WORKER_MEMORY_BYTES / 2**30
        raise BenchError(
            f"--workers {requested or workers}: {workers} processes need about {need:,.0f} GiB "
            f"of memory, this machine has {available_bytes / 2**30:,.1f} GiB available; "
            f"use at most {fit}"
        )


def make_executor(workers: int, scheduler: str | None, batches: int | None = None) -> Executor:
    """The executor of ``--workers`` and ``--scheduler``.

    A local pool or cluster never starts more processes than there are ``batches`` to run
    (when given): the others would have nothing to do.

    Raises:
        BenchError: for a bad worker count, more local processes than the memory holds, a
            missing Dask install or an unreachable scheduler.
    """
    if workers < 1:
        raise BenchError(f"--workers: must be >= 1 (got {workers})")
    local = scheduler is None or scheduler == "local"
    requested = workers
    if local and batches is not None:
        workers = max(1, min(workers, batches))
    if local:
        check_local_workers(workers, available_memory_bytes(), requested)
    if scheduler is not None:
        return DaskExecutor(scheduler, workers)
    return InProcess() if workers == 1 else ProcessPool(workers)
