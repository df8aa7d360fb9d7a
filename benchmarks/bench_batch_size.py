"""The benchmark's cost per episode against its batch size, and its memory.

Run: ``python benchmarks/bench_batch_size.py [--families static_clutter,circle_crossing]
[--sizes 25,50,100,200] [--runs 200] [--seed 1234] [--repeats 1] [--baseline OTHER/src]``

For each family and batch size, one fresh process runs
``mecanav bench --families F --methods priority_active --perception kalman --runs R
--seed S --workers 1 --batch-size B --no-report`` into a new folder (the kernels are loaded
from numba's disk cache, warmed first with ``mecanav warmup``). Printed per run: the CPU
time of the process (user + system; it forks nothing with one worker) per episode, its wall
time, and its peak resident memory (``ru_maxrss``). With ``--repeats`` above 1 the runs are
interleaved (every size once per repeat) and medians printed. With ``--baseline`` the same
runs of another checkout's sources (its ``src`` folder first on the path) are interleaved
with these and printed beside them, and the ``runs`` tables of the two stores compared, all
columns but ``wall_time_s``.

A batch steps its episodes' worlds together (one simulator batch per group of worlds that
share a path), so the per-tick overhead of the interpreter is paid once for the batch; the
episodes of a batch arrive apart, and the simulator stops stepping the arrived ones
(:mod:`mecanav.sim.compaction`).
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import resource, sys, time
sys.argv = ["mecanav", *sys.argv[1:]]
t0 = time.perf_counter()
try:
    from mecanav.entry import main
    main()
except SystemExit as e:
    code = e.code or 0
else:
    code = 0
r = resource.getrusage(resource.RUSAGE_SELF)
print(f"RUSAGE {r.ru_utime + r.ru_stime} {time.perf_counter() - t0} {r.ru_maxrss} {code}",
      file=sys.stderr)
"""


def run_once(src: Path, family: str, size: int, runs: int, seed: int, out: Path) -> dict:
    """CPU seconds, wall seconds and peak memory [MiB] of one bench process."""
    args = [
        "bench", "--families", family, "--methods", "priority_active", "--perception",
        "kalman", "--runs", str(runs), "--seed", str(seed), "--workers", "1",
        "--batch-size", str(size), "--no-report", "--out", str(out),
    ]  # fmt: skip
    env = os.environ | {"PYTHONPATH": str(src)}
    res = subprocess.run(
        [sys.executable, "-c", CHILD, *args], env=env, capture_output=True, text=True
    )
    line = [x for x in res.stderr.splitlines() if x.startswith("RUSAGE")]
    if res.returncode != 0 or not line or line[-1].split()[-1] != "0":
        raise SystemExit(f"bench failed ({src}, {family}, batch {size}):\n{res.stderr[-2000:]}")
    cpu, wall, rss_kb, _ = line[-1].split()[1:]
    return {"cpu": float(cpu), "wall": float(wall), "rss": int(rss_kb) / 1024}


def same_rows(a: Path, b: Path) -> str:
    """Whether two stores hold the same rows (all columns but wall_time_s)."""

    def rows(p: Path) -> list:
        c = sqlite3.connect(p / "results.sqlite")
        cols = [r[1] for r in c.execute("pragma table_info(runs)") if r[1] != "wall_time_s"]
        return c.execute(f"select {','.join(cols)} from runs order by family, episode").fetchall()

    ra, rb = rows(a), rows(b)
    return "equal" if ra == rb else f"DIFFERENT ({len(ra)} vs {len(rb)} rows)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="static_clutter,circle_crossing")
    ap.add_argument("--sizes", default="25,50,100,200")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1234)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--baseline", type=Path, default=None, help="another checkout's src")
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    trees = {"this": ROOT / "src"} | ({"baseline": args.baseline} if args.baseline else {})
    for src in trees.values():
        env = os.environ | {"PYTHONPATH": str(src)}
        subprocess.run([sys.executable, "-m", "mecanav", "warmup"], env=env, check=True,
                       capture_output=True)  # fmt: skip
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        for family in args.families.split(","):
            figures: dict = {}
            for rep in range(args.repeats):
                for size in sizes:
                    for name, src in trees.items():
                        out = Path(tmp) / f"{family}-{name}-{size}-{rep}"
                        one = run_once(src, family, size, args.runs, args.seed, out)
                        figures.setdefault((name, size), []).append(one)
            print(f"\n{family}: {args.runs} episodes, priority_active, kalman, 1 worker; "
                  f"medians of {args.repeats}")  # fmt: skip
            print(f"  {'tree':<9}{'batch':>6}{'CPU ms/episode':>16}{'wall s':>9}{'peak MiB':>10}")
            for (name, size), runs in sorted(figures.items(), key=lambda kv: kv[0][1]):
                cpu = statistics.median(r["cpu"] for r in runs) / args.runs * 1e3
                wall = statistics.median(r["wall"] for r in runs)
                rss = statistics.median(r["rss"] for r in runs)
                print(f"  {name:<9}{size:>6}{cpu:>16,.0f}{wall:>9.1f}{rss:>10,.0f}")
            if args.baseline:
                a = Path(tmp) / f"{family}-this-{sizes[0]}-0"
                b = Path(tmp) / f"{family}-baseline-{sizes[0]}-0"
                print(f"  runs tables of the two trees (batch {sizes[0]}): {same_rows(a, b)}")
            a, b = (Path(tmp) / f"{family}-this-{n}-0" for n in (sizes[0], sizes[-1]))
            print(f"  runs tables of batches {sizes[0]} and {sizes[-1]}: {same_rows(a, b)}")
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
