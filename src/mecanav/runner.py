"""Run a scenario end to end and write its files: the library face of ``mecanav run``."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mecanav import interrupts
from mecanav.metrics.encounters import encounters, extra_totals, mode_time
from mecanav.metrics.faults import fault_summary
from mecanav.metrics.run_metrics import summarize
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import Scenario
from mecanav.sim.export import write_sonar_csv, write_trace_csv, write_tracks_csv
from mecanav.sim.recording import Recording
from mecanav.sim.simulator import run
from mecanav.viz.plots import plot_run


@dataclass
class RunResult:
    """A finished single-world run: its recording, summary and the files written."""

    recording: Recording
    summary: dict[str, Any]
    files: list[Path]
    twin: Recording | None = None


Progress = Callable[[str, float, float], None]
"""Progress of a run: called with (what is being simulated, t [s], horizon [s])."""


def simulate(
    scenario: Scenario, progress: Callable[[float, float], None] | None = None
) -> Recording:
    """Simulate one scenario (N = 1) and return world 0's recording, cut at arrival."""
    return run(build_batch([scenario]), scenario.simulation, progress=progress).world(0)


class OutputError(ValueError):
    """An output folder cannot be written: ``cannot write DIR: reason`` (the user's to fix)."""


FOLDER_NAME_CHARS = 100
"""Longest folder name made from a scenario name."""


def folder_name(name: str) -> str:
    """A scenario name as one folder name: never a path.

    Letters, digits, ``.``, ``-`` and ``_`` are kept; every other run of characters (``/``,
    spaces, ...) becomes one ``_``; leading dots are dropped (no hidden folder, no ``..``);
    the result is cut to FOLDER_NAME_CHARS characters, and is ``run`` when nothing is left.
    """
    out = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".")[:FOLDER_NAME_CHARS]
    return out if out.strip("_") else "run"


def default_out_dir(name: str, suffix: str = "") -> Path:
    """``runs/<folder name><suffix>`` of a scenario name."""
    return Path("runs") / f"{folder_name(name)}{suffix}"


def _reason(exc: OSError) -> str:
    return (exc.strerror or str(exc)).lower()


def _probe(folder: Path) -> None:
    """Create and remove an empty hidden folder in ``folder`` (OSError if that fails)."""
    with interrupts.deferred():
        os.rmdir(tempfile.mkdtemp(prefix=".mecanav-probe-", dir=folder))


def check_out_dir(out_dir: Path) -> None:
    """Check, before any work, that ``out_dir`` can be created or written into.

    Raises:
        OutputError: "cannot write DIR: reason" for an existing file, a path below a file, or a
            folder that cannot be written (permissions, read-only file system, disk full).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"cannot write {out_dir}: it is an existing file")
    ancestor = out_dir if out_dir.exists() else out_dir.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"cannot write {out_dir}: {ancestor} is a file")
    try:
        _probe(ancestor)
        if ancestor == out_dir and out_dir.parent != out_dir:
            _probe(out_dir.parent)  # where the temporary folder goes
    except OSError as exc:
        raise OutputError(f"cannot write {out_dir}: {_reason(exc)}") from exc


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _commit(tmp: Path, out_dir: Path) -> list[Path]:
    """Move the finished files of ``tmp`` into ``out_dir`` (a rename when it does not exist)."""
    if not out_dir.exists():
        os.chmod(tmp, 0o777 & ~_umask())
        os.rename(tmp, out_dir)
        return sorted(p for p in out_dir.rglob("*") if p.is_file())
    files = []
    for item in sorted(tmp.rglob("*")):
        if item.is_file():
            dest = out_dir / item.relative_to(tmp)
            dest.parent.mkdir(parents=True, exist_ok=True)
            item.replace(dest)
            files.append(dest)
    return files


def write_outputs(out_dir: Path, writers: list[Callable[[Path], Any]]) -> list[Path]:
    """Run each writer into a fresh temporary folder, then move its files into ``out_dir``.

    The folder appears complete or not at all: the writers fill a hidden temporary sibling
    folder, which then becomes ``out_dir`` in one rename (or, when ``out_dir`` already
    exists, has its files moved in with SIGINT and SIGTERM held back). A failing writer, a
    full disk or a signal removes the temporary folder.

    Raises:
        OutputError: when the folder cannot be written (the OSError's reason in one line).
    """
    out_dir = Path(out_dir)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        with interrupts.deferred():
            tmp = Path(tempfile.mkdtemp(prefix=".mecanav-", dir=out_dir.parent))
            interrupts.track(tmp)
    except OSError as exc:
        raise OutputError(f"cannot write {out_dir}: {_reason(exc)}") from exc
    try:
        for writer in writers:
            writer(tmp)
        interrupts.check()
        with interrupts.deferred():
            return _commit(tmp, out_dir)
    except OSError as exc:
        raise OutputError(f"cannot write {out_dir}: {_reason(exc)}") from exc
    finally:
        with interrupts.deferred():
            shutil.rmtree(tmp, ignore_errors=True)
            interrupts.untrack(tmp)


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON."""
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def full_summary(rec: Recording, twin: Recording | None) -> dict[str, Any]:
    """summary.json of a run: its metrics, plus extra length/time against its obstacle-free twin."""
    summary = summarize(rec)
    twin_summary = summarize(twin) if twin is not None else None
    summary |= extra_totals(summary, twin_summary)
    summary["encounters"] = (
        encounters(rec, twin) if twin is not None and "mode" in rec.channels else []
    )
    summary["mode_time_s"] = mode_time(rec)
    summary |= fault_summary(rec)
    return summary


def run_scenario(
    scenario: Scenario, out_dir: Path | None, twin: bool = True, progress: Progress | None = None
) -> RunResult:
    """Simulate ``scenario`` (and its obstacle-free twin when it has obstacles and ``twin``);
    if ``out_dir`` is given, write summary, traces and plots there.

    Raises:
        OutputError: if ``out_dir`` cannot be written.
        DivergenceError: if the simulation's state stops being finite.
    """

    def report(what: str) -> Callable[[float, float], None] | None:
        return None if progress is None else (lambda t, h: progress(what, t, h))

    rec = simulate(scenario, report("simulating"))
    twin_rec = None
    if twin and scenario.obstacles:
        twin_rec = simulate(
            scenario.without_obstacles(), report("simulating the obstacle-free twin")
        )
    summary = full_summary(rec, twin_rec)
    files: list[Path] = []
    if out_dir is not None:
        files = write_outputs(out_dir, run_writers(rec, summary, scenario.name))
    return RunResult(rec, summary, files, twin_rec)


def run_writers(rec: Recording, summary: dict[str, Any], name: str) -> list[Callable[[Path], Any]]:
    """The writers of one run's files (summary, traces, plots) into a folder."""
    return [
        lambda d: write_json(d / "summary.json", summary),
        lambda d: write_trace_csv(rec, d / "trace.csv"),
        lambda d: write_sonar_csv(rec, d / "sonar.csv"),
        lambda d: write_tracks_csv(rec, d / "tracks.csv"),
        lambda d: plot_run(rec, d, name),
    ]
