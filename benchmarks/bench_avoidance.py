"""Crossing sweep: every avoidance method on the same seeded perpendicular crossings.

Run: ``python benchmarks/bench_avoidance.py [--runs 200] [--seed 0] [--perception oracle,kalman]
[--methods priority,orca] [--option orca.time_horizon_s=2.0 ...]``

Each run is a straight 8 m path at 0.28 m/s crossed by one obstacle (r = 0.15 m) at a random
speed in 0.1-0.5 m/s, from a random side, at a random point along the path, reaching the
crossing point between 1 s after and 2 s before the robot would (0 = collision course). All
runs of a method are one batch. For each perception (tracker) in ``--perception`` and each
method (default: every registered one but ``none``, the paper's first), prints success rate
(goal reached without contact), contact episodes, minimum centre distance, mean extra length
and time against the obstacle-free run, split by whether the obstacle is slower than the
robot. ``--option METHOD.KEY=VALUE`` (repeatable) changes one option of one method, for
tuning on seeds other than the reported one.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import tomllib

import numpy as np

from mecanav.perception import PerceptionConfig, available_trackers
from mecanav.planning.avoidance import available_planners
from mecanav.planning.avoidance.base import planner_entry
from mecanav.reproduce import VARIANTS, with_method
from mecanav.runner import full_summary, simulate
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import AvoidanceConfig
from mecanav.scenario.families import crossing_scenario, crossing_sweep, straight_base
from mecanav.scenario.validate import ConfigError, build
from mecanav.sim.simulator import run

DEFAULT_PERCEPTION = ("oracle", "kalman")
"""Trackers swept by default, those of them that are registered."""


def run_variant(
    method: str, crossings: list, twin, tracker: str, options: dict | None = None
) -> list[dict]:
    base = dataclasses.replace(
        with_method(straight_base(), method), perception=PerceptionConfig(method=tracker)
    )
    if options:
        built = build(planner_entry(method).options, options, "avoidance")
        base = dataclasses.replace(base, avoidance=AvoidanceConfig(method, built))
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


def _fail(message: str) -> None:
    """Bad input: one line on stderr, exit code 2."""
    print(message, file=sys.stderr)
    sys.exit(2)


def _names(text: str, available: tuple[str, ...], what: str) -> list[str]:
    """Comma-separated names, each checked against ``available`` (exit 2 naming the bad one)."""
    names = [x.strip() for x in text.split(",") if x.strip()]
    for name in names:
        if name not in available:
            _fail(f"{what}: unknown {name!r} (available: {', '.join(available)})")
    if not names:
        _fail(f"{what}: no names given")
    return names


def _overrides(items: list[str], methods: list[str]) -> dict[str, dict]:
    """``--option METHOD.KEY=VALUE`` items as {method: {key: value}} (values parsed as TOML)."""
    out: dict[str, dict] = {}
    for item in items:
        key, sep, value = item.partition("=")
        method, dot, field = key.partition(".")
        if not sep or not dot or method not in methods:
            _fail(
                f"--option: expected METHOD.KEY=VALUE with METHOD one of {methods} (got {item!r})"
            )
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value
        out.setdefault(method, {})[field] = parsed
    for method, table in out.items():
        try:
            build(planner_entry(method).options, table, f"--option {method}")
        except ConfigError as exc:
            _fail(str(exc))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    registered = available_trackers()
    default_perception = ",".join(p for p in DEFAULT_PERCEPTION if p in registered)
    ap.add_argument(
        "--perception",
        "--tracker",
        default=default_perception,
        help=f"comma-separated trackers (default {default_perception}; registered: "
        f"{', '.join(registered)})",
    )
    methods = [*VARIANTS, *(m for m in available_planners() if m not in VARIANTS and m != "none")]
    ap.add_argument("--methods", default=",".join(methods), help="comma-separated methods")
    ap.add_argument("--option", action="append", default=[], help="METHOD.KEY=VALUE (repeatable)")
    args = ap.parse_args()
    trackers = _names(args.perception, registered, "--perception")
    methods = _names(args.methods, available_planners(), "--methods")
    overrides = _overrides(args.option, methods)
    crossings = crossing_sweep(args.runs, np.random.default_rng(args.seed))
    twin = simulate(straight_base())
    for tracker in trackers:
        print(
            f"Crossing sweep: {args.runs} runs per method (seed {args.seed}), straight 8 m path "
            f"at 0.28 m/s, perception {tracker}"
        )
        print(
            f"{'method':<21}{'obstacles':<22}{'runs':>5}{'success':>9}  {'95% interval':<16}{'hit':>4}"
            f"{'contacts':>9}{'min d m':>8}{'Δlen m':>10}{'Δt s':>9}"
        )
        for method in methods:
            t0 = time.perf_counter()
            summaries = run_variant(method, crossings, twin, tracker, overrides.get(method))
            print(
                f"  {tracker}/{method}: {time.perf_counter() - t0:.1f} s wall for {args.runs} "
                "worlds in one batch",
                file=sys.stderr,
            )
            report(method, crossings, summaries, 0.28)
        print()
    if overrides:
        print(f"options changed: {overrides}")
    print(
        "min d: smallest centre distance over all runs (target >= 0.5 m); Δlen, Δt: means against the "
        "obstacle-free run"
    )


if __name__ == "__main__":
    main()
