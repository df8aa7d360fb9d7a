"""Where the time of ``mecanav run SCENARIO`` goes: the whole process, and its parts.

Run: ``python benchmarks/bench_cli.py [--repeats 5] [--with-none] [--scenario FILE.toml]
[--baseline OTHER/src] [--no-cold] [--no-parts]``

Prints, as medians over ``--repeats`` fresh processes (interleaved: one of each kind per
repeat), with the machine's load average before and after:

* the wall and CPU time (the process and every child it waited for) of the whole
  ``mecanav run SCENARIO --out DIR`` process with its default plots (all), and with
  ``--plots none`` when ``--with-none`` is given; with ``--baseline``, the same of another
  checkout's sources (its ``src`` folder, first on the path), interleaved with these; and
  each run's wall time in order (the load moves from one to the next);
* the same work piece by piece in a fresh process, each piece timed, done two ways: in turn
  in one process ("serial": the twin and the plots are simulated and drawn by the process
  itself, matplotlib's import included in the plots), and as the command does it ("forked":
  the plot workers are forked first and load matplotlib, the twin runs in a forked child
  beside the main run (forked once every kernel is loaded, here before the main run, in the
  command after its first tick), the plots are drawn by the workers while the data files are
  written; the ``twin`` and ``plots`` pieces are then the parent's wait for them, and the
  children's CPU time is printed apart; ``--no-parts`` skips this). The pieces: interpreter
  start, imports (what ``mecanav run`` imports before it starts working), reading the
  scenario, forking the plot workers,
  loading the compiled kernels (numba's import and first dispatch, then every kernel from the
  disk cache), the main run, the obstacle-free twin, the summary, the data files
  (summary.json, trace.csv, sonar.csv, tracks.csv, run.json) and the plots;
* the first-call compile time of the kernels, with an empty numba cache, once (unless
  ``--no-cold``).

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
MECANAV = [sys.executable, "-m", "mecanav"]
"""The command as the ``mecanav`` script runs it (:func:`mecanav.entry.main`)."""
PARTS = (
    "interpreter",
    "imports",
    "scenario",
    "workers",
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


def child(scenario: str, forked: bool) -> dict[str, list[float]]:
    """The pieces of ``mecanav run`` one after the other, each timed ([wall, CPU] seconds);
    ``forked``: as the command does them (plot workers, the twin beside the main run)."""
    sw = _Stopwatch()
    import mecanav.cli  # noqa: F401
    from mecanav.forked import Forked
    from mecanav.runner import data_writers, full_summary, plot_writer, simulate, write_outputs
    from mecanav.scenario.build import obstacle_free_twin
    from mecanav.scenario.config import load_scenario

    sw.lap("imports")
    sc = load_scenario(scenario)
    sw.lap("scenario")
    from mecanav.viz.plot_workers import PlotWorkers
    from mecanav.viz.plots import PLOTS

    workers = PlotWorkers() if forked else None
    sw.lap("workers")
    from mecanav.warmup import KERNELS, first_dispatch

    first_dispatch()
    for warm in KERNELS.values():
        warm()
    sw.lap("kernels")
    twin_sc = obstacle_free_twin(sc) if sc.obstacles else None
    if forked and twin_sc is not None:
        with Forked(job=lambda: simulate(twin_sc)) as twin_child:
            rec = simulate(sc)
            sw.lap("main run")
            twin = twin_child.result()
    else:
        rec = simulate(sc)
        sw.lap("main run")
        twin = simulate(twin_sc) if twin_sc is not None else None
    sw.lap("twin")
    summary = full_summary(rec, twin)
    sw.lap("summary")
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        if workers is not None:
            workers.submit(rec, sc.name, tuple(PLOTS))
        write_outputs(Path(tmp) / "data", data_writers(rec, summary))
        sw.lap("files")
        if workers is not None:
            write_outputs(Path(tmp) / "plots", [workers.write])
        else:
            write_outputs(Path(tmp) / "plots", [plot_writer(rec, sc.name)])
        sw.lap("plots")
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    sw.times["children CPU"] = [0.0, children.ru_utime + children.ru_stime]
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


def breakdown(scenario: str, forked: bool) -> dict[str, list[float]]:
    """:func:`child` in a fresh process, plus the bare interpreter start-up."""
    start = _timed([sys.executable, "-c", "pass"])
    proc = subprocess.run(
        [sys.executable, __file__, "--child", scenario, *(["--forked"] if forked else [])],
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


def _env(src: str | None) -> dict[str, str] | None:
    """The environment of a command run with ``src`` first on the path (None: as is)."""
    if src is None:
        return None
    return dict(os.environ, PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))


Parts = dict[str, list[float]]


def _measure(
    args: argparse.Namespace,
) -> tuple[dict[str, list[list[float]]], dict[str, list[Parts]]]:
    """Whole-process [wall, CPU] of each kind and the breakdowns of each way, interleaved."""
    kinds = [("all", None), *([("none", None)] if args.with_none else [])]
    if args.baseline:
        kinds += [("baseline all", args.baseline)]
        kinds += [("baseline none", args.baseline)] if args.with_none else []
    whole: dict[str, list[list[float]]] = {k: [] for k, _ in kinds}
    parts: dict[str, list[Parts]] = {"serial": [], "forked": []}
    with tempfile.TemporaryDirectory(prefix="bench-cli-out-") as tmp:
        for r in range(args.repeats):
            for kind, src in kinds:
                out = Path(tmp) / f"{kind.replace(' ', '_')}{r}"
                plots = kind.split()[-1]
                cmd = [*MECANAV, "run", args.scenario, "--out", str(out), "--plots", plots]
                whole[kind].append(_timed(cmd, _env(src)))
            if not args.no_parts:
                for way, runs in parts.items():
                    runs.append(breakdown(args.scenario, way == "forked"))
            walls = ", ".join(f"{k} {v[-1][0]:.2f}" for k, v in whole.items())
            print(f"  repeat {r + 1}/{args.repeats}: wall s {walls}", file=sys.stderr, flush=True)
    return whole, parts


def _print_whole(whole: dict[str, list[list[float]]]) -> None:
    print(f"{'':<48}{'wall s':>8}{'CPU s':>8}   wall s of each run, in order")
    for kind, runs in whole.items():
        wall = statistics.median(x[0] for x in runs)
        cpu = statistics.median(x[1] for x in runs)
        who = "baseline" if kind.startswith("baseline") else "this checkout"
        label = "default plots (all)" if kind.endswith("all") else "--plots none"
        each = " ".join(f"{x[0]:.2f}" for x in runs)
        print(f"  whole process, {who}, {label:<{31 - len(who)}}{wall:>8.2f}{cpu:>8.2f}   {each}")


def _print_parts(parts: dict[str, list[Parts]]) -> None:
    med = {
        way: {p: [statistics.median(x[p][i] for x in runs) for i in (0, 1)] for p in PARTS}
        for way, runs in parts.items()
    }
    total = {way: [sum(m[i] for m in med[way].values()) for i in (0, 1)] for way in med}
    kids = statistics.median(x["children CPU"][1] for x in parts["forked"])
    print(
        f"\nThe same work piece by piece in a fresh process (serial: sum {total['serial'][0]:.2f} s"
        f" wall, {total['serial'][1]:.2f} s CPU; forked: the parent's {total['forked'][0]:.2f} s"
        f" wall, {total['forked'][1]:.2f} s CPU, its children's {kids:.2f} s CPU):"
    )
    print(f"  {'':<12}{'serial wall':>12}{'CPU':>8}{'forked wall':>13}{'CPU':>8}")
    for p in PARTS:
        (sw, sc), (fw, fc) = med["serial"][p], med["forked"][p]
        print(f"  {p:<12}{sw:>10.3f} s{sc:>8.3f}{fw:>11.3f} s{fc:>8.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh processes per figure (median)")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_example1.toml"))
    ap.add_argument("--with-none", action="store_true", help="also time --plots none")
    ap.add_argument("--baseline", help="another checkout's src folder, timed interleaved")
    ap.add_argument("--no-cold", action="store_true", help="skip the empty-cache compile time")
    ap.add_argument(
        "--no-parts", action="store_true", help="time the whole processes only (no breakdown)"
    )
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--forked", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.forked)))
        return
    subprocess.run([*MECANAV, "warmup"], capture_output=True, check=True)
    if args.baseline:
        subprocess.run(
            [*MECANAV, "warmup"], capture_output=True, check=True, env=_env(args.baseline)
        )
    load0 = os.getloadavg()
    whole, parts = _measure(args)
    load1 = os.getloadavg()
    name = Path(args.scenario).name
    print(f"mecanav run {name}: medians of {args.repeats} fresh processes, interleaved")
    print(
        f"load average (1, 5, 15 min) before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; {os.cpu_count()} CPUs"
    )
    _print_whole(whole)
    if not args.no_parts:
        _print_parts(parts)
    if not args.no_cold:
        print("\nFirst call with an empty numba cache (mecanav warmup):")
        print("  " + cold_compile().replace("\n", "\n  "))


if __name__ == "__main__":
    main()
