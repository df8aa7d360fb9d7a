"""Obstacle-free tracking of the paper's two paths, and simulator speed.

Run: ``python benchmarks/bench_tracking.py [--repeats 5] [--worlds 1024]``

Prints, for both question-mark paths: RMS position error against the timed reference, the
largest deviation from the desired polyline near a corner (the paper saw 0.36 m), and the
arrival time against the desired time; then the wall time of one Example 1 episode (median of
repeats) and the throughput of a batch of worlds in dynamics steps per second.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from mecanav.metrics.run_metrics import deviation_from_polyline, summarize
from mecanav.model import dynamics
from mecanav.runner import simulate
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import PathConfig, Scenario
from mecanav.sensing.sonar import SonarConfig
from mecanav.sim.simulator import run

CORNER_WINDOW_M = 0.5
"""A tick counts as 'at a corner' when the robot is within this distance of an interior vertex."""


def tracking_rows() -> list[dict]:
    rows = []
    for shape, target_len, target_time in (
        ("question_mark_1", 10.267, 37.17),
        ("question_mark_2", 10.98, 38.88),
    ):
        sc = Scenario(name=shape, path=PathConfig(shape=shape), sonar=TRACKING_ONLY)
        rec = simulate(sc)
        s = summarize(rec)
        xy = rec.channels["state"][:, 0, :2]
        pts = np.asarray(rec.meta["reference_points_m"])
        dev = deviation_from_polyline(xy, pts)
        near = (
            np.min(np.linalg.norm(xy[:, None, :] - pts[None, 1:-1], axis=2), axis=1)
            < CORNER_WINDOW_M
        )
        rows.append(
            {
                "path": shape,
                "length_m": s["reference_length_m"],
                "paper_length_m": target_len,
                "rms_m": s["tracking_error_rms_m"],
                "max_err_m": s["tracking_error_max_m"],
                "corner_dev_m": float(dev[near].max()),
                "arrival_s": s["duration_s"],
                "desired_s": s["reference_duration_s"],
                "paper_s": target_time,
            }
        )
    return rows


TRACKING_ONLY = SonarConfig(enabled=False)
"""The foundation's episode: dynamics and control only, no sonar or tracking."""


def episode_wall(repeats: int, sonar: SonarConfig = TRACKING_ONLY) -> list[float]:
    sc = Scenario(name="question_mark_1", sonar=sonar)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(sc)
        walls.append(time.perf_counter() - t0)
    return walls


def batch_throughput(n_worlds: int, repeats: int) -> tuple[float, float]:
    """(dynamics steps/s of the integrator alone, world-steps/s of the full closed-loop run)."""
    sc = Scenario(name="question_mark_1", sonar=TRACKING_ONLY)
    batch = build_batch([sc.with_seed(i) for i in range(n_worlds)])
    rng = np.random.default_rng(0)
    state = batch.initial_state + rng.normal(scale=0.01, size=batch.initial_state.shape)
    tau = rng.normal(scale=0.2, size=(n_worlds, 4))
    steps = 200
    rates = []
    for _ in range(repeats):
        s = state
        t0 = time.perf_counter()
        for _ in range(steps):
            s = dynamics.step(s, tau, 0.02, sc.robot)
        rates.append(n_worlds * steps / (time.perf_counter() - t0))
    cfg = sc.simulation.__class__(duration_s=10.0, record=False)
    t0 = time.perf_counter()
    rec = run(batch, cfg)
    loop_rate = n_worlds * rec.meta["sim_steps"] / (time.perf_counter() - t0)
    return statistics.median(rates), loop_rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--worlds", type=int, default=1024)
    args = ap.parse_args()
    print("Obstacle-free tracking (targets: RMS <= 0.01 m, corner <= 0.05 m, arrival within 1%)")
    print(
        f"{'path':<16}{'length m':>10}{'RMS m':>10}{'max m':>10}{'corner m':>10}"
        f"{'arrival s':>11}{'desired s':>11}{'Δ %':>7}"
    )
    for r in tracking_rows():
        pct = 100 * (r["arrival_s"] - r["desired_s"]) / r["desired_s"]
        print(
            f"{r['path']:<16}{r['length_m']:>10.3f}{r['rms_m']:>10.5f}{r['max_err_m']:>10.5f}"
            f"{r['corner_dev_m']:>10.4f}{r['arrival_s']:>11.2f}{r['desired_s']:>11.2f}{pct:>7.2f}"
        )
    print("paper: corner displacement 0.36 m; 10.267 m in 37.17 s; 10.98 m in 38.88 s")
    print(file=sys.stderr, end="")
    walls = episode_wall(args.repeats)
    print(
        f"\nOne Example 1 episode (37 s simulated, N = 1): median {statistics.median(walls):.3f} s wall "
        f"over {args.repeats} runs (min {min(walls):.3f}, max {max(walls):.3f}); target <= 0.5 s"
    )
    sensing = episode_wall(args.repeats, SonarConfig())
    print(
        f"The same episode with the six sonars and the Kalman tracker on (no obstacles): median "
        f"{statistics.median(sensing):.3f} s wall"
    )
    dyn_rate, loop_rate = batch_throughput(args.worlds, args.repeats)
    print(
        f"Batch of {args.worlds} worlds: integrator {dyn_rate:,.0f} dynamics steps/s; "
        f"closed loop (control + dynamics + checks) {loop_rate:,.0f} world-steps/s; target >= 1,000,000"
    )


if __name__ == "__main__":
    main()
