"""Closed-loop speed with the avoidance planner in the loop, this tree against another checkout.

Run: ``python benchmarks/bench_planner.py [--repeats 3] [--ticks 400] [--worlds 1024]
[--base-src /tmp/base/src]``

The loop is the whole simulator tick: obstacles move, six sonars fire, the Kalman tracker
updates, ``priority_predictive`` plans, the backstepping controller and the RK4 dynamics step.
Two cases:

* N worlds (default 1024) of the crossing family (``crossing_sweep``, crossings 1-2 m along
  the path so that the encounters fall into the first ``--ticks`` ticks), state recording only;
  figure: world-steps/s = N x dynamics steps / wall time of ``run``;
* one world on the paper's Example 1, the whole episode, every channel recorded (as ``mecanav
  run`` does); figure: steps/s;
* the planner alone: the inputs it received in that episode, replayed to a fresh planner;
  figure: ticks/s;
* ``mecanav run`` on Example 1 as a user runs it (main run, obstacle-free twin, files and
  plots); figure: seconds for the whole process.

Each measurement is a fresh process (what ran before in a process moves timings through the
allocator's state), after a short warm-up run in that process (imports, compiled kernels loaded
from their cache); the trees alternate within each repeat, and the medians are printed. With
``--base-src`` the same cases run against another checkout's ``src`` (e.g. a
``git worktree add /tmp/base <commit>``), side by side. ``--numpy`` adds this tree with the
planner's numpy kernel.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE_SRC = Path(__file__).resolve().parents[1] / "src"


def _scenarios(case: str, n_worlds: int, ticks: int, kernel: str | None) -> list:
    import numpy as np

    from mecanav.reproduce import packaged_scenario, with_method
    from mecanav.scenario.config import load_scenario
    from mecanav.scenario.families import crossing_scenario, crossing_sweep, straight_base

    if case == "crossings":
        base = with_method(straight_base(), "priority_predictive")
        sim = dataclasses.replace(base.simulation, duration_s=ticks * 0.02, record=False)
        base = dataclasses.replace(base, simulation=sim)
        rng = np.random.default_rng(0)
        scenarios = [
            crossing_scenario(base, c) for c in crossing_sweep(n_worlds, rng, crossing_m=(1.0, 2.0))
        ]
    else:
        scenarios = [with_method(load_scenario(packaged_scenario("paper_example1.toml")),
                                 "priority_predictive")]  # fmt: skip
    if kernel is not None:
        scenarios = [_with_kernel(s, kernel) for s in scenarios]
    return scenarios


def _with_kernel(s, kernel: str):
    options = dataclasses.replace(s.avoidance.options, kernel=kernel)
    return dataclasses.replace(s, avoidance=dataclasses.replace(s.avoidance, options=options))


def measure(case: str, n_worlds: int, ticks: int, kernel: str | None) -> dict:
    """One measurement in this process: warm up, then time ``run`` once."""
    from mecanav.scenario.build import build_batch
    from mecanav.sim.simulator import run

    warm = _scenarios(case, 2 if case == "crossings" else 1, 40, kernel)
    warm_sim = dataclasses.replace(warm[0].simulation, duration_s=0.8)
    run(build_batch(warm), warm_sim)
    scenarios = _scenarios(case, n_worlds, ticks, kernel)
    batch = build_batch(scenarios)
    t0 = time.perf_counter()
    rec = run(batch, scenarios[0].simulation)
    wall = time.perf_counter() - t0
    steps = int(rec.meta["sim_steps"]) * len(scenarios)
    return {"steps": steps, "wall_s": wall, "per_s": steps / wall}


class _Recording:
    """A planner that keeps every input it is given (to replay them to the planner alone)."""

    def __init__(self, planner) -> None:
        self.planner, self.inputs = planner, []

    def init(self, n_worlds: int):
        return self.planner.init(n_worlds)

    def plan(self, state, inp):
        self.inputs.append(copy.deepcopy(inp))
        return self.planner.plan(state, inp)


def measure_planner(kernel: str | None) -> dict:
    """The planner alone: replay the inputs of one Example 1 episode (N = 1), twice (the first
    replay warms up), and time the second."""
    from mecanav.scenario.build import build_batch
    from mecanav.sim.simulator import run

    scenarios = _scenarios("example1", 1, 0, kernel)
    batch = build_batch(scenarios)
    recording = _Recording(batch.planner)
    batch.planner = recording
    run(batch, scenarios[0].simulation)
    planner, inputs = recording.planner, recording.inputs
    for _ in range(2):  # the first replay warms up
        state = planner.init(1)
        t0 = time.perf_counter()
        for inp in inputs:
            state, _ = planner.plan(state, inp)
        wall = time.perf_counter() - t0
    return {"steps": len(inputs), "wall_s": wall, "per_s": len(inputs) / wall}


def _cli(src: Path, env: dict, kernel: str | None) -> dict:
    """Wall time of the whole ``mecanav run`` process on Example 1 (its twin and plots too)."""
    scenario = src / "mecanav" / "scenarios" / "paper_example1.toml"
    if kernel is not None:  # the packaged file with the kernel option added
        text = scenario.read_text().replace(
            'method = "priority"', f'method = "priority"\nkernel = "{kernel}"'
        )
        scenario = Path(tempfile.mkdtemp(prefix="bench_planner_")) / "example1.toml"
        scenario.write_text(text)
    with tempfile.TemporaryDirectory(prefix="bench_planner_") as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mecanav.cli", "run", str(scenario), "--out", out],
                       env=env, capture_output=True, check=True)  # fmt: skip
        wall = time.perf_counter() - t0
    return {"steps": 1, "wall_s": wall, "per_s": 1.0 / wall}


def _spawn(src: Path, case: str, args: argparse.Namespace, kernel: str | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    if case == "cli":
        return _cli(src, env, kernel)
    cmd = [sys.executable, __file__, "--one", case, "--worlds", str(args.worlds),
           "--ticks", str(args.ticks)]  # fmt: skip
    if kernel is not None:
        cmd += ["--kernel", kernel]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ticks", type=int, default=400, help="ticks of the N-world case")
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--base-src", type=Path, default=None, help="another checkout's src folder")
    ap.add_argument("--numpy", action="store_true", help="also this tree's numpy kernel")
    ap.add_argument("--cases", default="crossings,example1,planner,cli")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--kernel", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one is not None:
        if args.one == "planner":
            print(json.dumps(measure_planner(args.kernel)))
        else:
            print(json.dumps(measure(args.one, args.worlds, args.ticks, args.kernel)))
        return
    trees = [("this tree", HERE_SRC, None)]
    if args.numpy:
        trees.append(("this tree, numpy kernel", HERE_SRC, "numpy"))
    if args.base_src is not None:
        trees.insert(0, ("base", args.base_src.resolve(), None))
    cases = args.cases.split(",")
    results: dict[tuple[str, str], list[dict]] = {}
    for r in range(args.repeats):
        for case in cases:
            for label, src, kernel in trees:
                res = _spawn(src, case, args, kernel)
                results.setdefault((case, label), []).append(res)
                print(f"  repeat {r + 1} {case:<10} {label:<24} {res['per_s']:>12,.0f} /s",
                      file=sys.stderr)  # fmt: skip
    _report(results, cases, trees, args)


def _report(results: dict, cases: list[str], trees: list, args: argparse.Namespace) -> None:
    print("Closed loop: obstacles, six sonars, kalman, priority_predictive, backstepping, RK4")
    print(f"medians of {args.repeats} fresh processes each, trees interleaved; "
          "a loaded shared 2-core machine")  # fmt: skip
    titles = {
        "crossings": f"N = {args.worlds} crossings, {args.ticks} ticks [world-steps/s]",
        "example1": "N = 1 Example 1, whole episode [steps/s]",
        "planner": "the planner alone, N = 1, Example 1's inputs replayed [ticks/s]",
        "cli": "mecanav run paper_example1.toml, the whole process [runs/s; 1/s = seconds]",
    }
    for case in cases:
        print(titles[case])
        first = None
        for label, _, _ in trees:
            runs = results[(case, label)]
            med = statistics.median(r["per_s"] for r in runs)
            first = med if first is None else first
            ratio = f"  {med / first:6.2f}x {trees[0][0]}" if label != trees[0][0] else ""
            if case == "cli":
                wall = statistics.median(r["wall_s"] for r in runs)
                spread = ", ".join(f"{r['wall_s']:.2f} s" for r in runs)
                print(f"  {label:<26}{wall:>12.2f} s{ratio}   (runs: {spread})")
                continue
            spread = ", ".join(f"{r['per_s']:,.0f}" for r in runs)
            print(f"  {label:<26}{med:>14,.0f}{ratio}   (runs: {spread})")


if __name__ == "__main__":
    main()
