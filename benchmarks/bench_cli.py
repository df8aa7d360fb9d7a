"""Where the time of ``mecanav run SCENARIO`` goes: the whole process, and its parts.

Run: ``python benchmarks/bench_cli.py [--repeats 5] [--with-none] [--scenario FILE.toml]``

Prints, as medians over ``--repeats`` fresh processes (interleaved: one of each kind per
repeat):

* the wall and CPU time of the whole ``mecanav run SCENARIO --out DIR`` process with its
  default plots (all), and with ``--plots none`` when ``--with-none`` is given;
* the same work done piece by piece in a fresh process, each piece timed: interpreter start,
  imports (what ``mecanav run`` imports before it starts working), reading the scenario, loading
  the compiled kernels (numba's import and its disk cache), the main run, the obstacle-free
  twin, the summary, the data files (summary.json, trace.csv, sonar.csv, tracks.csv) and the
  plots (matplotlib's import included);
* the first-call compile time of the kernels, with an empty numba cache, once.

The kernels' cache is warmed (``mecanav warmup``) before anything is timed.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MECANAV = [sys.executable, "-m", "mecanav.cli"]
PARTS = (
    "interpreter",
    "imports",
    "scenario",
    "kernels",
    "main run",
    "twin",
    "summary",
    "files",
    "plots",
)


class _Stopwatch:
    """Wall and CPU seconds of consecutive pieces of work."""

    def __init__(self) -> None:
        self.times: dict[str, list[float]] = {}
        self._start = (time.perf_counter(), time.process_time())

    def lap(self, name: str) -> None:
        now = (time.perf_counter(), time.process_time())
        self.times[name] = [now[0] - self._start[0], now[1] - self._start[1]]
        self._start = now


def child(scenario: str) -> dict[str, list[float]]:
    """The pieces of ``mecanav run`` one after the other, each timed ([wall, CPU] seconds)."""
    sw = _Stopwatch()
    import mecanav.cli  # noqa: F401
    from mecanav.runner import data_writers, full_summary, plot_writer, simulate, write_outputs
    from mecanav.scenario.build import obstacle_free_twin
    from mecanav.scenario.config import load_scenario

    sw.lap("imports")
    sc = load_scenario(scenario)
    sw.lap("scenario")
    from mecanav.warmup import warm_all

    warm_all()
    sw.lap("kernels")
    rec = simulate(sc)
    sw.lap("main run")
    twin = simulate(obstacle_free_twin(sc)) if sc.obstacles else None
    sw.lap("twin")
    summary = full_summary(rec, twin)
    sw.lap("summary")
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        write_outputs(Path(tmp) / "data", data_writers(rec, summary))
        sw.lap("files")
        write_outputs(Path(tmp) / "plots", [plot_writer(rec, sc.name)])
        sw.lap("plots")
    return sw.times


def _timed(cmd: list[str], env: dict[str, str] | None = None) -> list[float]:
    """[wall, CPU] seconds of a command in a fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-300:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return [wall, cpu]


def breakdown(scenario: str) -> dict[str, list[float]]:
    """:func:`child` in a fresh process, plus the bare interpreter start-up."""
    start = _timed([sys.executable, "-c", "pass"])
    proc = subprocess.run(
        [sys.executable, __file__, "--child", scenario],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    return {"interpreter": start} | json.loads(proc.stdout.strip().splitlines()[-1])


def cold_compile() -> str:
    """``mecanav warmup`` with an empty numba cache: the first-call compile times."""
    with tempfile.TemporaryDirectory(prefix="numba-cold-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        t = time.perf_counter()
        out = subprocess.run(
            [*MECANAV, "warmup"], capture_output=True, text=True, env=env, check=True
        ).stdout
        wall = time.perf_counter() - t
    return out.rstrip() + f"\n(whole process {wall:.2f} s)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh processes per figure (median)")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_example1.toml"))
    ap.add_argument("--with-none", action="store_true", help="also time --plots none")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child)))
        return
    subprocess.run([*MECANAV, "warmup"], capture_output=True, check=True)
    whole: dict[str, list[list[float]]] = {"all": [], "none": []}
    parts: list[dict[str, list[float]]] = []
    with tempfile.TemporaryDirectory(prefix="bench-cli-out-") as tmp:
        kinds = ("all", "none") if args.with_none else ("all",)
        for r in range(args.repeats):
            for plots in kinds:
                out = Path(tmp) / f"{plots}{r}"
                cmd = [*MECANAV, "run", args.scenario, "--out", str(out), "--plots", plots]
                whole[plots].append(_timed(cmd))
            parts.append(breakdown(args.scenario))
            print(
                f"  repeat {r + 1}/{args.repeats}: whole {whole['all'][-1][0]:.2f} s",
                file=sys.stderr,
                flush=True,
            )
    name = Path(args.scenario).name
    print(f"mecanav run {name}: medians of {args.repeats} fresh processes, interleaved")
    print(f"{'':<38}{'wall s':>8}{'CPU s':>8}")
    for plots, label in (("all", "default plots (all)"), ("none", "--plots none")):
        if not whole[plots]:
            continue
        wall = statistics.median(x[0] for x in whole[plots])
        cpu = statistics.median(x[1] for x in whole[plots])
        print(f"  whole process, {label:<22}{wall:>8.2f}{cpu:>8.2f}")
    med = {p: [statistics.median(x[p][i] for x in parts) for i in (0, 1)] for p in PARTS}
    total = [sum(m[i] for m in med.values()) for i in (0, 1)]
    print(
        f"\nThe same work piece by piece in a fresh process (sum {total[0]:.2f} s wall, "
        f"{total[1]:.2f} s CPU):"
    )
    for p in PARTS:
        w, c = med[p]
        print(f"  {p:<12}{w:>7.3f} s wall {100 * w / total[0]:>5.1f} %{c:>8.3f} s CPU")
    print("\nFirst call with an empty numba cache (mecanav warmup):")
    print("  " + cold_compile().replace("\n", "\n  "))


if __name__ == "__main__":
    main()
