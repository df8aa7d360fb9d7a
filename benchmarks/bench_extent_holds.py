"""How often the kalman tracker sizes a moving disc as a standing one, on crossings.

Every obstacle of a ``crossing`` episode moves, so a track that reports velocity exactly 0 for
5 ticks or more is a circle fit (``extent = "estimated"``) holding on a moving disc. Runs the
crossings of ``bench_sensor_fault.py`` (obstacle no faster than the robot) with one of its
fault conditions and prints the episodes with such a track, the track-ticks and the contacts.

Run: ``python benchmarks/bench_extent_holds.py [--runs 100] [--seed 100] [--condition 2]``
(condition: 0 no fault, 1 sensor 1 dead, 2 sensor 1 stuck, 3 sensor 2 stuck).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from bench_sensor_fault import CONDITIONS, crossings
from mecanav.metrics.run_metrics import summarize
from mecanav.perception.health import HealthOptions
from mecanav.scenario.build import build_batch
from mecanav.scenario.overrides import with_methods
from mecanav.sim.simulator import run

MIN_TICKS = 5
"""Ticks of exactly zero velocity that count as a held fit."""


def main() -> None:
    """Print one line: episodes with a held fit, held track-ticks, contacts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--condition", type=int, default=2, choices=range(len(CONDITIONS)))
    args = ap.parse_args()
    fault = list(CONDITIONS.values())[args.condition]
    worlds = [
        dataclasses.replace(
            with_methods(s, "priority_active", "kalman"),
            faults=() if fault is None else (fault,),
            health=HealthOptions(enabled=True),
        )
        for s in crossings(args.seed, args.runs)
    ]
    rec = run(build_batch(worlds), worlds[0].simulation)
    zero = np.all(rec.channels["track_vel"] == 0.0, axis=-1)  # (ticks, N, T)
    streak = np.zeros(zero.shape[1:])
    held = np.zeros(zero.shape[1:], dtype=bool)
    ticks = 0
    for z in zero:
        streak = np.where(z, streak + 1, 0)
        held |= streak >= MIN_TICKS
        ticks += int(np.sum(streak >= MIN_TICKS))
    episodes = int(np.sum(held.any(axis=1)))
    contacts = sum(bool(summarize(rec.world(i))["collided"]) for i in range(len(worlds)))
    name = list(CONDITIONS)[args.condition]
    print(
        f"seed {args.seed}, {args.runs} crossings, {name}: episodes with a held fit {episodes}, "
        f"held track-ticks {ticks}, contacts {contacts}"
    )


if __name__ == "__main__":
    main()
