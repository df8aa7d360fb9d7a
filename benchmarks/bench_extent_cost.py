"""Cost of the kalman tracker's size estimate: update and table per tick, "fixed" against
"estimated" without and with the moving-circle fit (``extent_moving``).

N worlds of five static discs of 0.25 m within 1-4 m ahead, read by the six sonars while the
robot drives along +x for 300 ticks; the readings are made once, then each setting runs through
them twice (the first pass compiles or loads the kernels) and the second pass is timed.

Run: ``python benchmarks/bench_extent_cost.py [--worlds 1] [--numpy]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.base import TrackerInput, with_kernels
from mecanav.sensing.base import WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig

TICKS, DT_S, SPEED_M_S = 300, 0.02, 0.28


def inputs(n: int) -> list[TrackerInput]:
    """The scene's tracker inputs, tick by tick."""
    sensor = make_sensor("sonar", SonarConfig())
    rng = np.random.default_rng(0)
    centres = np.stack([rng.uniform(1, 4, (n, 5)), rng.uniform(-1, 1, (n, 5))], axis=-1)
    still, radii, active = np.zeros((n, 5, 2)), np.full((n, 5), 0.25), np.ones((n, 5), bool)
    out = []
    for k in range(TICKS):
        t = k * DT_S
        pose = np.stack([np.full(n, SPEED_M_S * t), np.zeros(n), np.zeros(n)], axis=1)
        world = WorldSnapshot(t, centres, still, radii, active)
        readings = sensor.read(pose, world, np.arange(n, dtype=np.uint64), k, t - DT_S, t)
        out.append(TrackerInput(t, readings, world, pose, pose, np.tile([1.0, 0.0], (n, 1))))
    return out


def main() -> None:
    """Print µs per tick (update and table) for each setting."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=1)
    ap.add_argument("--numpy", action="store_true", help="The numpy reference, not the kernels.")
    args = ap.parse_args()
    sensor = make_sensor("sonar", SonarConfig())
    ticks = inputs(args.worlds)
    settings = (
        ("fixed", {"extent": "fixed"}),
        ("estimated, standing only", {"extent": "estimated", "extent_moving": False}),
        ("estimated", {"extent": "estimated"}),
    )
    for label, options in settings:
        config = PerceptionConfig(method="kalman", options=options)
        tracker = with_kernels(make_tracker(config, sensor), not args.numpy)
        for _ in range(2):
            state = tracker.init(args.worlds)
            t0 = time.perf_counter()
            for inp in ticks:
                state = tracker.update(state, inp)
                tracker.tracks(state)
            elapsed = time.perf_counter() - t0
        print(f"{label:26} N = {args.worlds}: {elapsed / TICKS * 1e6:7.0f} µs per tick")


if __name__ == "__main__":
    main()
