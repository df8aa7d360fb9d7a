"""Where one control tick's time goes: µs per tick of each stage, the full stack, N worlds.

Run: ``python benchmarks/bench_tick.py [--sizes 1,1024] [--seconds 4] [--threads 1] [--kernels]``

For each N: Example 1 (N = 1) or N seeded crossings (the batch of ``bench_vs_irsim.py``),
six sonars + the Kalman tracker + ``priority_predictive``, the compiled kernels loaded before
timing (``warm_all``) and a short run made first. One run of ``--seconds`` of simulated time
is then timed with each stage's entry point wrapped by a timer: obstacle motion, the sonar
read, the sensor health monitor, the tracker's update and its table, the planner, the
controller, the dynamics, the fused actuation (controller, wheel monitor and RK4 in one kernel
call, which takes the place of the controller and the dynamics where the run fuses them,
:mod:`mecanav.control.actuation`) and the recording (each tick's channels copied into the
record); ``simulator loop`` is the rest of the run: the loop's own Python (snapshots, inputs,
broadcasting the path reference, the arrival check) and the record's derived channels after
the run. The timers add about a microsecond per stage and tick. ``--threads 2`` lets the
planner's kernel, the Kalman tracker's update and size fit, the fused actuation, the sonar and
the health monitor spread a batch of at least
``mecanav.threads.MIN_WORLDS`` worlds over two threads (:mod:`mecanav.threads`; the default, 1,
is the serial loop).

``--kernels`` times the same run another way: every call of a compiled kernel from Python (each
numba dispatcher a module of the package holds, wrapped by a timer; a kernel calling another
inside compiled code is not counted twice), µs per tick by kernel and in all. That sum — the
kernels' arithmetic plus the dispatch of their arguments and results — is what a tick would
still cost if all the Python between the kernels were gone.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_vs_irsim  # the same worlds

METHOD = "priority_predictive"


def _timer(acc: collections.Counter, name: str, f: Callable[..., Any]) -> Callable[..., Any]:
    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter_ns()
        out = f(*args, **kwargs)
        acc[name] += time.perf_counter_ns() - t0
        return out

    return timed


def warmed_batch(n: int, seconds: float) -> tuple[object, object]:
    """(batch, simulation config) of N worlds for ``seconds``, the kernels warmed and a short
    run made first (Example 1 for N = 1, else N crossings)."""
    import mecanav.sim.simulator as sim
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    scs = [bench_vs_irsim.example1(METHOD)] if n == 1 else bench_vs_irsim.crossings(n, METHOD, 0)
    cfg = dataclasses.replace(scs[0].simulation, duration_s=seconds)
    warm_all()
    sim.run(build_batch(scs), dataclasses.replace(cfg, duration_s=0.2))
    return build_batch(scs), cfg


def profile(n: int, seconds: float) -> tuple[int, float, float, collections.Counter]:
    """(ticks, wall seconds, process CPU seconds, ns per stage) of one timed run of N worlds."""
    import mecanav.sim.simulator as sim

    batch, cfg = warmed_batch(n, seconds)
    acc: collections.Counter = collections.Counter()
    for obj, name, label in (
        (batch.sensor, "read", "sonar read"),
        (batch.tracker, "update", "tracker update"),
        (batch.tracker, "tracks", "tracker table"),
        (batch.planner, "plan", "planner"),
        (batch.health, "step", "health monitor"),
    ):
        if obj is not None:
            setattr(obj, name, _timer(acc, label, getattr(obj, name)))
    saved = (sim.obstacle_states, sim.dynamics.advance, sim.Recorder.add_all, sim.with_kernels)

    def with_kernels(controller: Any, compiled: bool) -> Any:
        out = saved[3](controller, compiled)
        object.__setattr__(out, "torque", _timer(acc, "controller", out.torque))
        return out

    sim.obstacle_states = _timer(acc, "obstacles", saved[0])
    sim.dynamics.advance = _timer(acc, "dynamics", saved[1])
    sim.Recorder.add_all = _timer(acc, "recording", saved[2])  # type: ignore[method-assign]
    sim.with_kernels = with_kernels
    from mecanav.control.actuation import Actuation

    fused = Actuation.step, Actuation.tick
    Actuation.step = _timer(acc, "actuation", fused[0])  # type: ignore[method-assign]
    Actuation.tick = _timer(acc, "actuation", fused[1])  # type: ignore[method-assign]
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        rec = sim.run(batch, cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        sim.obstacle_states, sim.dynamics.advance, sim.Recorder.add_all, sim.with_kernels = saved
        Actuation.step, Actuation.tick = fused  # type: ignore[method-assign]
    return rec.meta["sim_steps"] // cfg.substeps, wall, cpu, acc


def wrap_kernels(acc: collections.Counter) -> list[tuple[Any, str, Any]]:
    """Wrap every numba dispatcher held by a loaded module of the package with a timer (one
    timer per dispatcher, labelled by its module and name); returns what to put back."""
    from numba.core.registry import CPUDispatcher

    timers: dict[int, Callable[..., Any]] = {}
    saved = []
    for mod_name, mod in list(sys.modules.items()):
        if not mod_name.startswith("mecanav"):
            continue
        for attr, value in list(vars(mod).items()):
            if isinstance(value, CPUDispatcher):
                label = f"{value.py_func.__module__.removeprefix('mecanav.')}.{value.__name__}"
                timed = timers.setdefault(id(value), _timer(acc, label, value))
                saved.append((mod, attr, value))
                setattr(mod, attr, timed)
    return saved


def profile_kernels(n: int, seconds: float) -> tuple[int, float, collections.Counter]:
    """(ticks, wall seconds, ns per kernel) of one run of N worlds with the kernels timed."""
    import mecanav.sim.simulator as sim

    batch, cfg = warmed_batch(n, seconds)
    acc: collections.Counter = collections.Counter()
    saved = wrap_kernels(acc)
    try:
        t0 = time.perf_counter()
        rec = sim.run(batch, cfg)
        wall = time.perf_counter() - t0
    finally:
        for mod, attr, value in saved:
            setattr(mod, attr, value)
    return rec.meta["sim_steps"] // cfg.substeps, wall, acc


def print_kernels(n: int, seconds: float) -> None:
    """The ``--kernels`` table of N worlds."""
    ticks, wall, acc = profile_kernels(n, seconds)
    inside = sum(acc.values())
    print(
        f"\nN = {n}: {ticks} ticks, {wall / ticks * 1e6:,.0f} µs per tick, of which "
        f"{inside / 1e3 / ticks:,.1f} µs inside compiled kernels "
        f"({100 * inside / (wall * 1e9):.0f} %; the rest is Python between them)"
    )
    for name, ns in acc.most_common():
        print(f"  {name:<48}{ns / 1e3 / ticks:>10,.1f} µs/tick")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,1024", help="batch sizes N, comma-separated")
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated time per run")
    ap.add_argument("--threads", type=int, default=1, help="threads of the threaded kernels")
    ap.add_argument("--kernels", action="store_true", help="time the compiled kernels instead")
    args = ap.parse_args()
    from mecanav.threads import set_kernel_threads

    set_kernel_threads(args.threads)
    for n in (int(x) for x in args.sizes.split(",")):
        if args.kernels:
            print_kernels(n, args.seconds)
            continue
        ticks, wall, cpu, acc = profile(n, args.seconds)
        world = "Example 1" if n == 1 else "crossings"
        print(
            f"\nN = {n} ({world}, {METHOD}, {args.threads} thread(s)): {ticks} ticks, "
            f"{wall / ticks * 1e6:,.0f} µs per tick, {n * ticks / wall:,.0f} world-steps/s "
            f"(CPU time of all threads: {cpu / ticks * 1e6:,.0f} µs per tick)"
        )
        acc["simulator loop"] = max(0, round(wall * 1e9) - sum(acc.values()))
        for name, ns in acc.most_common():
            print(
                f"  {name:<16}{ns / 1e3 / ticks:>12,.1f} µs/tick{100 * ns / (wall * 1e9):>7.1f} %"
            )


if __name__ == "__main__":
    main()
