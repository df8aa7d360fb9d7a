"""mecanav and IR-SIM on the same worlds: steps per second, real-time factors and ratios.

Run: ``python benchmarks/bench_vs_irsim.py [--repeats 5] [--sizes 1,16,256,1024]``
(IR-SIM comes with the ``compare`` extra: ``pip install -e ".[compare]"``).

Every figure is the median over ``--repeats`` fresh processes; the repeats are interleaved
(repeat 1 of every case, then repeat 2, ...), so both simulators see the same machine load.
Each process builds its worlds untimed, then times only the stepping; steps/s counts
world-steps (one world advanced by one 0.02 s tick) per second of wall time, and per second
of the process's CPU time (less sensitive to a shared machine's scheduling). The real-time
factor is simulated seconds per wall second (steps/s × 0.02 s).

The worlds, built from mecanav's scenarios:

* Example 1: the question-mark path of 10.27 m at 0.28 m/s and the paper example's two moving
  obstacles (one at constant velocity, one patrolling up and down);
* a crossing: a straight 8 m path crossed at 4 m by one obstacle at 0.3 m/s, 1 s ahead;
* a batch of N crossings (seeded; crossing 0.6-1.2 m along the path, so that the robot meets
  its obstacle 2.4-4.5 s into the run, inside the timed window of ``--batch-seconds`` of
  simulated time, and the obstacle is within sonar range from the start).

What each figure includes:

* mecanav: obstacle motion (closed form), the six sonars (cone-disc geometry, noise, dropout,
  firing schedule), the Kalman tracker, the avoidance method named (``none`` plans nothing and
  tracks the path), the backstepping controller, RK4 dynamics (one step per tick, the
  compiled kernels, loaded before timing), the arrival check and the recording of every
  channel at every tick. A batch steps N worlds together.
* IR-SIM: an omni robot (r = 0.25 m, first-order kinematics, no dynamics) driving to the
  path's vertices in turn (``dash``, no avoidance, no tracking, no planning), six single-beam
  ``lidar2d`` sensors at the sonars' mounts (±10°, ±45°, ±90°; 0.02-4 m), the same obstacles
  as ``dash`` omni objects (a patrol as a goal loop), collision checks with
  ``collision_mode: unobstructed``, headless (no figure, no recording). N worlds are N
  environments stepped in turn; at N ≥ 256 each steps the first ``--irsim-budget`` / N ticks
  (at least 5)
  only (its cost per env-step does not depend on N), and since building 1024 environments
  takes minutes, they are built once, in one process, and timed over ``--repeats`` passes
  (the median pass). With ``--irsim-max-n M`` IR-SIM is stepped only up to N = M and a
  larger N is compared with IR-SIM's world-steps/s at the largest N it was stepped at (N
  environments stepped in turn cost N times one, so its world-steps/s hardly depend on N;
  on a loaded machine making hundreds of environments takes longer than the whole rest).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

DT_S = 0.02
"""Tick of both simulators [s]."""
ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("none", "priority", "priority_predictive")
BATCH_METHOD = "priority_predictive"
LARGE_N = 256
"""From this N on, IR-SIM's environments are built once and timed over several passes."""


# --- the worlds, as mecanav scenarios -------------------------------------------------------


def example1(method: str) -> Any:
    """Example 1 with avoidance ``method``."""
    from mecanav.reproduce import with_method
    from mecanav.scenario.config import load_scenario

    return with_method(load_scenario(ROOT / "scenarios" / "paper_example1.toml"), method)


def one_crossing(method: str) -> Any:
    """The N = 1 crossing: at 4 m along an 8 m path, 0.3 m/s from the right, 1 s ahead."""
    from mecanav.reproduce import with_method
    from mecanav.scenario.families import Crossing, crossing_scenario, straight_base

    c = Crossing(speed_m_s=0.3, side=1, crossing_m=4.0, lead_s=1.0, seed=1)
    return crossing_scenario(with_method(straight_base(), method), c)


def crossings(n: int, method: str, seed: int) -> list[Any]:
    """``n`` seeded crossings 0.6-1.2 m along the path (met 2.4-4.5 s into the run)."""
    import numpy as np

    from mecanav.reproduce import with_method
    from mecanav.scenario.families import crossing_scenario, crossing_sweep, straight_base

    base = with_method(straight_base(), method)
    sweep = crossing_sweep(n, np.random.default_rng(seed), crossing_m=(0.6, 1.2))
    return [crossing_scenario(base, c) for c in sweep]


def scenarios_for(case: dict) -> list[Any]:
    """The mecanav scenarios of a case (one per world)."""
    if case["world"] == "example1":
        return [example1(case["method"])]
    if case["world"] == "crossing":
        return [one_crossing(case["method"])]
    return crossings(case["n"], case["method"], case["seed"])


# --- the same worlds as IR-SIM files --------------------------------------------------------


def _lidars(layout: Any) -> list[dict]:
    """Six single-beam lidars at the sonars' mounts, pointing as the sonars do."""
    out = []
    for mount, point in zip(layout.mount_angle_rad, layout.pointing_angle_rad, strict=True):
        x = layout.mount_radius_m * math.cos(mount)
        y = layout.mount_radius_m * math.sin(mount)
        out.append(
            {
                "name": "lidar2d",
                "range_min": 0.02,
                "range_max": 4.0,
                "angle_range": 0.0,
                "number": 1,
                "offset": [round(x, 6), round(y, 6), round(point, 6)],
            }
        )
    return out


def _irsim_obstacle(spec: Any) -> dict:
    """One mecanav obstacle as an IR-SIM ``dash`` omni object."""
    obj: dict[str, Any] = {
        "kinematics": {"name": "omni"},
        "shape": {"name": "circle", "radius": spec.radius_m},
    }
    if spec.waypoints_m is not None:  # a patrol: start at the first waypoint, loop the goals
        wps = [list(map(float, w)) for w in spec.waypoints_m]
        start = list(spec.position_m) if spec.position_m is not None else wps[0]
        goals = [[*w, 0.0] for w in wps[1:]] + [[*wps[0], 0.0]]
        speed = float(spec.speed_m_s)
        obj |= {"state": [*start, 0.0], "goal": [goals], "behavior": {"name": "dash", "loop": True}}
    else:  # constant velocity: dash towards a goal far along it
        px, py = map(float, spec.position_m)
        vx, vy = map(float, spec.velocity_m_s or (0.0, 0.0))
        speed = math.hypot(vx, vy)
        far = 100.0 / max(speed, 1e-9)
        obj |= {"state": [px, py, 0.0], "goal": [px + far * vx, py + far * vy, 0.0]}
        obj["behavior"] = {"name": "dash"}
    obj |= {"vel_max": [speed, speed], "vel_min": [-speed, -speed]}
    return obj


def irsim_world(sc: Any) -> tuple[dict, int]:
    """The IR-SIM world of a mecanav scenario, and the ticks its reference lasts."""
    from mecanav.scenario.build import make_reference

    ref = make_reference(sc.path, sc)
    pts = [[float(x), float(y)] for x, y in ref.points_m]
    speed = float(ref.speed_m_s)
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    margin = 12.0
    robot = {
        "kinematics": {"name": "omni"},
        "shape": {"name": "circle", "radius": sc.robot.radius_m},
        "state": [*pts[0], float(ref.initial_heading_rad)],
        "goal": [[[*p, 0.0] for p in pts[1:]]],  # one object's goals in turn: one list deeper
        "vel_max": [speed, speed],
        "vel_min": [-speed, -speed],
        "behavior": {"name": "dash"},
        "sensors": _lidars(sc.sonar.layout),
    }
    world = {
        "world": {
            "width": max(xs) - min(xs) + 2 * margin,
            "height": max(ys) - min(ys) + 2 * margin,
            "offset": [min(xs) - margin, min(ys) - margin],
            "step_time": DT_S,
            "sample_time": DT_S,
            "collision_mode": "unobstructed",
        },
        "robot": [robot],
        "obstacle": [_irsim_obstacle(o) for o in sc.obstacles],
    }
    return world, round(ref.duration_s / DT_S)


# --- one case in this (fresh) process -------------------------------------------------------


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def child_mecanav(case: dict) -> dict:
    """Build the batch untimed, load the kernels, then time the run."""
    from mecanav.scenario.build import build_batch
    from mecanav.sim.simulator import run
    from mecanav.warmup import warm_all

    scs = scenarios_for(case)
    cfg = scs[0].simulation
    if case.get("seconds"):
        cfg = dataclasses.replace(cfg, duration_s=case["seconds"])
    elif case.get("ticks"):
        cfg = dataclasses.replace(cfg, duration_s=case["ticks"] * DT_S)
    batch = build_batch(scs)
    warm_all()
    w0, c0 = _clock()
    rec = run(batch, cfg)
    w1, c1 = _clock()
    ticks = rec.meta["sim_steps"] // cfg.substeps  # ticks integrated (the last only decides)
    return {"world_steps": len(scs) * ticks, "wall_s": w1 - w0, "cpu_s": c1 - c0}


def child_irsim(case: dict) -> dict:
    """Write and make N environments untimed, then time stepping them in turn."""
    import irsim

    scs = scenarios_for(case)
    envs, ticks = [], 0
    with tempfile.TemporaryDirectory(prefix="irsim-") as tmp:
        for i, sc in enumerate(scs):
            world, ticks = irsim_world(sc)
            path = Path(tmp) / f"world{i}.yaml"
            path.write_text(json.dumps(world))  # YAML is a superset of JSON
            envs.append(irsim.make(str(path), headless=True, log_level="ERROR"))
    if case.get("seconds"):
        ticks = round(case["seconds"] / DT_S)
    elif case.get("ticks"):
        ticks = min(ticks, case["ticks"])
    if case.get("budget") and len(envs) >= LARGE_N:
        ticks = min(ticks, max(5, case["budget"] // len(envs)))
    passes = []
    for _ in range(case.get("passes", 1)):  # large N: several timed passes over one build
        w0, c0 = _clock()
        for _ in range(ticks):
            for env in envs:
                env.step()
        w1, c1 = _clock()
        passes.append((w1 - w0, c1 - c0))
    wall, cpu = sorted(passes)[len(passes) // 2]
    return {"world_steps": len(envs) * ticks, "wall_s": wall, "cpu_s": cpu}


def child(case: dict) -> dict:
    """Run one case and return its counts and times."""
    out = child_irsim(case) if case["engine"] == "irsim" else child_mecanav(case)
    return out | {"case": case}


# --- the parent: interleaved fresh processes, tables -----------------------------------------


def spawn(case: dict) -> dict:
    """One case in a fresh process; its last stdout line is the JSON result."""
    proc = subprocess.run(
        [sys.executable, __file__, "--child", json.dumps(case)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-3:]
        raise RuntimeError(f"case {case} failed: {' | '.join(tail)}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cases(args: argparse.Namespace) -> list[dict]:
    """The single-world cases, then the batch cases."""
    out: list[dict] = []
    for world in ("example1", "crossing") if "single" in args.groups else ():
        one = {"group": "single", "world": world, "ticks": args.ticks}
        out.append(one | {"engine": "irsim", "method": "none"})
        for m in VARIANTS:
            out.append(one | {"engine": "mecanav", "method": m})
    for n in args.sizes if "batch" in args.groups else ():
        common = {"group": "batch", "world": "crossings", "n": n, "seed": args.seed}
        common["seconds"] = args.batch_seconds
        peer = {"engine": "irsim", "method": "none", "budget": args.irsim_budget}
        if n >= LARGE_N:  # making 1024 environments takes minutes: one process, timed passes
            peer |= {"passes": args.repeats, "once": True}
        if not args.irsim_max_n or n <= args.irsim_max_n:
            out.append(common | peer)
        out.append(common | {"engine": "mecanav", "method": BATCH_METHOD})
    return out


def key(case: dict) -> tuple:
    """A case's identity without its repeat-independent options."""
    return (case["group"], case["world"], case.get("n", 1), case["engine"], case["method"])


def measure(args: argparse.Namespace) -> dict[tuple, dict[str, float]]:
    """Every case ``args.repeats`` times, interleaved; medians of steps/s per case."""
    runs: dict[tuple, list[dict]] = {}
    todo = cases(args)
    for r in range(args.repeats):
        for case in todo:
            if case.get("once") and r > 0:
                continue
            t0 = time.perf_counter()
            res = spawn(case)
            runs.setdefault(key(case), []).append(res)
            print(
                f"  repeat {r + 1}/{args.repeats} {key(case)}: "
                f"{res['world_steps'] / res['wall_s']:,.0f} steps/s "
                f"({time.perf_counter() - t0:.1f} s with start-up)",
                file=sys.stderr,
                flush=True,
            )
    return {
        k: {
            "wall": statistics.median(x["world_steps"] / x["wall_s"] for x in v),
            "cpu": statistics.median(x["world_steps"] / x["cpu_s"] for x in v),
            "steps": statistics.median(x["world_steps"] for x in v),
        }
        for k, v in runs.items()
    }


def print_single(res: dict[tuple, dict[str, float]], ticks: int) -> None:
    """The N = 1 table: both worlds, IR-SIM and the three mecanav variants."""
    span = f"the first {ticks} ticks" if ticks else "the whole episode"
    print(f"\nOne world (N = 1), {span}; ratio = mecanav / IR-SIM on the same world")
    print(
        f"{'world':<10}{'simulator':<32}{'steps/s':>10}{'× real time':>13}"
        f"{'ratio':>8}{'CPU steps/s':>13}{'CPU ratio':>11}"
    )
    for world in ("example1", "crossing"):
        peer = res[("single", world, 1, "irsim", "none")]
        rows = [("IR-SIM (dash, no avoidance)", peer)] + [
            (f"mecanav {m}", res[("single", world, 1, "mecanav", m)]) for m in VARIANTS
        ]
        for label, r in rows:
            print(
                f"{world:<10}{label:<32}{r['wall']:>10,.0f}{r['wall'] * DT_S:>13.1f}"
                f"{r['wall'] / peer['wall']:>8.2f}{r['cpu']:>13,.0f}"
                f"{r['cpu'] / peer['cpu']:>11.2f}"
            )


def print_batch(res: dict[tuple, dict[str, float]], sizes: list[int]) -> None:
    """The batch table: world-steps/s of both at each N."""
    print(
        f"\nN crossing worlds, {BATCH_METHOD} (mecanav: one batch; IR-SIM: N environments "
        "stepped in turn); world-steps/s"
    )
    print(
        f"{'N':>6}{'IR-SIM':>12}{'mecanav':>12}{'ratio':>8}{'CPU ratio':>11}"
        f"{'mecanav × real time':>21}{'IR-SIM steps timed':>20}"
    )
    stepped = sorted(m for (g, _, m, e, _) in res if g == "batch" and e == "irsim")
    for n in sizes:
        ours = res[("batch", "crossings", n, "mecanav", BATCH_METHOD)]
        if not stepped:  # --irsim-max-n below every N: IR-SIM was not run
            print(
                f"{n:>6}{'—':>12}{ours['wall']:>12,.0f}{'—':>8}{'—':>11}"
                f"{ours['wall'] * DT_S / n:>21.1f}{'—':>20} (IR-SIM not run: --irsim-max-n)"
            )
            continue
        m = max([x for x in stepped if x <= n] or stepped[:1])  # IR-SIM at this N or below
        peer = res[("batch", "crossings", m, "irsim", "none")]
        mark = "" if m == n else f" (IR-SIM stepped at N = {m})"
        print(
            f"{n:>6}{peer['wall']:>12,.0f}{ours['wall']:>12,.0f}{ours['wall'] / peer['wall']:>8.2f}"
            f"{ours['cpu'] / peer['cpu']:>11.2f}{ours['wall'] * DT_S / n:>21.1f}"
            f"{peer['steps']:>20,.0f}{mark}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh processes per case (median)")
    ap.add_argument("--sizes", default="1,16,256,1024", help="batch sizes N, comma-separated")
    ap.add_argument("--batch-seconds", type=float, default=4.0, help="simulated time per batch")
    ap.add_argument("--irsim-budget", type=int, default=20_000, help="IR-SIM env-steps at large N")
    ap.add_argument("--seed", type=int, default=0, help="seed of the crossing batch")
    ap.add_argument("--ticks", type=int, default=0, help="N = 1: time only the first ticks")
    ap.add_argument("--groups", default="single,batch", help="single, batch or both")
    ap.add_argument(
        "--irsim-max-n", type=int, default=0,
        help="step IR-SIM only up to this N; larger N are compared with its largest (0: all)",
    )  # fmt: skip
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return
    args.sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    args.groups = {g.strip() for g in args.groups.split(",")}
    try:
        import irsim  # noqa: F401
    except ImportError:
        sys.exit('bench_vs_irsim: IR-SIM is not installed (pip install -e ".[compare]")')
    print(
        f"mecanav vs IR-SIM, medians of {args.repeats} fresh processes, interleaved "
        f"(dt = {DT_S} s); see this file's docstring for what each figure includes"
    )
    res = measure(args)
    if "single" in args.groups:
        print_single(res, args.ticks)
    if "batch" in args.groups:
        print_batch(res, args.sizes)


if __name__ == "__main__":
    main()
