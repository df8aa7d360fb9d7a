"""Crossing sweep: both avoidance variants on the same seeded perpendicular crossings.

Run: ``python benchmarks/bench_avoidance.py [--runs 200] [--seed 0]``

Each run is a straight 8 m path at 0.28 m/s crossed by one obstacle (r = 0.15 m) at a random
speed in 0.1-0.5 m/s, from a random side, at a random point along the path, reaching the
crossing point between 1 s after and 2 s before the robot would (0 = collision course). All
runs of a variant are one batch. Prints success rate (goal reached without contact), contact
episodes, minimum centre distance, mean extra length and time against the obstacle-free run,
split by whether the obstacle is slower than the robot.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from mecanav.perception import PerceptionConfig
from mecanav.reproduce import VARIANTS, with_method
from mecanav.runner import full_summary, simulate
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import crossing_scenario, crossing_sweep, straight_base
from mecanav.sim.simulator import run


def run_variant(method: str, crossings: list, twin, tracker: str) -> list[dict]:
    base = dataclasses.replace(
        with_method(straight_base(), method), perception=PerceptionConfig(method=tracker)
    )
    scenarios = [crossing_scenario(base, c) for c in crossings]
    rec = run(build_batch(scenarios), scenarios[0].simulation)
    return [full_summary(rec.world(i), twin) for i in range(len(scenarios))]


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of a rate k/n."""
    if n == 0:
        return (float("nan"), float("nan"))
    z, p = 1.96, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def report(method: str, crossings: list, summaries: list[dict], robot_speed: float) -> None:
    groups = {
        "all": range(len(crossings)),
        f"obstacle <= {robot_speed} m/s": [
            i for i, c in enumerate(crossings) if c.speed_m_s <= robot_speed
        ],
        f"obstacle > {robot_speed} m/s": [
            i for i, c in enumerate(crossings) if c.speed_m_s > robot_speed
        ],
    }
    for label, idx in groups.items():
        idx = list(idx)
        s = [summaries[i] for i in idx]
        ok = sum(x["reached_goal"] and not x["collided"] for x in s)
        lo, hi = wilson(ok, len(s))
        contacts = sum(x["collisions"] for x in s)
        collided = sum(x["collided"] for x in s)
        centre = min(x["min_clearance_m"] for x in s) + 0.4
        el = np.mean([x["extra_length_m"] for x in s])
        et = np.mean([x["extra_time_s"] for x in s])
        print(
            f"{method:<21}{label:<22}{len(s):>5}{ok / len(s):>9.3f}  [{lo:.3f}, {hi:.3f}]{collided:>6}{contacts:>7}"
            f"{centre:>9.3f}{el:>10.3f}{et:>9.2f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tracker", default="kalman", help="perception method (default kalman)")
    args = ap.parse_args()
    crossings = crossing_sweep(args.runs, np.random.default_rng(args.seed))
    twin = simulate(straight_base())
    print(
        f"Crossing sweep: {args.runs} seeded runs per variant, straight 8 m path at 0.28 m/s, tracker {args.tracker}"
    )
    print(
        f"{'variant':<21}{'obstacles':<22}{'runs':>5}{'success':>9}  {'95% interval':<16}{'hit':>4}{'contacts':>9}"
        f"{'min d m':>8}{'Δlen m':>10}{'Δt s':>9}"
    )
    for method in VARIANTS:
        t0 = time.perf_counter()
        summaries = run_variant(method, crossings, twin, args.tracker)
        print(
            f"  {method}: {time.perf_counter() - t0:.1f} s wall for {args.runs} worlds in one batch",
            file=sys.stderr,
        )
        report(method, crossings, summaries, 0.28)
    print(
        "min d: smallest centre distance over all runs (target >= 0.5 m); Δlen, Δt: means against the "
        "obstacle-free run"
    )


if __name__ == "__main__":
    main()
