"""Run a scenario end to end and write its files: the library face of ``mecanav run``."""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mecanav.metrics.encounters import encounters, extra_totals, mode_time
from mecanav.metrics.run_metrics import summarize
from mecanav.scenario.build import build_batch, obstacle_free_twin
from mecanav.scenario.config import Scenario
from mecanav.sim.export import (
    write_run_json,
    write_sonar_csv,
    write_trace_csv,
    write_tracks_csv,
)
from mecanav.sim.recording import Recording
from mecanav.sim.simulator import run


@dataclass
class RunResult:
    """A finished single-world run: its recording, summary and the files written."""

    recording: Recording
    summary: dict[str, Any]
    files: list[Path]
    twin: Recording | None = None


def simulate(scenario: Scenario) -> Recording:
    """Simulate one scenario (N = 1) and return world 0's recording, cut at arrival."""
    return run(build_batch([scenario]), scenario.simulation).world(0)


def write_outputs(out_dir: Path, writers: list[Callable[[Path], Any]]) -> list[Path]:
    """Run each writer into a fresh temporary folder, then move its files into ``out_dir``.

    Nothing lands in ``out_dir`` unless every writer succeeded.
    """
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".mecanav-", dir=out_dir.parent))
    try:
        for writer in writers:
            writer(tmp)
        out_dir.mkdir(parents=True, exist_ok=True)
        files = []
        for item in sorted(tmp.rglob("*")):
            if item.is_file():
                dest = out_dir / item.relative_to(tmp)
                dest.parent.mkdir(parents=True, exist_ok=True)
                item.replace(dest)
                files.append(dest)
        return files
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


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
    return summary


def run_scenario(
    scenario: Scenario,
    out_dir: Path | None,
    twin: bool = True,
    plots: Sequence[str] | None = None,
) -> RunResult:
    """Simulate ``scenario`` (and its obstacle-free twin when it has obstacles and ``twin``);
    if ``out_dir`` is given, write summary, traces and the plots named in ``plots`` there
    (None: every standard plot; see ``mecanav.viz.plots.PLOTS``)."""
    rec = simulate(scenario)
    twin_rec = simulate(obstacle_free_twin(scenario)) if twin and scenario.obstacles else None
    summary = full_summary(rec, twin_rec)
    files: list[Path] = []
    if out_dir is not None:
        files = write_outputs(out_dir, run_writers(rec, summary, scenario.name, plots))
    return RunResult(rec, summary, files, twin_rec)


def data_writers(rec: Recording, summary: dict[str, Any]) -> list[Callable[[Path], Any]]:
    """The writers of one run's data files (summary, traces) into a folder."""
    return [
        lambda d: write_json(d / "summary.json", summary),
        lambda d: write_trace_csv(rec, d / "trace.csv"),
        lambda d: write_sonar_csv(rec, d / "sonar.csv"),
        lambda d: write_tracks_csv(rec, d / "tracks.csv"),
        lambda d: write_run_json(rec, d / "run.json"),
    ]


def plot_writer(
    rec: Recording, name: str, plots: Sequence[str] | None = None
) -> Callable[[Path], Any]:
    """The writer of the plots named in ``plots`` (None: all); matplotlib loads only if any."""

    def write(d: Path) -> list[Path]:
        if plots is not None and not plots:
            return []
        from mecanav.viz.plots import plot_run

        return plot_run(rec, d, name, plots)

    return write


def run_writers(
    rec: Recording, summary: dict[str, Any], name: str, plots: Sequence[str] | None = None
) -> list[Callable[[Path], Any]]:
    """The writers of one run's files (summary, traces, the plots asked for) into a folder."""
    return [*data_writers(rec, summary), plot_writer(rec, name, plots)]
