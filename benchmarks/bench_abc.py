"""ABC path planner against the exact visibility-graph optimum on seeded random maps.

Usage:
    python benchmarks/bench_abc.py [--maps 50] [--seed 0]

Each map has 5-15 circular obstacles (radius 0.15-0.5 m) scattered between start (0, 0) and goal
(10, 0); maps with start or goal inside an inflated obstacle, or with the goal unreachable, are
drawn again. Robot radius 0.25 m, clearance 0.10 m. For every map the ABC planner
(`plan_path`, default `PlannerConfig`) and `scipy.optimize.differential_evolution` minimize the
same cost function on the same number of cost evaluations, with the same seed candidates in
their initial populations and the same via-point ordering (DE's candidates are sorted along the
start-goal axis before evaluation, as ABC's are); both are compared with the exact shortest
length.

DE budget: DE evaluates popsize·D candidates per generation plus the same number at
initialization, so popsize = round(2·SN / D) (ABC's 2·SN evaluations per cycle) and
maxiter = round(ABC evaluations / (popsize·D)) - 1; polish is off and tol = 0 so DE spends its
whole budget. The evaluation counts actually spent are printed.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution

from mecanav.planning.path_optimization import (
    PlannerConfig,
    PlanResult,
    build_problem,
    finish_plan,
    initial_sources,
    plan_path,
)
from mecanav.planning.visibility import shortest_path_length

START = np.array([0.0, 0.0])
GOAL = np.array([10.0, 0.0])
ROBOT_RADIUS_M = 0.25
CLEARANCE_M = 0.10
WITHIN = 0.03
"""A plan counts as near-optimal when its length is within 3% of the optimum."""


def random_map(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """One admissible map: obstacles (K, 3) and its exact optimum length [m]."""
    while True:
        k = int(rng.integers(5, 16))
        xy = np.column_stack([rng.uniform(1.0, 9.0, k), rng.uniform(-1.5, 1.5, k)])
        obstacles = np.column_stack([xy, rng.uniform(0.15, 0.5, k)])
        circles = obstacles.copy()
        circles[:, 2] += ROBOT_RADIUS_M + CLEARANCE_M
        try:
            best = shortest_path_length(START, GOAL, circles)
        except ValueError:
            continue
        if np.isfinite(best):
            return obstacles, best


def plan_de(obstacles: np.ndarray, config: PlannerConfig, budget: int) -> PlanResult:
    """Differential evolution on the planner's cost with about `budget` evaluations."""
    problem = build_problem(START, GOAL, obstacles, ROBOT_RADIUS_M, config)
    lower, upper = problem.bounds()
    d = lower.size
    popsize = max(1, round(2 * config.colony_size / d))
    n_pop = popsize * d
    maxiter = max(1, round(budget / n_pop) - 1)
    rng = np.random.default_rng(config.seed)
    init = lower + rng.random((n_pop, d)) * (upper - lower)
    seeds = initial_sources(problem, rng)[:n_pop]
    init[: seeds.shape[0]] = np.clip(seeds, lower, upper)
    history: list[float] = []
    spent = [0]

    def cost(x: np.ndarray) -> np.ndarray:
        population = np.atleast_2d(np.asarray(x).T)
        spent[0] += population.shape[0]
        return problem.cost(problem.repair(population))

    res = differential_evolution(
        cost,
        list(zip(lower, upper, strict=True)),
        popsize=popsize,
        maxiter=maxiter,
        init=init,
        tol=0.0,
        atol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        rng=rng,
        callback=lambda intermediate_result: history.append(float(intermediate_result.fun)),
    )
    best = problem.repair(np.asarray(res.x)[None])[0]
    return finish_plan(problem, best, spent[0], np.array(history))


@dataclass
class Tally:
    """Per-map ratios, margin violations and timings of one planner."""

    ratios: list[float] = field(default_factory=list)
    violations: int = 0
    seconds: list[float] = field(default_factory=list)
    evaluations: list[int] = field(default_factory=list)

    def add(self, result: PlanResult, best: float, seconds: float) -> None:
        """Record one plan against the optimum length `best`."""
        self.ratios.append(result.length_m / best if result.feasible else float("inf"))
        self.violations += int(result.min_clearance_m < CLEARANCE_M - 1e-9)
        self.seconds.append(seconds)
        self.evaluations.append(result.evaluations)

    def row(self, name: str) -> str:
        """Formatted table row."""
        r = np.array(self.ratios)
        share = np.mean(r <= 1.0 + WITHIN)
        return (
            f"{name:<6} {100 * share:8.1f}% {np.max(r):10.4f} {np.median(r):10.4f} "
            f"{self.violations:10d} {np.median(self.seconds):10.3f} {np.max(self.seconds):7.3f} "
            f"{int(np.median(self.evaluations)):8d}"
        )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; returns the process exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-de", action="store_true", help="skip differential evolution")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    abc, de = Tally(), Tally()
    for m in range(args.maps):
        obstacles, best = random_map(rng)
        config = PlannerConfig(clearance_m=CLEARANCE_M, seed=args.seed + m)
        t0 = time.perf_counter()
        res = plan_path(START, GOAL, obstacles, ROBOT_RADIUS_M, config)
        abc.add(res, best, time.perf_counter() - t0)
        line = f"map {m:3d}: K={len(obstacles):2d} opt={best:7.3f} abc={abc.ratios[-1]:.4f}"
        if not args.no_de:
            t0 = time.perf_counter()
            de.add(plan_de(obstacles, config, res.evaluations), best, time.perf_counter() - t0)
            line += f" de={de.ratios[-1]:.4f}"
        print(line, file=sys.stderr, flush=True)
    print(f"{args.maps} maps, seed {args.seed} (planner seed = seed + map index)")
    print(f"defaults: {PlannerConfig()}")
    print(
        f"{'method':<6} {'<=3% opt':>9} {'worst':>10} {'median':>10} "
        f"{'too close':>10} {'median s':>10} {'max s':>7} {'evals':>8}"
    )
    print(abc.row("ABC"))
    if not args.no_de:
        print(de.row("DE"))
        cfg = PlannerConfig()
        d = 2 * cfg.via_points
        popsize = max(1, round(2 * cfg.colony_size / d))
        print(
            f"DE: popsize={popsize} ({popsize * d} candidates per generation, D={d}), "
            f"maxiter = round(ABC evaluations / {popsize * d}) - 1, tol=0, polish off"
        )
    print(f"near-optimal: length <= {1 + WITHIN:.2f} x exact optimum and no margin violation")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
