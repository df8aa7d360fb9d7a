"""SIGINT and SIGTERM at random moments of ``mecanav run``: never a partial run folder.

Run: ``python benchmarks/bench_interrupts.py [--moments 20] [--seed 0]``

First one uninterrupted run measures how long a short run takes (start-up, simulation,
writing). Then each of ``--moments`` runs gets SIGINT or SIGTERM (alternating) at a moment
drawn uniformly over that duration, and is checked: the exit code is 0 (finished first) or
128 + the signal (or the signal itself, when it came before Python let the command handle
it, or 1 when SIGINT came while the interpreter itself was starting, before any mecanav code);
the output folder is absent or complete; no hidden ``.mecanav-*`` folder is left; no
traceback from mecanav on stderr. Prints each moment's outcome and the counts.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCENARIO = """
name = "interrupt"
[simulation]
duration_s = 4.0
[path]
shape = "polyline"
points_m = [[0, 0], [1.0, 0]]
speed_m_s = 0.3
[[obstacles]]
radius_m = 0.15
position_m = [0.6, 0.8]
velocity_m_s = [0.0, -0.1]
"""
PROMISED = {"summary.json", "trace.csv", "path.png", "tracking_error.png", "wheels.png"}


def one_run(work: Path, sig: int | None, delay_s: float) -> tuple[str, float]:
    """Outcome of one run signalled after ``delay_s`` (None: not signalled) and its wall time."""
    scenario, out = work / "s.toml", work / "out"
    scenario.write_text(SCENARIO)
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mecanav", "run", str(scenario), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    if sig is not None:
        time.sleep(delay_s)
        proc.send_signal(sig)
    _, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    problems = []
    if list(work.rglob(".mecanav-*")):
        problems.append("hidden temporary folder left")
    if out.exists() and not {p.name for p in out.iterdir()} >= PROMISED:
        problems.append("partial folder")
    code = proc.returncode
    if sig is None and code != 0:
        problems.append(f"exit {code}")
    startup = code == 1 and "init_import_site" in stderr  # the interpreter's own start-up
    if sig is not None and code not in (0, 128 + sig, -sig) and not startup:
        problems.append(f"exit {code}")
    if "Traceback" in stderr and code != -(sig or 0) and not startup:
        problems.append("traceback")
    outcome = "finished" if code == 0 else ("interrupted" if code > 1 else "killed by signal")
    if startup:
        outcome = "interpreter start-up (Python exits 1 itself)"
    if problems:
        tail = " | ".join(stderr.strip().splitlines()[-3:])
        return f"BROKEN: {', '.join(problems)} (stderr: {tail})", wall
    return outcome, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moments", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    counts: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as root:
        work = Path(root) / "ref"
        work.mkdir()
        outcome, full = one_run(work, None, 0.0)
        print(f"uninterrupted run: {outcome}, {full:.2f} s")
        for i in range(args.moments):
            work = Path(root) / f"m{i}"
            work.mkdir()
            sig = signal.SIGINT if i % 2 == 0 else signal.SIGTERM
            delay = float(rng.uniform(0.0, full))
            outcome, wall = one_run(work, sig, delay)
            counts[outcome] = counts.get(outcome, 0) + 1
            print(f"  {sig.name:7s} at {delay:6.2f} s: {outcome} ({wall:.2f} s)")
            shutil.rmtree(work)
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    broken = sum(v for k, v in counts.items() if k.startswith("BROKEN"))
    print(f"partial or broken: {broken} of {args.moments}")


if __name__ == "__main__":
    main()
