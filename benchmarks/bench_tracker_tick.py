"""The Kalman tracker's tick on Example 1: the packed tick against the kernels stage by stage.

Run: ``python benchmarks/bench_tracker_tick.py [--rounds 7] [--load]``

Records the tracker's inputs of one run of Example 1 (``priority_predictive``, 20 s), then
replays them through the tracker — ``update`` and ``tracks`` each tick, every state the
previous one's successor — once with the packed tick
(:mod:`mecanav.perception.kalman.packed`) and once stage by stage (``packed_max_worlds = 0``),
alternating, ``--rounds`` times; prints CPU µs per tick (best / median, and every round) and
checks that both give the same tables, bit for bit.

``--load`` instead times, in fresh processes (numba's set-up done first,
:func:`mecanav.warmup.first_dispatch`), what the first replay of the run costs beyond the
second — the loading of the tracker's cached kernels it calls — for each way, alternating,
``--rounds`` processes each.
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_vs_irsim  # the same worlds
from recorded_calls import recorded_calls


def record_inputs(seconds: float = 20.0) -> tuple[Any, list[Any]]:
    """(tracker, its inputs tick by tick) of one run of Example 1."""
    import mecanav.sim.simulator as sim
    from mecanav.scenario.build import build_batch

    scs = [bench_vs_irsim.example1("priority_predictive")]
    cfg = dataclasses.replace(scs[0].simulation, duration_s=seconds)
    batch = build_batch(scs)
    with recorded_calls(batch.tracker, "update") as calls:
        sim.run(batch, cfg)
    return batch.tracker, [inp for _, inp in calls]


def replay(tracker: Any, inputs: list[Any]) -> tuple[float, list[Any]]:
    """(CPU µs per tick, the tables) of the tracker over the inputs from a fresh state."""
    tables = []
    state = tracker.init(inputs[0].n_worlds)
    t0 = time.thread_time_ns()
    for inp in inputs:
        state = tracker.update(state, inp)
        tables.append(tracker.tracks(state))
    return (time.thread_time_ns() - t0) / len(inputs) / 1e3, tables


def _same(a: list[Any], b: list[Any]) -> bool:
    """Whether two lists of tables have the same bytes in every column."""
    for ta, tb in zip(a, b, strict=True):
        for f in dataclasses.fields(ta):
            x, y = getattr(ta, f.name), getattr(tb, f.name)
            if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
                return False
    return True


def _ways(tracker: Any) -> dict[str, Any]:
    """The tracker with the packed tick and stage by stage."""
    staged = tracker.with_kernels(True)
    staged.packed_max_worlds = 0
    return {"packed": tracker.with_kernels(True), "stages": staged}


def speed(rounds: int) -> None:
    """Print the replays' CPU µs per tick, alternating the two ways."""
    from mecanav.warmup import warm_all

    warm_all()
    tracker, inputs = record_inputs()
    ways = _ways(tracker)
    times: dict[str, list[float]] = {k: [] for k in ways}
    tables: dict[str, list[Any]] = {}
    for _ in range(rounds):
        for name, tr in ways.items():
            us, tables[name] = replay(tr, inputs)
            times[name].append(us)
    print(f"Example 1, {len(inputs)} ticks, CPU µs per tick (update + table), best / median:")
    for name, ts in times.items():
        rounds_s = ", ".join(f"{t:.1f}" for t in ts)
        print(f"  {name:7s} {min(ts):7.1f} / {statistics.median(ts):7.1f}   ({rounds_s})")
    print("same tables, bit for bit:", _same(tables["packed"], tables["stages"]))


def load_child(way: str, path: str) -> None:
    """(In a fresh process) print the first replay's CPU seconds beyond the second's, of the
    tracker and inputs pickled to ``path``."""
    from mecanav.warmup import first_dispatch

    first_dispatch()
    with open(path, "rb") as f:
        tracker, inputs = pickle.load(f)  # (the tracker's kernels are not loaded yet)
    tr = _ways(tracker)[way]
    c0 = time.process_time()
    replay(tr, inputs)
    first = time.process_time() - c0
    c0 = time.process_time()
    replay(tr, inputs)
    print(first - (time.process_time() - c0))


def load(rounds: int) -> None:
    """Print the kernels' load time of each way, fresh processes alternating."""
    out: dict[str, list[float]] = {"packed": [], "stages": []}
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "run.pkl")
        with open(path, "wb") as f:
            pickle.dump(record_inputs(), f)
        for _ in range(rounds):
            for way in out:
                cmd = [sys.executable, __file__, "--load-child", way, path]
                res = subprocess.run(cmd, capture_output=True, text=True, check=True)
                out[way].append(float(res.stdout.split()[-1]))
    print("the tracker's kernels loaded by the first ticks, CPU s, best / median:")
    for way, ts in out.items():
        rounds_s = ", ".join(f"{t:.3f}" for t in ts)
        print(f"  {way:7s} {min(ts):.3f} / {statistics.median(ts):.3f}   ({rounds_s})")


def main() -> None:
    """Parse the arguments and run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--load", action="store_true")
    ap.add_argument("--load-child", nargs=2, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.load_child:
        load_child(*args.load_child)
    elif args.load:
        load(args.rounds)
    else:
        speed(args.rounds)


if __name__ == "__main__":
    main()
