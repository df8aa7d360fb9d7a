"""SIGINT and SIGTERM at random moments of ``mecanav run`` and ``mecanav bench``.

Run: ``python benchmarks/bench_interrupts.py [--moments 20] [--seed 0] [--command run|bench]``

``--command bench``: a small benchmark (crossing, two methods, oracle, 12 runs, batches of 3,
one worker) runs once uninterrupted, then once per moment into a fresh store, interrupted at a
moment drawn over the uninterrupted run's duration; each interrupted store must pass SQLite's
integrity check, hold no row twice and hold only rows equal to the uninterrupted run's (all but
the wall time); the last one is then resumed to the end and must hold exactly those rows.

First one uninterrupted run measures how long a short run takes (start-up, simulation,
writing). Then each of ``--moments`` runs gets SIGINT or SIGTERM (alternating) at a moment
drawn uniformly over that duration, and is checked: the exit code is 0 (finished first) or
128 + the signal (or the signal itself, when it came before Python let the command handle
it, or 1 when SIGINT came while the interpreter itself was starting, before any mecanav code);
the output folder is absent or complete; no hidden ``.mecanav-*`` folder is left; no
process of the command's session (its forked children) outlives it; no traceback from
mecanav on stderr. Prints each moment's outcome and the counts.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import sqlite3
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
    code, stderr, wall = signalled(["run", str(scenario), "--out", str(out)], sig, delay_s)
    problems = []
    if list(work.rglob(".mecanav-*")):
        problems.append("hidden temporary folder left")
    if out.exists() and not {p.name for p in out.iterdir()} >= PROMISED:
        problems.append("partial folder")
    if sig is None and code != 0:
        problems.append(f"exit {code}")
    startup = code == 1 and "init_import_site" in stderr  # the interpreter's own start-up
    if sig is not None and code not in (0, 128 + sig, -sig) and not startup:
        problems.append(f"exit {code}")
    if "Traceback" in stderr and code != -(sig or 0) and not startup:
        problems.append("traceback")
    if "\nleft: " in stderr:
        problems.append("a child process outlived the command")
    outcome = "finished" if code == 0 else ("interrupted" if code > 1 else "killed by signal")
    if startup:
        outcome = "interpreter start-up (Python exits 1 itself)"
    if problems:
        tail = " | ".join(stderr.strip().splitlines()[-3:])
        return f"BROKEN: {', '.join(problems)} (stderr: {tail})", wall
    return outcome, wall


BENCH_ARGS = [
    "bench", "--families", "crossing", "--methods", "none,priority", "--perception", "oracle",
    "--runs", "12", "--batch-size", "3", "--workers", "1", "--no-report",
    "--set", "family.length_m=3",
]  # fmt: skip


def signalled(args: list[str], sig: int | None, delay_s: float) -> tuple[int, str, float]:
    """``mecanav ARGS`` signalled with ``sig`` after ``delay_s`` (None: not signalled):
    (exit code, stderr, wall time [s]). The command runs in a session of its own; a process
    of that session still there once it has exited is reported on stderr as ``left: PIDS``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mecanav", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    if sig is not None:
        time.sleep(delay_s)
        proc.send_signal(sig)
    _, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    left = session_processes(proc.pid)
    if left:
        stderr += f"\nleft: {' '.join(map(str, left))}"
    return proc.returncode, stderr, wall


def session_processes(session: int) -> list[int]:
    """Live processes (not zombies) of a session (Linux; elsewhere none are seen)."""
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def bench_call(out: Path, sig: int | None, delay_s: float) -> tuple[int, str, float]:
    """``mecanav bench`` into ``out``, signalled after ``delay_s``: (exit code, stderr, wall)."""
    return signalled([*BENCH_ARGS, "--out", str(out)], sig, delay_s)


def store_problems(out: Path) -> tuple[list[str], int]:
    """Integrity of ``out``'s store: (problems, rows)."""
    path = out / "results.sqlite"
    if not path.exists():
        return [], 0
    with sqlite3.connect(path) as db:
        problems = [] if db.execute("PRAGMA integrity_check").fetchone()[0] == "ok" else ["corrupt"]
        cols = [r[1] for r in db.execute("PRAGMA table_info(runs)") if r[5] > 0]
        key = ", ".join(cols)
        n = db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        distinct = db.execute(f"SELECT COUNT(*) FROM (SELECT DISTINCT {key} FROM runs)").fetchone()
        if distinct[0] != n:
            problems.append("duplicated rows")
    return problems, n


def bench_rows(out: Path) -> list[dict]:
    """The store's rows, comparable between computations."""
    from mecanav.bench.store import Store, comparable

    with Store(out / "results.sqlite", create=False) as store:
        return sorted(comparable(store.rows()), key=lambda r: sorted(map(str, r.items())))


def main_bench(moments: int, rng: np.random.Generator) -> None:
    """Interrupt fresh benchmarks at random moments; check each store, then resume the last."""
    with tempfile.TemporaryDirectory() as root:
        ref = Path(root) / "ref"
        code, _, full = bench_call(ref, None, 0.0)
        _, expected = store_problems(ref)
        reference = bench_rows(ref)
        print(f"uninterrupted bench: exit {code}, {expected} rows, {full:.2f} s")
        broken = 0
        for i in range(moments):
            out = Path(root) / f"m{i}"
            sig = signal.SIGINT if i % 2 == 0 else signal.SIGTERM
            delay = float(rng.uniform(0.0, full))
            code, stderr, _ = bench_call(out, sig, delay)
            problems, n = store_problems(out)
            startup = code == 1 and "init_import_site" in stderr
            if code not in (0, 128 + sig, -sig) and not startup:
                problems.append(f"exit {code}")
            if "Traceback" in stderr and code != -sig and not startup:
                problems.append("traceback")
            if n and not problems and any(r not in reference for r in bench_rows(out)):
                problems.append("rows differ from the uninterrupted run's")
            broken += bool(problems)
            state = f"BROKEN: {', '.join(problems)}" if problems else "ok"
            print(f"  {sig.name:7s} at {delay:6.2f} s: exit {code}, {n} rows stored, {state}")
            if i < moments - 1:
                shutil.rmtree(out, ignore_errors=True)
        code, _, _ = bench_call(out, None, 0.0)
        problems, n = store_problems(out)
        same = not problems and bench_rows(out) == reference
        print(f"last one resumed: exit {code}, {n} of {expected} rows, identical rows: {same}")
        print(f"corrupt, duplicated or broken: {broken + (not same)} of {moments + 1} checks")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moments", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--command", choices=("run", "bench"), default="run")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    if args.command == "bench":
        main_bench(args.moments, rng)
        return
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
