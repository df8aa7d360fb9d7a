"""The fused stages against the stages they replace, side by side in one process.

Run: ``python benchmarks/bench_fused.py [--sizes 1,1024] [--rounds 7] [--planner-n 1]``

Two comparisons, each alternating the two ways round after round (CPU time of this thread,
µs per tick, the best and the median of the rounds):

* **actuation**: :class:`mecanav.control.actuation.Actuation` (control law, wheel monitor and
  RK4 in one kernel call) against the backstepping controller, ``WheelMonitor.step`` and
  ``dynamics.advance`` with a finiteness check called one after another, over 50 ticks of
  seeded references from rest, N worlds, every wheel healthy;
* **planner**: ``priority_predictive`` through the packed kernel
  (:func:`mecanav.planning.avoidance.priority_packed.plan_packed`) against ``plan_batch``, on
  the planner inputs recorded from one run of Example 1 (``--planner-n 1``; or N crossings),
  each way from the planner's initial state, so that every tick hands back the state the
  previous tick returned (as the simulator does);
* **health**: the sensor health monitor's step with a track table in one kernel call
  (``health_compiled.step_kernel``) against its two calls (the expected echoes, then the
  update on copies of the state), on the monitor's calls recorded from the same run, µs per
  call (it steps on the ticks a sensor fires or reads invalid).

``--whole N`` times instead whole runs of the full stack (Example 1 for N = 1, else N
crossings; 4 s, every channel recorded), alternating round after round between the fused
actuation with the packed planner and the same tree with both switched off (the controller,
wheel monitor and RK4 called one after another, the planner through ``plan_batch``): CPU µs
per tick. Everything else is the same code in both.

``--stages`` prints instead the other stages of Example 1's tick replayed alone on one run's
recorded calls (obstacle motion, sonar read, health monitor, the tracker's update and its
table; CPU µs per tick, best of the rounds) and the whole run's CPU µs per tick. A stage
replayed alone keeps its code and data in the caches, so it costs less than inside the tick.

Both ways give the same numbers bit for bit (``tests/control/test_actuation.py``,
``tests/planning/test_priority_packed.py``); this times them.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_vs_irsim  # the same worlds
from recorded_calls import recorded_calls


def _summary(values: list[float]) -> str:
    return f"best {min(values):9,.1f}  median {statistics.median(values):9,.1f} µs/tick"


def actuation(n: int, rounds: int) -> dict[str, list[float]]:
    """CPU µs per tick of the fused actuation and of the three stages, ``rounds`` each."""
    from mecanav.control.actuation import fuse
    from mecanav.control.backstepping import BacksteppingGains
    from mecanav.control.reallocation import ReallocationOptions, WheelMonitor
    from mecanav.control.registry import BacksteppingController
    from mecanav.model import dynamics
    from mecanav.model.params import RobotParams
    from mecanav.types import Reference

    params, rng = RobotParams(), np.random.default_rng(0)
    refs = [Reference(*(rng.uniform(-0.2, 0.2, (n, 3)) for _ in range(3))) for _ in range(50)]
    monitor = WheelMonitor(ReallocationOptions(), params, 0.02)
    ctrl = BacksteppingController(BacksteppingGains(), params)
    act = fuse(ctrl, monitor, params, 0.02, 1)
    assert act is not None
    out: dict[str, list[float]] = {"fused": [], "stages": []}
    for _ in range(rounds + 1):  # (the first round loads the kernels and is not kept)
        state, ms = np.zeros((n, 6)), monitor.init(n)
        t0 = time.thread_time_ns()
        for k, ref in enumerate(refs):
            ms, _, state, _ = act.step(ms, state, ref, k * 0.02)
        fused = (time.thread_time_ns() - t0) / len(refs) / 1e3
        state, ms = np.zeros((n, 6)), monitor.init(n)
        t0 = time.thread_time_ns()
        for k, ref in enumerate(refs):
            tau = ctrl.torque(state, ref)
            ms, tau = monitor.step(ms, state, tau, k * 0.02)
            state = dynamics.advance(state, tau, 0.02, 1, params)
            bool(np.isfinite(state).all())
        stages = (time.thread_time_ns() - t0) / len(refs) / 1e3
        out["fused"].append(fused)
        out["stages"].append(stages)
    return {k: v[1:] for k, v in out.items()}


def planner(n: int, rounds: int) -> dict[str, list[float]]:
    """CPU µs per tick of the planner's packed tick and of ``plan_batch``, on recorded inputs."""
    import mecanav.sim.simulator as sim
    from mecanav.planning.avoidance.priority_compiled import CompiledTick
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    method = "priority_predictive"
    scs = [bench_vs_irsim.example1(method)] if n == 1 else bench_vs_irsim.crossings(n, method, 0)
    seconds = 20.0 if n == 1 else 4.0
    cfg = dataclasses.replace(scs[0].simulation, duration_s=seconds, record=False)
    warm_all()
    batch = build_batch(scs)
    with recorded_calls(batch.planner, "plan") as calls:
        sim.run(batch, cfg)
    inputs = [inp for _, inp in calls]
    out: dict[str, list[float]] = {"packed": [], "plan_batch": []}
    try:
        for _ in range(rounds + 1):
            for packed, name in ((True, "packed"), (False, "plan_batch")):
                CompiledTick.packed = packed
                state = batch.planner.init(n)
                t0 = time.thread_time_ns()
                for inp in inputs:
                    state, _ = batch.planner.plan(state, inp)
                out[name].append((time.thread_time_ns() - t0) / len(inputs) / 1e3)
    finally:
        CompiledTick.packed = True
    return {k: v[1:] for k, v in out.items()}


def health(rounds: int) -> dict[str, list[float]]:
    """CPU µs per call of the health monitor's fused step and of its two calls, on the calls
    recorded from one run of Example 1."""
    import mecanav.sim.simulator as sim
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    scs = [bench_vs_irsim.example1("priority_predictive")]
    cfg = dataclasses.replace(scs[0].simulation, duration_s=20.0, record=False)
    warm_all()
    batch = build_batch(scs)
    mon = batch.health
    with recorded_calls(mon, "step") as calls:
        sim.run(batch, cfg)
    calls = [c for c in calls if c[3] is not None]  # (the fused step needs a track table)
    out: dict[str, list[float]] = {"fused": [], "two calls": []}
    for _ in range(rounds + 1):
        t0 = time.thread_time_ns()
        for state, readings, pose, tracks, t in calls:
            mon.step(state, readings, pose, tracks, t)
        t1 = time.thread_time_ns()
        for state, readings, pose, tracks, t in calls:
            mon._kernel_step(state, readings, pose, mon._expected(tracks, pose, t))
        t2 = time.thread_time_ns()
        out["fused"].append((t1 - t0) / len(calls) / 1e3)
        out["two calls"].append((t2 - t1) / len(calls) / 1e3)
    return {k: v[1:] for k, v in out.items()}


def stages(rounds: int) -> tuple[float, dict[str, float]]:
    """(the whole run's CPU µs per tick, best of three; CPU µs per tick of each stage replayed
    alone on one run's recorded calls, best of ``rounds``), Example 1."""
    import mecanav.sim.simulator as sim
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    scs = [bench_vs_irsim.example1("priority_predictive")]
    cfg = dataclasses.replace(scs[0].simulation, duration_s=20.0)
    warm_all()
    sim.run(build_batch(scs), dataclasses.replace(cfg, duration_s=0.2))
    batch = build_batch(scs)
    hooks = {
        "obstacle motion": (sim, "obstacle_states"), "sonar read": (batch.sensor, "read"),
        "health monitor": (batch.health, "step"), "tracker update": (batch.tracker, "update"),
        "tracker table": (batch.tracker, "tracks"),
    }  # fmt: skip
    kept = {name: getattr(obj, attr) for name, (obj, attr) in hooks.items()}
    with contextlib.ExitStack() as stack:
        calls = {name: stack.enter_context(recorded_calls(*h)) for name, h in hooks.items()}
        ticks = len(sim.run(batch, cfg).t)
    out = {}
    for name, fn in kept.items():
        best = []
        for _ in range(rounds):
            t0 = time.thread_time_ns()
            for args in calls.get(name, []):
                fn(*args)
            best.append((time.thread_time_ns() - t0) / ticks / 1e3)
        out[name] = min(best)
    whole = []
    for _ in range(3):
        b = build_batch(scs)
        t0 = time.thread_time_ns()
        n = len(sim.run(b, cfg).t)
        whole.append((time.thread_time_ns() - t0) / n / 1e3)
    return min(whole), out


def whole_runs(n: int, rounds: int) -> dict[str, list[float]]:
    """CPU µs per tick of whole runs of N worlds, the fused stages on and off in turn."""
    import mecanav.sim.simulator as sim
    from mecanav.planning.avoidance.priority_compiled import CompiledTick
    from mecanav.scenario.build import build_batch
    from mecanav.warmup import warm_all

    method = "priority_predictive"
    scs = [bench_vs_irsim.example1(method)] if n == 1 else bench_vs_irsim.crossings(n, method, 0)
    cfg = dataclasses.replace(scs[0].simulation, duration_s=4.0)
    warm_all()
    fuse = sim.fuse
    out: dict[str, list[float]] = {"fused": [], "unfused": []}
    try:
        for r in range(rounds + 1):
            for name in ("fused", "unfused"):
                CompiledTick.packed = name == "fused"
                sim.fuse = fuse if name == "fused" else (lambda *args, **kw: None)
                batch = build_batch(scs)
                t0 = time.thread_time_ns()
                ticks = len(sim.run(batch, cfg).t)
                if r:  # (the first round loads what the run needs and is not kept)
                    out[name].append((time.thread_time_ns() - t0) / ticks / 1e3)
    finally:
        sim.fuse, CompiledTick.packed = fuse, True
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,1024", help="batch sizes N of the actuation")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds of each")
    ap.add_argument("--planner-n", type=int, default=1, help="N of the planner comparison")
    ap.add_argument("--stages", action="store_true", help="replay Example 1's other stages")
    ap.add_argument("--whole", type=int, default=0, help="time whole runs of N worlds instead")
    args = ap.parse_args()
    if args.whole:
        print(f"whole runs, N = {args.whole}, CPU µs per tick:")
        for name, values in whole_runs(args.whole, args.rounds).items():
            print(f"  {name:<11}{_summary(values)}  {[round(v) for v in values]}")
        return
    if args.stages:
        whole, alone = stages(args.rounds)
        print(f"Example 1, the whole run: {whole:,.1f} µs/tick of CPU (best of 3); alone:")
        for name, us in alone.items():
            print(f"  {name:<16}{us:8,.1f} µs/tick")
        return
    for n in (int(x) for x in args.sizes.split(",")):
        print(f"actuation, N = {n}:")
        for name, values in actuation(n, args.rounds).items():
            print(f"  {name:<11}{_summary(values)}")
    world = "Example 1" if args.planner_n == 1 else f"{args.planner_n} crossings"
    print(f"planner (priority_predictive), {world}:")
    for name, values in planner(args.planner_n, args.rounds).items():
        print(f"  {name:<11}{_summary(values)}")
    print("sensor health monitor, Example 1, per call:")
    for name, values in health(args.rounds).items():
        print(f"  {name:<11}{_summary(values).replace('/tick', '/call')}")


if __name__ == "__main__":
    main()
