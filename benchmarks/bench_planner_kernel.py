"""The priority planner's kernel alone: µs per tick of ``plan_batch`` on recorded inputs.

Run: ``python benchmarks/bench_planner_kernel.py [--n 1024] [--seconds 4] [--every 5]
[--repeats 5] [--threads 2]``

One run of N seeded crossings (the batch of ``bench_tick.py`` and ``bench_vs_irsim.py``,
``priority_predictive``, the full stack) records the kernel's arguments at every ``--every``-th
tick; the kernel is then called again on exactly those arguments, ``--repeats`` passes, and
the best pass is printed as wall and process CPU µs per tick. On a shared machine the CPU
time of the serial kernel is the steadier figure (another process's load stretches the wall
time, much less the CPU time). With ``--threads T`` (T > 1) the threaded kernel
(``plan_batch_threads``, T spans) is timed on the same arguments too, and its results are
checked to equal the serial ones bit for bit; its CPU time is that of all its threads.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_vs_irsim  # the same worlds

METHOD = "priority_predictive"


def record_inputs(n: int, seconds: float, every: int) -> tuple[list[tuple], list[tuple]]:
    """The kernel's arguments and results at every ``every``-th tick of one run of N
    crossings."""
    import mecanav.planning.avoidance.priority_kernels as k
    import mecanav.sim.simulator as sim
    from mecanav.planning.avoidance.priority_compiled import CompiledTick
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    scs = bench_vs_irsim.crossings(n, METHOD, 0)
    cfg = dataclasses.replace(scs[0].simulation, duration_s=seconds, record=False)
    warm_all()
    calls: list[tuple[Any, ...]] = []
    results: list[tuple[Any, ...]] = []
    kernel, count = k.plan_batch, [0]

    def recording(*args: Any) -> Any:
        out = kernel(*args)
        if count[0] % every == 0:
            calls.append(args)  # the arrays are each tick's own (no later tick writes them)
            results.append(out)
        count[0] += 1
        return out

    k.plan_batch = recording
    CompiledTick.packed = False  # every tick through plan_batch, as the replay calls it
    try:
        sim.run(build_batch(scs), cfg)
    finally:
        k.plan_batch = kernel
        CompiledTick.packed = True
    return calls, results


def same_bits(a: list[tuple], b: list[tuple]) -> bool:
    """Whether two lists of the kernel's results are equal bit for bit."""
    return all(
        x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8))
        for ra, rb in zip(a, b, strict=True)
        for x, y in zip(_flat(ra), _flat(rb), strict=True)
    )


def _flat(result: tuple) -> list[np.ndarray]:
    return [*result[0], *result[1:]]


def best_pass(fn: Any, calls: list[tuple[Any, ...]], repeats: int) -> tuple[float, float, list]:
    """(wall s, CPU s) of the fastest of ``repeats`` passes over the calls (by CPU time),
    and the last pass's results."""
    fn(*calls[0])
    best = (np.inf, np.inf)
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = [fn(*args) for args in calls]
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best = min(best, (wall, cpu), key=lambda x: x[1])
    return best[0], best[1], out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1024, help="worlds N")
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated time of the run")
    ap.add_argument("--every", type=int, default=5, help="record every k-th tick")
    ap.add_argument("--repeats", type=int, default=5, help="timed passes (the best is shown)")
    ap.add_argument("--threads", type=int, default=1, help="also time the threaded kernel")
    args = ap.parse_args()
    import mecanav.planning.avoidance.priority_kernels as k

    calls, results = record_inputs(args.n, args.seconds, args.every)
    wall, cpu, serial = best_pass(k.plan_batch, calls, args.repeats)
    print(
        f"N = {args.n}, {len(calls)} recorded ticks, best of {args.repeats}: serial kernel "
        f"{wall / len(calls) * 1e6:,.0f} µs per tick wall, {cpu / len(calls) * 1e6:,.0f} µs CPU "
        f"(replay {'equals' if same_bits(serial, results) else 'DIFFERS FROM'} the run)"
    )
    if args.threads == 1:
        return
    from mecanav.threads import set_kernel_threads, spans

    set_kernel_threads(args.threads)
    n_spans = spans(args.n)  # (and numba's threads sleep between calls, as in a run)
    if n_spans > 1:

        def threaded(*a: Any) -> Any:
            return k.plan_batch_threads(*a, n_spans)

        wall, cpu, spread = best_pass(threaded, calls, args.repeats)
        same = same_bits(serial, spread)
        print(
            f"  {n_spans} spans on numba's threads: {wall / len(calls) * 1e6:,.0f} µs per "
            f"tick wall, {cpu / len(calls) * 1e6:,.0f} µs CPU of all threads; "
            f"results {'equal' if same else 'DIFFERENT'} bit for bit"
        )


if __name__ == "__main__":
    main()
