"""One forward sensor dead or stuck from t = 0, on crossings no faster than the robot.

For each condition (no fault; sensor 1 dead; sensor 1 stuck on a phantom range; sensor 2 stuck
on its first echo) and each avoidance method, the same crossings (the ``crossing`` family's
episodes whose obstacle is no faster than the robot) run in one batch with six sonars and the
kalman tracker, with the sensor health monitor on (and, with ``--no-health``, off). Prints
contacts, success (goal reached without contact), the 1st percentile and median of the minimum
edge-to-edge clearance, and the median time the monitor took to mark the faulty sensor failed.

Run: ``python benchmarks/bench_sensor_fault.py [--runs 500] [--seed 0]
[--methods priority_predictive] [--no-health] [--episodes] [--set avoidance.key=value ...]``;
``--set`` changes a scenario value of every episode (e.g. ``avoidance.failed_speed_limit=false``);
``--episodes`` lists which of the crossings ended in contact.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from mecanav.metrics.run_metrics import summarize
from mecanav.perception.health import HealthOptions
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import apply_overrides, parse_overrides, with_methods
from mecanav.sim.faults import FaultSpec
from mecanav.sim.simulator import run

CONDITIONS = {
    "no fault": None,
    "sensor 1 dead": FaultSpec("sensor_dead", sensor=1),
    "sensor 1 stuck at 1.0 m": FaultSpec("sensor_stuck", sensor=1, value=1.0),
    "sensor 2 stuck (first echo)": FaultSpec("sensor_stuck", sensor=2),
}


def crossings(seed: int, runs: int) -> list:
    """The first ``runs`` crossing episodes of ``seed`` whose obstacle is no faster than the robot."""
    family, out, index = make_family("crossing"), [], 0
    while len(out) < runs:
        ep = family.episode(seed, index)
        index += 1
        if not ep.params["faster_than_robot"]:
            out.append(ep.scenario)
    return out


def measure(
    scenarios: list,
    fault: FaultSpec | None,
    method: str,
    health: bool,
    overrides: dict | None = None,
) -> dict:
    """One batch: the condition's fault on every episode, the method with kalman tracking
    (and the ``--set`` overrides, applied after the method is chosen)."""
    worlds = [
        dataclasses.replace(
            apply_overrides(with_methods(s, method, "kalman"), overrides or {}),
            faults=() if fault is None else (fault,),
            health=HealthOptions(enabled=health),
        )
        for s in scenarios
    ]
    t0 = time.perf_counter()
    rec = run(build_batch(worlds), worlds[0].simulation)
    wall = time.perf_counter() - t0
    rows = [summarize(rec.world(i)) for i in range(len(worlds))]
    clearance = np.array([r["min_clearance_m"] for r in rows])
    hits = [i for i, r in enumerate(rows) if r["collided"]]
    contacts = len(hits)
    success = np.mean([bool(r["reached_goal"]) and not r["collided"] for r in rows])
    detect = float("nan")
    ok = rec.channels.get("sensor_ok")
    if fault is not None and ok is not None:
        failed = ~ok[:, :, fault.sensor - 1]
        found = failed.any(axis=0)
        if found.any():
            detect = float(np.median(rec.t[np.argmax(failed[:, found], axis=0)]))
    return {
        "contacts": contacts,
        "episodes": hits,
        "success": success,
        "p1": float(np.percentile(clearance, 1)),
        "median": float(np.median(clearance)),
        "detect": detect,
        "wall": wall,
    }


def main() -> None:
    """Print one row per method and condition."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", default="priority_predictive")
    ap.add_argument("--no-health", action="store_true", help="Run with the monitor off.")
    ap.add_argument(
        "--episodes", action="store_true",
        help="After each row, list the runs with contact (index among the crossings drawn).",
    )  # fmt: skip
    ap.add_argument(
        "--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
        help="A scenario value for every episode, e.g. avoidance.failed_scan=false; repeatable.",
    )  # fmt: skip
    args = ap.parse_args()
    overrides = parse_overrides(args.set)
    scenarios = crossings(args.seed, args.runs)
    health = not args.no_health
    print(
        f"{args.runs} crossings (obstacle no faster than the robot), seed {args.seed}; six sonars"
        f" + kalman; health monitor {'on' if health else 'off'}; no recording beyond the run"
        + (f"; set {' '.join(args.set)}" if args.set else "")
    )
    print(
        f"{'method':<22} {'condition':<28} {'contacts':>8} {'success':>8} "
        f"{'clear p1 [m]':>12} {'median [m]':>10} {'found at [s]':>12} {'wall [s]':>8}"
    )
    for method in args.methods.split(","):
        for name, fault in CONDITIONS.items():
            m = measure(scenarios, fault, method, health, overrides)
            print(
                f"{method:<22} {name:<28} {m['contacts']:>8d} {m['success']:>8.3f} "
                f"{m['p1']:>12.3f} {m['median']:>10.3f} {m['detect']:>12.2f} {m['wall']:>8.1f}",
                flush=True,
            )
            if args.episodes:
                print(f"{'':<22} runs with contact: {m['episodes']}", flush=True)


if __name__ == "__main__":
    main()
