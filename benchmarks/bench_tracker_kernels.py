"""The Kalman tracker's two update kernels alone at N worlds, replayed on recorded inputs.

Run: ``python benchmarks/bench_tracker_kernels.py --record FILE [--n 1024] [--seconds 4]
[--every 2]``, then ``python benchmarks/bench_tracker_kernels.py --replay FILE [--repeats 5]
[--threads 2]``.

``--record``: one run of N seeded crossings (the batch of ``bench_tick.py``,
``priority_predictive``, the full stack) keeps the arguments of every ``--every``-th call of
the Kalman update (``kalman_update``) and of the size fit (``extent_update``) — copies taken
before the call, since the fit writes its ring buffer and log in place — with the SHA-256 of
each call's results, in a pickle. ``--replay`` calls each kernel of this source tree again on
exactly those arguments (the ring buffer copied afresh before each call, outside the timing),
``--repeats`` passes, prints the best pass's wall and process CPU µs per call and per tick of
the run, and checks that every result has the recorded bytes: a file recorded with one tree
and replayed with another compares the two trees' kernels, bit for bit and in speed. With
``--threads T`` the threaded kernels (T spans) are replayed and checked too. In a tree whose
tracker has the size fit write into kept arrays (``extent_update_into``), those calls are
recorded as ``extent_update``'s (their inputs, and the digest of the same results), and the
replay times ``extent_update_into`` too, writing into two sets of arrays in turn, as the
tracker's store does once its sets are free.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import hashlib
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_vs_irsim  # the same worlds

METHOD = "priority_predictive"
KERNELS = ("kalman_update", "extent_update")
INTO = "extent_update_into"
"""The size fit's kernel writing into arrays handed to it, where the tree has it."""


def digest(out: Any) -> str:
    """SHA-256 of a kernel's results (nested tuples of arrays and numbers), dtypes included."""
    h = hashlib.sha256()

    def walk(x: Any) -> None:
        if isinstance(x, tuple):
            for y in x:
                walk(y)
        else:
            a = np.ascontiguousarray(x)
            h.update(str(a.dtype).encode() + str(a.shape).encode())
            h.update(a.tobytes())

    walk(out)
    return h.hexdigest()


def record(n: int, seconds: float, every: int) -> dict[str, Any]:
    """The kernels' arguments and result digests at every ``every``-th call of one run."""
    import mecanav.perception.kalman.compiled as kc
    import mecanav.sim.simulator as sim
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    scs = bench_vs_irsim.crossings(n, METHOD, 0)
    cfg = dataclasses.replace(scs[0].simulation, duration_s=seconds, record=False)
    warm_all()
    kept: dict[str, Any] = {"n": n, "ticks": 0, "calls": {}, "counts": {}}

    def recording(name: str, into: bool = False) -> Any:
        kernel, calls = saved[name], kept["calls"].setdefault(KERNELS[into], [])
        kept["counts"][KERNELS[into]] = 0

        def call(*args: Any) -> Any:
            keep = kept["counts"][KERNELS[into]] % every == 0
            inputs = args[:-2] if into else args  # (into: the output arrays last)
            args_copy = _copy(inputs) if keep else None
            out = kernel(*args)
            if into:
                out = (args[-2], (args[-4], *args[-1]))  # extent_update's results
            if keep:
                calls.append((args_copy, _flags(inputs), digest(out)))
            kept["counts"][KERNELS[into]] += 1
            return out

        return call

    # a tree whose tracker writes the fits into kept arrays (extent_update_into) records
    # those calls as extent_update's
    names = ("kalman_update", INTO if hasattr(kc, INTO) else "extent_update")
    saved = {name: getattr(kc, name) for name in names}
    for name in names:
        setattr(kc, name, recording(name, name == INTO))
    try:
        out = sim.run(build_batch(scs), cfg)
    finally:
        for name, kernel in saved.items():
            setattr(kc, name, kernel)
    kept["ticks"] = out.meta["sim_steps"] // cfg.substeps
    return kept


def replay(kept: dict[str, Any], repeats: int, threads: int) -> None:
    """Print the best pass of each kernel on the recorded calls and check their results."""
    import mecanav.perception.kalman.compiled.extent as ke
    import mecanav.perception.kalman.compiled.update as ku

    kernels = {"kalman_update": [(ku.kalman_update, ())], "extent_update": [(ke.extent_update, ())]}
    if hasattr(ke, INTO):  # into kept arrays, two sets in turn (as the tracker's store)
        kernels["extent_update"].append((_into(ke.extent_update_into, ke.fit_outputs), ()))
    if threads > 1:
        kernels["kalman_update"].append((ku.kalman_update_threads, (threads,)))
        kernels["extent_update"].append((ke.extent_update_threads, (threads,)))
        if hasattr(ke, INTO):
            into = _into(ke.extent_update_threads_into, ke.fit_outputs, threads)
            kernels["extent_update"].append((into, ()))
    ticks = kept["ticks"]
    for name, variants in kernels.items():
        calls = kept["calls"][name]
        n_calls = kept["counts"][name]
        for kernel, extra in variants:
            best_wall, best_cpu, ok = np.inf, np.inf, True
            for _ in range(repeats):
                wall = cpu = 0.0
                for args, _, want in calls:
                    args = _fresh(name, args)
                    t0, c0 = time.perf_counter(), time.process_time()
                    out = kernel(*args, *extra)
                    wall += time.perf_counter() - t0
                    cpu += time.process_time() - c0
                    ok = ok and digest(out) == want
                best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
            per_call = 1e6 / len(calls)
            label = getattr(kernel, "label", name) + ("" if not extra else f" ({extra[0]} spans)")
            print(
                f"{label:28s} {len(calls):3d} calls of {n_calls} in {ticks} ticks: "
                f"{best_cpu * per_call:9,.0f} µs CPU, {best_wall * per_call:9,.0f} µs wall a call; "
                f"{best_cpu * per_call * n_calls / ticks:7,.0f} µs CPU a tick; "
                f"results {'equal' if ok else 'DIFFERENT'}"
            )


def _into(kernel: Any, outputs: Any, threads: int = 1) -> Any:
    """``kernel`` (an ``_into`` kernel) called as ``extent_update`` is, writing into two sets
    of output arrays in turn (made on the first calls, outside no timing: as a tracker's
    first updates do), returning ``extent_update``'s results."""
    sets: list = []

    def call(*args: Any) -> Any:
        if len(sets) < 2:
            sets.append(outputs(args[9].shape[0], args[9].shape[1], args[2].shape[2]))
        fits, m_out = sets[0]
        sets.reverse()
        extra = (threads,) if threads > 1 else ()
        kernel(*args, fits, m_out, *extra)
        return fits, (args[-2], *m_out)

    call.label = "extent_update_into" + (f" ({threads} spans)" if threads > 1 else "")
    return call


def _copy(x: Any) -> Any:
    """A deep copy of a call's arguments, each array as writeable as the original (numba
    compiles read-only arrays as a type of their own)."""
    if isinstance(x, tuple):
        return tuple(_copy(y) for y in x)
    if isinstance(x, np.ndarray):
        a = x.copy()
        a.flags.writeable = x.flags.writeable
        return a
    return copy.deepcopy(x)


def _flags(x: Any) -> Any:
    """The arguments' arrays' writeable flags, nested as they are (None: not an array)."""
    if isinstance(x, tuple):
        return tuple(_flags(y) for y in x)
    return bool(x.flags.writeable) if isinstance(x, np.ndarray) else None


def _set_flags(x: Any, flags: Any) -> None:
    """The flags of :func:`_flags` put back on unpickled arguments."""
    if isinstance(x, tuple):
        for y, f in zip(x, flags, strict=True):
            _set_flags(y, f)
    elif isinstance(x, np.ndarray) and not flags:
        x.flags.writeable = False


def _fresh(name: str, args: tuple) -> tuple:
    """The call's arguments with the arrays the kernel writes in place copied afresh."""
    if name != "extent_update":
        return args
    return (*args[:-2], _copy(args[-2]), _copy(args[-1]))


def main() -> None:
    """Record or replay (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", type=Path)
    ap.add_argument("--replay", type=Path)
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--every", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    if args.record:
        kept = record(args.n, args.seconds, args.every)
        with args.record.open("wb") as f:
            pickle.dump(kept, f, protocol=pickle.HIGHEST_PROTOCOL)
        print(f"recorded {kept['counts']} calls in {kept['ticks']} ticks to {args.record}")
    if args.replay:
        with args.replay.open("rb") as f:
            kept = pickle.load(f)
        for calls in kept["calls"].values():
            for call_args, flags, _ in calls:
                _set_flags(call_args, flags)
        replay(kept, args.repeats, args.threads)


if __name__ == "__main__":
    main()
