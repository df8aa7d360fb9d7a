"""Compiled sonar and Kalman kernels against the numpy reference, side by side.

1. One world, Example 1 (six sonars + kalman + ``priority_predictive``), the first
   ``--duration`` seconds: steps/s of the whole simulation, and the time per tick spent in
   sensing + tracking (``Sensor.read``, ``Tracker.update`` and ``Tracker.tracks``, timed by
   wrappers around the batch's sensor and tracker). Each figure is the median of
   ``--processes`` fresh processes per path, the paths interleaved (compiled, numpy,
   compiled, ...), each process warmed by a first short run that is not timed.
2. Sonar + kalman at N = 1024 (``bench_perception``'s cost scene: 8 moving discs per world,
   200 ticks, the fastest of 3 repeats per tick): world-ticks/s of the update alone and with
   ``tracks()`` every tick, on both paths, in fresh processes.
3. First-call compile time of the kernels: ``warm()`` of the sonar and the tracker in a fresh
   process with an empty numba cache folder, then again in a fresh process reading that cache.

Run: ``python benchmarks/bench_sensing_kernels.py [--processes 5] [--duration 10]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


class _Timed:
    """A sensor or tracker whose calls add their wall time to a shared counter."""

    def __init__(self, inner: object, clock: list[float], names: tuple[str, ...]) -> None:
        self._inner, self._clock, self._names = inner, clock, names

    def __getattr__(self, name: str) -> object:
        value = getattr(self._inner, name)
        if name not in self._names:
            return value

        def timed(*args: object, **kwargs: object) -> object:
            t0 = time.perf_counter()
            try:
                return value(*args, **kwargs)
            finally:
                self._clock[0] += time.perf_counter() - t0

        return timed


def run_example(compiled: bool, duration_s: float) -> tuple[float, float, int]:
    """(steps/s, sensing + tracking seconds per tick, ticks) of Example 1 on one path."""
    from mecanav.reproduce import packaged_scenario, with_method
    from mecanav.scenario.build import build_batch
    from mecanav.scenario.config import load_scenario
    from mecanav.sim.simulator import run

    s = with_method(load_scenario(packaged_scenario("paper_example1.toml")), "priority_predictive")
    s = dataclasses.replace(s, simulation=dataclasses.replace(s.simulation, duration_s=duration_s))
    batch = build_batch([s])
    sensor, tracker = batch.sensor.with_kernels(compiled), batch.tracker.with_kernels(compiled)
    warm = dataclasses.replace(s.simulation, duration_s=1.0)
    run(dataclasses.replace(batch, sensor=sensor, tracker=tracker), warm)
    clock = [0.0]
    timed = dataclasses.replace(
        batch,
        sensor=_Timed(sensor, clock, ("read",)),
        tracker=_Timed(tracker, clock, ("update", "tracks")),
    )
    t0 = time.perf_counter()
    rec = run(timed, s.simulation)
    wall = time.perf_counter() - t0
    ticks = rec.n_ticks if hasattr(rec, "n_ticks") else rec.channels["state"].shape[0]
    return rec.meta["sim_steps"] / wall, clock[0] / ticks, ticks


def run_cost(compiled: bool, n: int) -> tuple[float, float]:
    """(world-ticks/s of sonar + update, with tracks() too) of bench_perception's scene."""
    import numpy as np

    import bench_perception as bp
    from mecanav.perception import PerceptionConfig, make_tracker
    from mecanav.perception.base import TrackerInput
    from mecanav.sensing.sonar import SonarArray, SonarConfig

    sonar = SonarArray(SonarConfig(), compiled)
    field = bp.cost_field(n, 8, np.random.default_rng(7))
    tracker = make_tracker(PerceptionConfig(), sonar).with_kernels(compiled)
    seeds, path = np.arange(n, dtype=np.uint64), np.tile([1.0, 0.0], (n, 1))
    ticks = []
    for k in range(200):
        t = k * bp.DT_S
        ticks.append(
            (k, t, np.tile([bp.ROBOT_SPEED_M_S * t, 0.0, 0.0], (n, 1)), bp.snapshot(field, t))
        )
    best, best_tracks = np.full(200, np.inf), np.full(200, np.inf)
    for _ in range(3):
        state = tracker.init(n)
        for k, t, pose, world in ticks:
            t0 = time.perf_counter()
            readings = bp.read_sonar(sonar, pose, world, t, seeds, k)
            state = tracker.update(state, TrackerInput(t, readings, world, pose, pose, path))
            t1 = time.perf_counter()
            tracker.tracks(state)
            best[k] = min(best[k], t1 - t0)
            best_tracks[k] = min(best_tracks[k], time.perf_counter() - t1)
    steady, read = best[50:], best_tracks[50:]
    return n / float(np.mean(steady)), n / float(np.mean(steady) + np.mean(read))


_CHILDREN = {"example": run_example, "cost": run_cost}


def _fresh(fn, *args):
    """``fn(*args)`` in a fresh interpreter running this script (``--child``), its result read
    back as JSON."""
    name = next(k for k, v in _CHILDREN.items() if v is fn)
    cmd = [sys.executable, __file__, "--child", name, json.dumps(args)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.splitlines()[-1])


_WARM = (
    "import time; t0 = time.perf_counter();"
    "from mecanav.sensing import compiled as s; from mecanav.perception.kalman import compiled as k;"
    "t1 = time.perf_counter(); a = s.warm(); b = k.warm();"
    "print(f'{t1 - t0:.3f} {a:.3f} {b:.3f}')"
)


def compile_times() -> list[tuple[str, list[float]]]:
    """(label, [import s, sonar warm s, tracker warm s, process CPU s]) with an empty cache,
    then with the cache it wrote."""
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = os.environ | {"NUMBA_CACHE_DIR": cache}
        for label in ("empty cache (compile)", "cache written (load)"):
            cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            res = subprocess.run(
                [sys.executable, "-c", _WARM], env=env, capture_output=True, text=True, check=True
            )
            cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
            out.append((label, [*(float(v) for v in res.stdout.split()), cpu]))
    return out


def main() -> None:
    """Print the three tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds of Example 1")
    ap.add_argument("--skip-compile", action="store_true")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_CHILDREN[args.child[0]](*json.loads(args.child[1]))))
        return
    paths = {"compiled": True, "numpy": False}
    runs: dict[str, list[tuple[float, float, int]]] = {p: [] for p in paths}
    for i in range(args.processes):
        for p, flag in paths.items():
            print(f"  example 1, {p}, process {i + 1}", file=sys.stderr)
            runs[p].append(_fresh(run_example, flag, args.duration))
    print(f"Example 1, N = 1, six sonars + kalman + priority_predictive, first {args.duration:g} s")
    print(f"(medians of {args.processes} fresh processes per path, interleaved)")
    print(f"{'path':>9} | {'steps/s':>9} | {'sensing+tracking per tick [us]':>31}")
    med = {}
    for p, r in runs.items():
        med[p] = (statistics.median(x[0] for x in r), statistics.median(x[1] for x in r))
        print(f"{p:>9} | {med[p][0]:>9,.0f} | {med[p][1] * 1e6:>31,.1f}")
    c, nmp = med["compiled"], med["numpy"]
    print(
        f"  speed-up: whole run {c[0] / nmp[0]:.2f}x, sensing+tracking per tick {nmp[1] / c[1]:.1f}x"
    )
    print(
        "\nSonar + kalman, bench_perception's cost scene (K = 8), world-ticks/s (median of fresh processes)"
    )
    print(f"{'N':>6} | {'path':>9} | {'update':>12} | {'+tracks()':>12}")
    for n in (1, 1024):
        for p, flag in paths.items():
            print(f"  cost N={n} {p}", file=sys.stderr)
            rs = [_fresh(run_cost, flag, n) for _ in range(3)]
            u, w = statistics.median(r[0] for r in rs), statistics.median(r[1] for r in rs)
            print(f"{n:>6} | {p:>9} | {u:>12,.0f} | {w:>12,.0f}")
    if not args.skip_compile:
        print(
            "\nKernels' first call [s wall]: import, sonar warm(), tracker warm(); process CPU [s]"
        )
        for label, (imp, sonar, tracker, cpu) in compile_times():
            print(f"  {label:>22}: {imp:.2f}, {sonar:.2f}, {tracker:.2f}; {cpu:.1f}")


if __name__ == "__main__":
    main()
