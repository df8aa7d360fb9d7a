"""Cost of one avoidance decision, every registered method side by side.

Each method's ``plan`` is called tick after tick on a fixed synthetic situation: robots on a
straight 8 m path at 0.28 m/s (heading along it), each with K tracked obstacles (default 8)
at 0.6-3 m in random directions, moving at up to 0.5 m/s, every track mature (5 readings,
2 s old, a small covariance), and six sonar ranges (some without echo). Only the decision is
timed (``plan``, which samples the path reference, builds the obstacle table, decides and
moves the reference), not sensing, tracking, control or dynamics.

Figures: microseconds per tick for one world (N = 1), and world-ticks per second for
N = 1024 worlds in one batch. Each repeat times ``--ticks-small`` ticks at N = 1 and
``--ticks-large`` at N = 1024 for every method in turn (interleaved, so a change in the
machine's load touches every method alike); the median over ``--repeats`` repeats is
printed. The first ticks of each repeat warm the method up and are not timed.

Run: ``python benchmarks/bench_methods.py [--repeats 5] [--obstacles 8] [--methods orca,vo]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracks, crossing_direction
from mecanav.planning.avoidance import (
    PlannerContext,
    PlannerInput,
    available_planners,
    make_planner,
)
from mecanav.planning.reference import TimedPolyline
from mecanav.sensing.sonar import SonarLayout

REFERENCE_METHOD = "priority_predictive"
"""The method the others are compared with."""


def situation(n: int, k: int, rng: np.random.Generator) -> tuple[np.ndarray, Tracks, np.ndarray]:
    """Robot poses (N, 3), K tracks per world and six sonar ranges (N, 6)."""
    pose = np.column_stack([rng.uniform(1.0, 6.0, n), rng.uniform(-0.05, 0.05, n), np.zeros(n)])
    dist = rng.uniform(0.6, 3.0, (n, k))
    bearing = rng.uniform(-np.pi, np.pi, (n, k))
    pos = pose[:, None, :2] + dist[..., None] * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    speed = rng.uniform(0.0, 0.5, (n, k))
    course = rng.uniform(-np.pi, np.pi, (n, k))
    vel = speed[..., None] * np.stack([np.cos(course), np.sin(course)], -1)
    cov = np.broadcast_to(np.diag([1e-4, 1e-4, 1e-3, 1e-3]), (n, k, 4, 4)).copy()
    path_dir = np.broadcast_to([1.0, 0.0], (n, 2))
    tracks = Tracks(
        track_id=np.broadcast_to(np.arange(k), (n, k)).copy(),
        position_m=pos,
        velocity_m_s=vel,
        covariance=cov,
        age_s=np.full((n, k), 2.0),
        n_readings=np.full((n, k), 5),
        last_seen_s=np.zeros((n, k)),
        direction=crossing_direction(vel, path_dir, 0.05),
    )
    ranges = np.where(rng.random((n, 6)) < 0.5, rng.uniform(0.3, 4.0, (n, 6)), np.nan)
    return pose, tracks, ranges


def time_method(name: str, n: int, k: int, ticks: int, warm: int) -> float:
    """Seconds per tick of ``name`` over ``ticks`` ticks for N = n (after ``warm`` ticks)."""
    ref = TimedPolyline(np.array([[0.0, 0.0], [8.0, 0.0]]), speed_m_s=0.28)
    ctx = PlannerContext(ref, RobotParams(), SonarLayout.paper(), 0.02)
    planner = make_planner(name, {}, ctx)
    pose, tracks, ranges = situation(n, k, np.random.default_rng(0))
    velocity = np.column_stack([np.full(n, 0.28), np.zeros(n), np.zeros(n)])
    state = planner.init(n)
    elapsed = 0.0
    for tick in range(warm + ticks):
        t = 2.0 + tick * 0.02
        base = ref.sample(np.full(n, t))
        inp = PlannerInput(
            t_s=t,
            pose=pose,
            velocity=velocity,
            base=base,
            base_dir=np.broadcast_to([1.0, 0.0], (n, 2)),
            tracks=tracks,
            ranges=ranges,
        )
        t0 = time.perf_counter()
        state, _ = planner.plan(state, inp)
        if tick >= warm:
            elapsed += time.perf_counter() - t0
    return elapsed / ticks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--obstacles", type=int, default=8, help="tracks per world (K)")
    ap.add_argument("--large", type=int, default=1024, help="worlds of the large batch")
    ap.add_argument("--ticks-small", type=int, default=200)
    ap.add_argument("--ticks-large", type=int, default=10)
    ap.add_argument("--methods", default="", help="comma-separated (default: every registered)")
    args = ap.parse_args()
    names = [m for m in args.methods.split(",") if m] or [
        m for m in available_planners() if m != "none"
    ]
    unknown = [m for m in names if m not in available_planners()]
    if unknown:
        sys.exit(f"--methods: unknown {unknown} (available: {', '.join(available_planners())})")
    if REFERENCE_METHOD not in names:
        names.append(REFERENCE_METHOD)
    small: dict[str, list[float]] = {m: [] for m in names}
    large: dict[str, list[float]] = {m: [] for m in names}
    for r in range(args.repeats):
        for m in names:
            small[m].append(time_method(m, 1, args.obstacles, args.ticks_small, 20))
            large[m].append(time_method(m, args.large, args.obstacles, args.ticks_large, 2))
        print(f"  repeat {r + 1}/{args.repeats} done", file=sys.stderr)
    ref_small = statistics.median(small[REFERENCE_METHOD])
    ref_large = statistics.median(large[REFERENCE_METHOD])
    print(
        f"Decision cost per tick, K = {args.obstacles} tracks per world, median of "
        f"{args.repeats} interleaved repeats"
    )
    print(
        f"{'method':<21}{'N=1 µs/tick':>13}{'speed-up':>10}"
        f"{f'N={args.large} world-ticks/s':>26}{'speed-up':>10}"
    )
    for m in names:
        s, big = statistics.median(small[m]), statistics.median(large[m])
        print(
            f"{m:<21}{s * 1e6:>13.0f}{ref_small / s:>10.2f}"
            f"{args.large / big:>26,.0f}{ref_large / big:>10.2f}"
        )
    print(f"speed-up: how many times faster than {REFERENCE_METHOD} (> 1 is faster)")


if __name__ == "__main__":
    main()
