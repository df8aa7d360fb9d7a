"""How many threads a compiled kernel may spread one batch's worlds over.

The priority planner's kernel, the Kalman tracker's update and size fit, the fused actuation
(control law, wheel monitor, RK4), the sonar and the sensor health monitor can cut a large
batch into contiguous spans of worlds and run them on numba's threads (``plan_batch_threads``,
``kalman_update_threads``, ``extent_update_threads``, ``act_kernel_threads``,
``sonar_rows_threads``, ``step_kernel_threads``); the results are the serial loop's bit for
bit.
The default is one thread: nothing runs in parallel unless asked, so that processes run side by
side (``mecanav bench --workers W``, vectorised environments) never oversubscribe the cores.
``MECANAV_THREADS=2`` in the environment, or :func:`set_kernel_threads`, allows two. A worker
process of ``mecanav bench`` always uses one.

Before a batch first goes to the threads, ``OMP_WAIT_POLICY`` is set to ``PASSIVE`` unless the
environment sets it: numba's OpenMP threads then sleep between ticks instead of spinning, so
they leave the cores to the tick's serial stages and to other processes (spinning, they took
about half again the kernel's CPU time on a loaded machine).
"""

from __future__ import annotations

import os

THREADS_ENV = "MECANAV_THREADS"
"""Environment variable with the number of threads (a whole number >= 1; default 1)."""
MIN_WORLDS = 64
"""Smallest batch that is spread over threads (a smaller one is not worth the hand-over)."""
SHORT_MIN_WORLDS = 4096
"""Smallest batch that the short stages (the fused actuation, the sonar, the health monitor:
a few hundred µs a tick serially at N = 1024) spread over threads: on a shared 2-core
machine the hand-over of each parallel region (waking the second thread, its cold caches, and
on a busy machine waiting for a core) cost them more than the half of their work it took
(docs/performance.md, "A thousand worlds: the loop's kernels on both cores")."""

_override: int | None = None


def set_kernel_threads(n: int | None) -> None:
    """Use ``n`` threads from now on in this process (None: back to the environment's)."""
    global _override
    if n is not None and (not isinstance(n, int) or n < 1):
        raise ValueError(f"threads: must be a whole number >= 1 (got {n!r})")
    _override = n


def kernel_threads() -> int:
    """The number of threads a batch may use (1 when the environment's value is not valid)."""
    if _override is not None:
        return _override
    try:
        n = int(os.environ.get(THREADS_ENV, "1"))
    except ValueError:
        return 1
    return max(n, 1)


def spans(n_worlds: int, min_worlds: int = MIN_WORLDS) -> int:
    """The number of spans a batch of ``n_worlds`` is cut into (1: the serial loop; also for
    a batch of fewer than ``min_worlds`` worlds)."""
    if n_worlds < min_worlds:  # (before the environment is read: small batches are serial)
        return 1
    threads = kernel_threads()
    if threads == 1:
        return 1
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # read when numba starts its threads
    return threads
