"""A wall-clock timeline of one ``mecanav run SCENARIO`` process and its forked children.

Run: ``python benchmarks/cli_timeline.py [--runs 3] [--scenario FILE.toml] [--plots all]``
(``PYTHONPATH=OTHER/src`` times another checkout's command the same way.)

Each run starts a fresh process that wraps the command's phases with time stamps
(``time.perf_counter``, the system's monotonic clock, the same in every process) and then runs
the command as ``python -m mecanav`` does (:func:`mecanav.entry.main`). The wrapping is done
here, by replacing module attributes before the command looks them up, so the command's code
is the one measured; the forked children inherit the wrappers and stamp too. Printed per run:
each phase's start and end [ms after the launch of the process] and the process that did it
(parent, twin child, plot worker 1, plot worker 2), and the kernels loaded from numba's
cache with their load times. The command's files are compared with the first run's (the
same bytes, ``summary.json`` but its wall time).

The kernels' cache is warmed (``mecanav warmup``) before the first run.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
_FD: list[int] = []


def stamp(label: str, kind: str = "at") -> None:
    """Write one event (monotonic time, pid, kind, label) to the timeline file."""
    line = json.dumps([time.perf_counter(), os.getpid(), kind, label]) + "\n"
    os.write(_FD[0], line.encode())


def _span(label: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(fn)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        stamp(label, "begin")
        try:
            return fn(*args, **kwargs)
        finally:
            stamp(label, "end")

    return wrapped


def _wrap(module: Any, name: str, label: str) -> None:
    setattr(module, name, _span(label, getattr(module, name)))


def _install() -> None:
    """Wrap the command's phases (module attributes looked up at call time)."""
    import mecanav.cli as cli

    stamp("imports of mecanav.cli", "end")
    import mecanav.forked as forked
    import mecanav.runner as runner
    import mecanav.viz.plot_workers as pw
    import mecanav.viz.plots as plots
    import mecanav.warmup as warmup

    _wrap(cli, "_load", "scenario")
    _wrap(pw, "start_plot_workers", "fork plot worker 1")
    _wrap(pw, "prepare", "matplotlib import + tiny figure")
    _wrap(pw, "_draw_shared", "plots (worker 1: its group + wait)")
    for name in ("path", "tracking_error", "wheels", "sonar", "estimates"):
        plots.PLOTS[name] = _span(f"plot {name}", plots.PLOTS[name])
    _wrap(runner, "run_scenario", "run_scenario")
    _wrap(runner, "run", "main run (sim.run)")
    _wrap(runner, "simulate", "twin run (simulate)")
    _wrap(runner, "full_summary", "summary")
    _wrap(runner, "write_outputs", "write_outputs (files, wait, rename)")
    _wrap(runner, "data_writers", "data writers made")
    for name in ("write_json", "write_trace_csv", "write_sonar_csv", "write_tracks_csv"):
        _wrap(runner, name, f"file {name}")
    _wrap(runner, "write_run_json", "file write_run_json")
    _wrap(pw.PlotWorkers, "write", "wait for the PNGs + write them")
    _wrap(pw.PlotWorkers, "submit", "send the recording")
    _wrap(forked, "_become_child", "child set-up")
    orig_first = warmup.first_dispatch

    def first_dispatch() -> float:
        stamp("numba import", "begin")
        # numba imported as the command's first dispatch imports it (where it has a way of its
        # own: without scipy and yaml), so that the wrapper does not change what is timed
        quiet = getattr(warmup, "_numba_import_without_extras", contextlib.nullcontext)
        with quiet():
            import numba.core.caching as caching

        stamp("numba import", "end")
        load = caching.Cache.load_overload

        def load_overload(self: Any, sig: Any, ctx: Any) -> Any:
            stamp(f"kernel {self._name.split()[1]}", "begin")
            try:
                return load(self, sig, ctx)
            finally:
                stamp(f"kernel {self._name.split()[1]}", "end")

        caching.Cache.load_overload = load_overload
        stamp("first dispatch (numba set-up)", "begin")
        try:
            return orig_first()
        finally:
            stamp("first dispatch (numba set-up)", "end")

    warmup.first_dispatch = first_dispatch
    progress = cli.RunProgress.__call__
    seen: set[str] = set()

    def call(self: Any, what: str, t_s: float, horizon_s: float) -> None:
        if what not in seen:
            seen.add(what)
            stamp(f"first tick done ({what})")
        progress(self, what, t_s, horizon_s)

    cli.RunProgress.__call__ = call  # type: ignore[method-assign]
    summary_table = cli.summary_table

    def table(*args: Any) -> Any:
        stamp("summary table made (then printed)")
        return summary_table(*args)

    cli.summary_table = table


def timed_child(path: str, argv: list[str]) -> None:
    """In the fresh process: open the timeline, wrap the phases, run the command."""
    _FD.append(os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644))
    stamp("interpreter up")
    import atexit

    atexit.register(lambda: stamp("exit functions run"))
    from mecanav import entry

    if hasattr(entry, "hold_collector"):  # as the command's entry does before its imports
        entry.hold_collector()
    if hasattr(entry, "one_blas_thread"):
        entry.one_blas_thread(["mecanav", *argv])
    _install()
    sys.argv = ["mecanav", *argv]
    from mecanav.entry import main

    main()


def _who(events: list[list[Any]]) -> dict[int, str]:
    """Each pid's role from the phases it ran."""
    pids = list(dict.fromkeys(e[1] for e in events))
    roles = {pids[0]: "parent"}
    for pid in pids[1:]:
        labels = {e[3] for e in events if e[1] == pid}
        if "twin run (simulate)" in labels:
            roles[pid] = "twin"
        elif "matplotlib import + tiny figure" in labels:
            roles[pid] = "plots 1"
        else:
            roles[pid] = "plots 2"
    return roles


def spans(events: list[list[Any]], t0: float) -> list[tuple[str, str, float, float]]:
    """(role, label, start ms, end ms) of every phase; an instant has start == end."""
    roles, open_, out = _who(events), {}, []
    for t, pid, kind, label in events:
        ms = (t - t0) * 1e3
        if kind == "begin":
            open_.setdefault((pid, label), []).append(ms)
        elif kind == "end" and open_.get((pid, label)):
            out.append((roles[pid], label, open_[(pid, label)].pop(), ms))
        elif kind == "end":  # a phase begun at the launch
            out.append((roles[pid], label, 0.0, ms))
        else:
            out.append((roles[pid], label, ms, ms))
    return sorted(out, key=lambda s: (s[2], s[3]))


def one_run(scenario: str, plots: str, out: Path) -> tuple[list[Any], float, float]:
    """One timed command; returns its spans, its wall time [ms] and the launch time."""
    with tempfile.NamedTemporaryFile(suffix=".jsonl", delete=False) as f:
        path = f.name
    cmd = [sys.executable, __file__, "--child", path, "--"]
    cmd += ["run", scenario, "--out", str(out), "--plots", plots]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
    wall = (time.perf_counter() - t0) * 1e3
    events = [json.loads(line) for line in Path(path).read_text().splitlines()]
    os.unlink(path)
    return spans(events, t0), wall, t0


def _same_files(a: Path, b: Path) -> bool:
    names = sorted(p.name for p in a.iterdir())
    if names != sorted(p.name for p in b.iterdir()):
        return False
    for n in names:
        x, y = (a / n).read_bytes(), (b / n).read_bytes()
        if n == "summary.json":
            x, y = (json.loads(v) for v in (x, y))
            x.pop("wall_time_s", None), y.pop("wall_time_s", None)
        if x != y:
            return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_example1.toml"))
    ap.add_argument("--plots", default="all")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args, rest = ap.parse_known_args()
    if args.child:
        timed_child(args.child, rest[1:] if rest[:1] == ["--"] else rest)
        return
    subprocess.run([sys.executable, "-m", "mecanav", "warmup"], capture_output=True, check=True)
    walls, runs = [], []
    with tempfile.TemporaryDirectory(prefix="cli-timeline-") as tmp:
        for r in range(args.runs):
            load = os.getloadavg()[0]
            out = Path(tmp) / f"run{r}"
            rows, wall, _ = one_run(args.scenario, args.plots, out)
            walls.append(wall)
            runs.append(rows)
            same = "" if r == 0 else f", files as run 1's: {_same_files(Path(tmp) / 'run0', out)}"
            print(f"\nrun {r + 1}: {wall:.0f} ms wall (load {load:.2f}{same})")
            _print_rows(rows)
    print(f"\nmedians of the {args.runs} runs (phases found in every run), wall:")
    _print_rows(_medians(runs))
    print(f"  process end{statistics.median(walls):8.0f}")


def _print_rows(rows: list[tuple[str, str, float, float]]) -> None:
    for role, label, a, b in rows:
        dur = f"{b - a:7.1f}" if b > a else "       "
        print(f"  {role:<8}{a:8.1f}{b:8.1f} {dur}  {label}")


def _medians(
    runs: list[list[tuple[str, str, float, float]]],
) -> list[tuple[str, str, float, float]]:
    """Each phase's median start and end over the runs (the first of a repeated phase)."""
    firsts = [{(r, lab): (a, b) for r, lab, a, b in reversed(rows)} for rows in runs]
    keys = [k for k in firsts[0] if all(k in f for f in firsts)]
    out = []
    for k in keys:
        a = statistics.median(f[k][0] for f in firsts)
        b = statistics.median(f[k][1] for f in firsts)
        out.append((k[0], k[1], a, b))
    return sorted(out, key=lambda s: (s[2], s[3]))


if __name__ == "__main__":
    main()
