"""Cost of the sonar per control tick: exact cone geometry plus the noisy sensor model.

Times ``exact_ranges`` + ``measure`` (six paper sensors, K = 8 obstacles) for N = 1, 64 and
1024 worlds, and the whole ``SonarArray.read`` (sensor poses and schedule included) on the numpy
reference and on the compiled kernel (warmed first), and prints the median time per tick and the
world-ticks per second.

Run: ``python benchmarks/bench_sonar.py [--repeats 200]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from mecanav.sensing import WorldSnapshot
from mecanav.sensing.sonar import SonarArray, SonarConfig, exact_ranges, measure, sensor_poses

N_OBSTACLES = 8
WORLD_COUNTS = (1, 64, 1024)


def _median_time_s(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` over ``repeats`` calls after a few warm-up calls."""
    for _ in range(5):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def _scene(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Random robot poses, K obstacle discs within sonar range, and per-world seeds."""
    pose = np.column_stack([rng.uniform(-1, 1, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    centres = rng.uniform(-3, 3, (n, N_OBSTACLES, 2))
    radii = np.full((n, N_OBSTACLES), 0.15)
    active = np.ones((n, N_OBSTACLES), dtype=bool)
    seeds = rng.integers(0, 2**63, n, dtype=np.uint64)
    return pose, centres, radii, active, seeds


def bench(n: int, repeats: int, rng: np.random.Generator) -> tuple[float, float, float]:
    """Median seconds per tick of (exact_ranges + measure, SonarArray.read on numpy, the same on
    the compiled kernel) for n worlds."""
    cfg = SonarConfig(dropout_prob=0.01)
    pose, centres, radii, active, seeds = _scene(n, rng)
    poses = sensor_poses(cfg.layout, pose)
    fov, lo, hi = cfg.fov_rad, cfg.range_min_m, cfg.range_max_m

    def core() -> np.ndarray:
        return measure(exact_ranges(poses, centres, radii, active, fov, lo, hi), cfg, seeds, 1)

    reference, compiled = SonarArray(cfg, compiled=False), SonarArray(cfg)
    world = WorldSnapshot(0.0, centres, np.zeros_like(centres), radii, active)

    def full() -> object:
        return reference.read(pose, world, seeds, 1, -0.01, 0.0)

    def kernel() -> object:
        return compiled.read(pose, world, seeds, 1, -0.01, 0.0)

    return (
        _median_time_s(core, repeats),
        _median_time_s(full, repeats),
        _median_time_s(kernel, repeats),
    )


def main() -> None:
    """Print the benchmark table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"sonar: S = 6 sensors, K = {N_OBSTACLES} obstacles, median of {args.repeats} ticks")
    header = f"{'N':>6} | {'geometry+noise [us]':>20} | {'world-ticks/s':>14} | "
    header += f"{'read() [us]':>12} | {'world-ticks/s':>14} | "
    print(header + f"{'compiled read() [us]':>21} | {'world-ticks/s':>14}")
    print("-" * (len(header) + 40))
    for n in WORLD_COUNTS:
        core_s, full_s, kernel_s = bench(n, args.repeats, rng)
        print(
            f"{n:>6} | {core_s * 1e6:>20.1f} | {n / core_s:>14,.0f} | "
            f"{full_s * 1e6:>12.1f} | {n / full_s:>14,.0f} | "
            f"{kernel_s * 1e6:>21.1f} | {n / kernel_s:>14,.0f}"
        )


if __name__ == "__main__":
    main()
