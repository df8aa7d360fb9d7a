"""How many local worker processes a benchmark starts: no more than its batches, nor than
the memory holds."""

from __future__ import annotations

import pytest

from mecanav.bench.config import BenchError
from mecanav.bench.executors import (
    WORKER_MEMORY_BYTES,
    InProcess,
    ProcessPool,
    available_memory_bytes,
    check_local_workers,
    make_executor,
)


def test_a_pool_never_outnumbers_its_batches() -> None:
    assert isinstance(make_executor(10_000, None, batches=1), InProcess)
    pool = make_executor(10_000, None, batches=2)
    try:
        assert isinstance(pool, ProcessPool)
        assert pool.workers == 2
    finally:
        pool.close()


def test_more_workers_than_the_memory_holds_are_refused_with_the_count_that_fits() -> None:
    available = 10 * WORKER_MEMORY_BYTES + 1
    check_local_workers(10, available)  # fits
    with pytest.raises(BenchError) as info:
        check_local_workers(11, available)
    message = str(info.value)
    assert message.startswith("--workers 11: ") and message.endswith("use at most 10")
    assert "\n" not in message
    check_local_workers(10_000, None)  # memory unknown: nothing to check against


def test_the_machine_reports_its_available_memory() -> None:
    available = available_memory_bytes()
    assert available is None or available > 0
