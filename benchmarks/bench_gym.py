"""Steps per second of the native vector env against Gymnasium's SyncVectorEnv of single envs.

Usage: ``python benchmarks/bench_gym.py [--sizes 1,16,256,1024] [--steps 50] [--repeats 3]
[--family crossing] [--tracker kalman]``.
Each measurement steps every world with random actions (autoreset included) after a warm-up
step; the native env and the SyncVectorEnv run interleaved at each N and the median of the
repeats is printed, as world-steps per second (N * steps / wall time). The SyncVectorEnv
runs steps / (N / 16) steps (at least 2) at large N, to keep the run short. ``--family`` picks
the episodes (``faults`` simulates a sensor or wheel fault in each) and ``--tracker`` the source
of the observation's obstacle table (default: the true obstacles).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import mecanav.gym  # noqa: F401  (registers the id)
from mecanav.gym import ENV_ID


def _rate(env: gym.vector.VectorEnv, n: int, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env.step(env.action_space.sample())
    actions = [rng.uniform(-0.3, 0.5, (n, 3)).astype(np.float32) for _ in range(steps)]
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return n * steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,16,256,1024")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--family", default="crossing", help="scenario family of the episodes")
    parser.add_argument("--tracker", default=None, help="oracle, kalman or two_point table")
    args = parser.parse_args()
    options = {"family": args.family} | ({"tracker": args.tracker} if args.tracker else {})
    print(f"options: {options}")
    single = gym.make(ENV_ID, **options)
    single.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(200):
        _, _, te, tr, _ = single.step(single.action_space.sample())
        if te or tr:
            single.reset()
    print(f"single env: {200 / (time.perf_counter() - t0):.0f} steps/s")
    print(f"{'N':>6} {'native [steps/s]':>18} {'sync [steps/s]':>16} {'speed-up':>9}")
    for n in (int(x) for x in args.sizes.split(",")):
        native = gym.make_vec(
            ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **options
        )
        sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync", **options)
        rates: dict[str, list[float]] = {"native": [], "sync": []}
        for r in range(args.repeats):
            rates["native"].append(_rate(native, n, args.steps, r))
            rates["sync"].append(_rate(sync, n, max(2, args.steps // max(1, n // 16)), r))
        a, b = statistics.median(rates["native"]), statistics.median(rates["sync"])
        print(f"{n:>6} {a:>18.0f} {b:>16.0f} {a / b:>8.1f}x", flush=True)


if __name__ == "__main__":
    main()
