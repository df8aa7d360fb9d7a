"""Run a scenario end to end and write its files: the library face of ``mecanav run``.

The output folder's safety (names as labels, checks before work, atomic folders) is in
:mod:`mecanav.outputs`; ``OutputError``, ``write_outputs`` and ``write_json`` are re-exported
here.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mecanav import forked
from mecanav.metrics.encounters import encounters, extra_totals, mode_time
from mecanav.metrics.faults import fault_summary
from mecanav.metrics.run_metrics import summarize
from mecanav.outputs import OutputError, write_json, write_outputs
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

if TYPE_CHECKING:
    from mecanav.viz.plot_workers import PlotWorkers

__all__ = [
    "OutputError",
    "RunResult",
    "full_summary",
    "run_scenario",
    "simulate",
    "write_json",
    "write_outputs",
]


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


def _simulate_with_twin(
    scenario: Scenario,
    twin: bool,
    report: Callable[[str], Any],
    beside: bool,
    main_done: Callable[[Recording], Any] | None = None,
) -> tuple[Recording, Recording | None]:
    """The run of ``scenario`` and of its obstacle-free twin (None when it has no obstacles
    or ``twin`` is false); with ``beside`` (the command's way), numba is imported and set up
    first, without what the kernels do not need (:func:`mecanav.warmup.first_dispatch`), and
    the twin runs in a child forked after the main run's first tick
    (:func:`_twin_after_first_tick`). ``main_done`` is called with the main run's recording
    as soon as it is made, before the twin's."""
    twin = twin and bool(scenario.obstacles)
    if beside and scenario.simulation.kernels == "compiled":
        from mecanav.warmup import first_dispatch

        first_dispatch()  # numba's import and set-up, without what the run does not need
    batch = build_batch([scenario])
    progress = report("simulating")
    children: list[forked.Forked | None] = []
    if twin and beside and forked.available():
        progress = _twin_after_first_tick(obstacle_free_twin(scenario), progress, children)
    try:
        rec = run(batch, scenario.simulation, progress=progress).world(0)
        if main_done is not None:
            main_done(rec)
        if children and children[0] is not None:
            return rec, children[0].result()
    finally:
        for child in children:
            if child is not None:
                child.close()
    if not twin:
        return rec, None
    return rec, simulate(obstacle_free_twin(scenario), report("simulating the obstacle-free twin"))


def _twin_after_first_tick(
    twin_sc: Scenario,
    progress: Callable[[float, float], None] | None,
    children: list[forked.Forked | None],
) -> Callable[[float, float], None]:
    """A progress callback that reports to ``progress``, then, after the main run's first
    tick, forks the child simulating ``twin_sc`` (appended to ``children``; None when no
    process is to be had).

    By then the main run has loaded every kernel it calls, those of the twin among them, so
    the child loads none of its own; until then the second core is left to the plot worker,
    which loads matplotlib."""

    def tick(t_s: float, horizon_s: float) -> None:
        if progress is not None:
            progress(t_s, horizon_s)
        if not children:
            try:
                children.append(forked.Forked(job=lambda: simulate(twin_sc)))
            except OSError:  # no process to be had: the twin runs here after
                children.append(None)

    return tick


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
    scenario: Scenario,
    out_dir: Path | None,
    twin: bool = True,
    plots: Sequence[str] | None = None,
    progress: Progress | None = None,
    workers: PlotWorkers | None = None,
    twin_beside: bool = False,
) -> RunResult:
    """Simulate ``scenario`` (and its obstacle-free twin when it has obstacles and ``twin``);
    if ``out_dir`` is given, write summary, traces and the plots named in ``plots`` there
    (None: every standard plot; see ``mecanav.viz.plots.PLOTS``).

    With ``workers`` (started by the caller, as early as it can), the plots are drawn by
    those forked processes; with ``twin_beside``, the twin is simulated in a forked child
    beside the main run (:mod:`mecanav.forked`), and numba's import and first dispatch skip
    what the kernels do not need: its BLAS probe, its scipy version check, its timers of the
    LLVM lock (:func:`mecanav.warmup.first_dispatch`; a process that compiles its own numba
    code with ``np.dot`` should leave it false). The files are the same either way.

    Raises:
        OutputError: if ``out_dir`` cannot be written.
        DivergenceError: if the simulation's state stops being finite.
    """

    def report(what: str) -> Callable[[float, float], None] | None:
        return None if progress is None else (lambda t, h: progress(what, t, h))

    submit: Callable[[Recording], Any] | None = None
    if out_dir is not None and workers is not None:  # plots begin as the main run ends
        from mecanav.viz.plots import PLOTS

        chosen = tuple(PLOTS) if plots is None else plots
        submit = functools.partial(workers.submit, name=scenario.name, plots=chosen)

    rec, twin_rec = _simulate_with_twin(scenario, twin, report, twin_beside, submit)
    summary = full_summary(rec, twin_rec)
    files: list[Path] = []
    if out_dir is not None:
        if workers is None:
            writers = run_writers(rec, summary, scenario.name, plots)
        else:
            writers = [*data_writers(rec, summary), workers.write]
        files = write_outputs(out_dir, writers)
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
