"""The compiled kernels against the numpy reference: speed per world-step, and agreement.

Run: ``python benchmarks/bench_kernels.py [--repeats 5] [--no-examples]``

Prints, for N = 1, 16, 256 and 1024 worlds, the time of one RK4 step of the dynamics and of
one backstepping control law per world, numpy reference against the numba kernels (medians of
``--repeats`` timings of a loop of steps, both interleaved in one process, kernels loaded
first); then the whole paper examples run on both paths (full stack: sonars, tracker,
avoidance, recording), with the largest difference on every recorded channel.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from mecanav.control.backstepping import BacksteppingGains, backstepping_torque
from mecanav.control.compiled import backstepping_torque_compiled
from mecanav.model import compiled, dynamics
from mecanav.model.params import RobotParams
from mecanav.types import Reference
from mecanav.warmup import warm_all

ROOT = Path(__file__).resolve().parents[1]
SIZES = (1, 16, 256, 1024)


def _per_world_us(fn, n: int, loops: int) -> float:
    t = time.perf_counter()
    for _ in range(loops):
        fn()
    return (time.perf_counter() - t) / loops / n * 1e6


def speed_table(repeats: int) -> None:
    p, gains = RobotParams(), BacksteppingGains()
    rng = np.random.default_rng(0)
    print("µs per world-step (median of repeats; numpy reference vs numba kernel)")
    print(f"{'N':>6}{'RK4 numpy':>12}{'RK4 numba':>12}{'×':>7}{'ctrl numpy':>13}"
          f"{'ctrl numba':>12}{'×':>7}")  # fmt: skip
    for n in SIZES:
        state = rng.normal(scale=0.3, size=(n, 6))
        tau = rng.normal(scale=0.5, size=(n, 4))
        ref = Reference(*(rng.normal(scale=0.3, size=(n, 3)) for _ in range(3)))
        loops = max(20, 20_000 // n)
        cases = {
            "rk4_np": lambda s=state, t=tau: dynamics.step(s, t, 0.02, p),
            "rk4_nb": lambda s=state, t=tau: compiled.advance(s, t, 0.02, 1, p),
            "ctl_np": lambda s=state, r=ref: backstepping_torque(s, r, gains, p),
            "ctl_nb": lambda s=state, r=ref: backstepping_torque_compiled(s, r, gains, p),
        }
        times: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(repeats):
            for k, fn in cases.items():
                times[k].append(_per_world_us(fn, n, loops))
        m = {k: statistics.median(v) for k, v in times.items()}
        print(
            f"{n:>6}{m['rk4_np']:>12.3f}{m['rk4_nb']:>12.3f}{m['rk4_np'] / m['rk4_nb']:>7.1f}"
            f"{m['ctl_np']:>13.3f}{m['ctl_nb']:>12.3f}{m['ctl_np'] / m['ctl_nb']:>7.1f}"
        )


def agreement() -> None:
    from mecanav.scenario.build import build_batch
    from mecanav.scenario.config import load_scenario
    from mecanav.sim.simulator import run

    print("\nWhole paper examples, numpy reference vs compiled kernels (largest |difference|)")
    for name in ("paper_example1", "paper_example2"):
        sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        recs, walls = {}, {}
        for kernels in ("numpy", "compiled"):
            cfg = dataclasses.replace(sc.simulation, kernels=kernels)
            t = time.perf_counter()
            recs[kernels] = run(build_batch([sc]), cfg)
            walls[kernels] = time.perf_counter() - t
        a, b = recs["numpy"], recs["compiled"]
        diffs = []
        for ch, x in a.channels.items():
            y = b.channels[ch]
            if x.shape != y.shape:
                diffs.append(f"{ch} shapes differ {x.shape} {y.shape}")
            elif x.dtype.kind == "f":
                d = np.abs(np.nan_to_num(x) - np.nan_to_num(y)).max() if x.size else 0.0
                diffs.append(f"{ch} {d:.1e}")
            else:
                diffs.append(f"{ch} {'equal' if np.array_equal(x, y) else 'DIFFERENT'}")
        print(
            f"  {name}: {len(a.t)} ticks; run {walls['numpy']:.2f} s numpy, "
            f"{walls['compiled']:.2f} s compiled; " + ", ".join(diffs)
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-examples", action="store_true", help="skip the whole-example check")
    args = ap.parse_args()
    warm_all()
    speed_table(args.repeats)
    if not args.no_examples:
        agreement()


if __name__ == "__main__":
    main()
