"""The benchmark: every avoidance method on the same seeded episodes of scenario families.

``mecanav bench`` resolves a command (:mod:`~mecanav.bench.config`), plans the batches its store
lacks and runs them here, in a process pool or on Dask (:mod:`~mecanav.bench.run`,
:mod:`~mecanav.bench.executors`); each batch (:mod:`~mecanav.bench.episodes`) becomes rows of
per-episode metrics committed to SQLite (:mod:`~mecanav.bench.store`), from which the report
and its figures are drawn (:mod:`~mecanav.bench.report`, :mod:`~mecanav.bench.figures`).
"""

from mecanav.bench.config import BenchConfig, BenchError, resolve
from mecanav.bench.episodes import BatchResult, BatchSpec, run_batch
from mecanav.bench.run import BenchInterruptedError, BenchOutcome, run_bench
from mecanav.bench.store import Store

__all__ = [
    "BatchResult",
    "BatchSpec",
    "BenchConfig",
    "BenchError",
    "BenchInterruptedError",
    "BenchOutcome",
    "Store",
    "resolve",
    "run_batch",
    "run_bench",
]
