"""The ``mecanav`` command."""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.table import Table

from mecanav import __version__, interrupts, numerics
from mecanav.cli_io import console, err_console
from mecanav.cli_io import fail as _fail
from mecanav.cli_io import fmt as _fmt
from mecanav.cli_plain import call_plain, plain_run_args
from mecanav.entry import release_collector
from mecanav.scenario.config import Scenario, default_scenario, load_scenario
from mecanav.scenario.validate import ConfigError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Simulate a four-Mecanum-wheeled robot that tracks a path and avoids obstacles.",
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)

SUMMARY_ROWS = (
    ("reached_goal", "reached goal", ""),
    ("collided", "collided", ""),
    ("min_clearance_m", "min clearance", "m"),
    ("path_length_m", "path length", "m"),
    ("reference_length_m", "reference length", "m"),
    ("duration_s", "duration", "s"),
    ("reference_duration_s", "reference duration", "s"),
    ("tracking_error_rms_m", "tracking error RMS", "m"),
    ("tracking_error_max_m", "tracking error max", "m"),
    ("heading_error_rms_rad", "heading error RMS", "rad"),
    ("smoothness_rad", "smoothness Σ|Δheading|", "rad"),
    ("sim_steps", "dynamics steps", ""),
    ("wall_time_s", "wall time", "s"),
)


SET_HELP = (
    "Override a scenario value, as section.key=value (e.g. sonar.fov_deg=20, "
    "avoidance.method=priority); repeatable; the value is read as TOML."
)
SetOption = Annotated[list[str] | None, typer.Option("--set", help=SET_HELP)]


def _with_overrides(sc: Scenario, items: list[str] | None) -> Scenario:
    """``sc`` with the ``--set`` overrides applied (exit 2 with one line on a bad one)."""
    if not items:
        return sc
    from mecanav.scenario.overrides import apply_overrides, parse_overrides

    try:
        return apply_overrides(sc, parse_overrides(items))
    except ConfigError as exc:
        _fail(str(exc), 2)
        raise  # unreachable: _fail exits


def summary_table(summary: dict[str, Any], title: str) -> Table:
    """A rich table of a run summary."""
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for key, label, unit in SUMMARY_ROWS:
        if key in summary:
            table.add_row(label, _fmt(summary[key]), unit)
    return table


class RunProgress:
    """Progress of a run on stderr (rich), shown only on a terminal and only once the run has
    lasted ``delay_s``; every call is also a checkpoint for a pending interrupt."""

    def __init__(self, delay_s: float = 2.0) -> None:
        """Start the clock; nothing is shown before ``delay_s`` [s]."""
        self.t0, self.delay_s = time.monotonic(), delay_s
        self.bar: Any = None
        self.task: Any = None
        self.what: str | None = None

    def __call__(self, what: str, t_s: float, horizon_s: float) -> None:
        """Report that ``what`` has reached simulated time ``t_s`` of ``horizon_s``; the first
        report (after the run's first tick: every kernel is loaded) ends the command's start
        (:func:`mecanav.entry.release_collector`)."""
        release_collector()
        interrupts.check()
        if self.bar is None:
            if not err_console.is_terminal or time.monotonic() - self.t0 < self.delay_s:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.completed:.1f} / {task.total:.1f} s simulated"),
                TimeRemainingColumn(),
                console=err_console,
                transient=True,
            )
            self.bar.start()
        if what != self.what:
            self.task, self.what = self.bar.add_task(what, total=horizon_s), what
        self.bar.update(self.task, completed=t_s)

    def close(self) -> None:
        """Remove the bar (if shown)."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _warn(lines: list[str]) -> None:
    for line in lines:
        err_console.print(f"mecanav: warning: {line}", markup=False, highlight=False)


def _load(scenario: Path | None, seed: int | None, items: list[str] | None = None) -> Any:
    """The scenario of ``mecanav run`` (with the --seed override), or exit 2."""
    from mecanav.scenario.limits import check_scenario

    try:
        sc = default_scenario() if scenario is None else load_scenario(scenario)
        sc = _with_overrides(sc, items)
        if seed is not None:
            sc = sc.with_seed(seed)
        _warn(check_scenario(sc))
    except ConfigError as exc:
        _fail(str(exc), 2)
    return sc


SEED_RANGE = {"min": 0, "max": 2**63 - 1}
"""Range of --seed (as of [simulation] seed)."""


@app.command()
def run(
    scenario: Annotated[
        Path | None,
        typer.Argument(
            help="Scenario TOML file; default: the paper's Example 1 path, no obstacles."
        ),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder [default: runs/<name>].")
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", help="Random seed; overrides [simulation] seed.", **SEED_RANGE),
    ] = None,
    animate: Annotated[
        bool,
        typer.Option("--animate", help="Also draw the run into animation.gif in its folder."),
    ] = False,
    set_: SetOption = None,
    plots: Annotated[
        str,
        typer.Option(
            "--plots",
            help="Plots to draw: all, none, or a comma-separated list of "
            "path, tracking_error, wheels, sonar, estimates.",
        ),
    ] = "all",
) -> None:
    """Run one scenario; write summary.json, trace.csv, sonar.csv, tracks.csv and plots."""
    from mecanav.outputs import OutputError, check_out_dir, default_out_dir
    from mecanav.viz.plots import parse_plots

    try:
        chosen = parse_plots(plots)
    except ValueError as exc:
        _fail(str(exc), 2)
    sc = _load(scenario, seed, set_)
    out_dir = out if out is not None else default_out_dir(sc.name)
    try:
        check_out_dir(out_dir)
    except ValueError as exc:
        _fail(str(exc), 2)
    if sc.path.shape == "optimized":  # plan first (cached for the run): progress, clean errors
        from mecanav.scenario.optimized import plan_for

        release_collector()  # the search makes garbage of its own: collected as it goes

        try:
            with console.status("planning the optimized path with ABC..."):
                plan_for(sc)
        except ValueError as exc:
            _fail(f"{sc.source}: {exc}", 2)
    from mecanav.runner import run_scenario
    from mecanav.sim.simulator import DivergenceError
    from mecanav.viz.plot_workers import start_plot_workers

    progress, workers = RunProgress(), None
    try:
        workers = start_plot_workers(chosen)  # matplotlib loads there while the run goes on
        result = run_scenario(
            sc, out_dir, plots=chosen, progress=progress, workers=workers, twin_beside=True
        )
    except OutputError as exc:
        _fail(str(exc), 2)
    except DivergenceError as exc:
        _fail(f"{sc.source}: {exc}", 2)
    finally:
        progress.close()
        if workers is not None:
            workers.close()
    console.print(summary_table(result.summary, f"mecanav run: {sc.name}"))
    console.print(f"files written to {out_dir}/: " + ", ".join(p.name for p in result.files))
    if animate:
        _animate(out_dir, out_dir / "animation.gif", 10.0, 1.0)


def _animate(run_dir: Path, out: Path, fps: float, speed: float) -> None:
    """Draw ``run_dir`` into ``out``; bad input exits 2 with one line."""
    from mecanav.viz.animate import animate as draw

    try:
        with console.status(f"drawing {out.name}..."):
            result = draw(run_dir, out, fps=fps, speed=speed)
    except ValueError as exc:
        _fail(str(exc), 2)
    except OSError as exc:
        _fail(f"{out}: cannot write ({exc.strerror or exc})", 2)
    console.print(f"animation written: {result.describe()}", soft_wrap=True)


@app.command()
def animate(
    run_dir: Annotated[
        Path, typer.Argument(help="A run folder (written by `mecanav run` or `reproduce`).")
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="A .gif or .mp4 file [default: RUN_DIR/animation.gif]."),
    ] = None,
    fps: Annotated[float, typer.Option("--fps", help="Frames per second of playback.")] = 10.0,
    speed: Annotated[
        float, typer.Option("--speed", help="Simulated seconds per second of playback.")
    ] = 1.0,
) -> None:
    """Animate a recorded run: robot, sonar cones and echoes, obstacles, tracks, path, mode.

    Drawn only from the run's files. GIF through Pillow; MP4 needs the `anim` extra
    (imageio-ffmpeg).
    """
    _animate(run_dir, out if out is not None else run_dir / "animation.gif", fps, speed)


@app.command()
def export(
    run_dir: Annotated[
        Path, typer.Argument(help="A run folder (written by `mecanav run` or `reproduce`).")
    ],
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            "-f",
            help="mcap: a ROS 2 bag in MCAP; foxglove: the same and a Foxglove layout beside it.",
        ),
    ] = "mcap",
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="The MCAP file [default: RUN_DIR/run.mcap]."),
    ] = None,
) -> None:
    """Export a recorded run as a ROS 2 bag (MCAP) for Foxglove and ROS 2 bag tools.

    Topics: /tf, /odom, /sonar/1../sonar/6, /plan, /obstacles, /tracks, /mode; frames map ->
    odom -> base_link -> sonar_N; timestamps from the simulation clock. Needs the `mcap` extra.
    """
    import time

    from mecanav.export import export_run

    target = out if out is not None else run_dir / "run.mcap"
    t0 = time.perf_counter()
    try:
        with console.status(f"writing {target.name}..."):
            done = export_run(run_dir, fmt, out)
    except ValueError as exc:
        _fail(str(exc), 2)
    except OSError as exc:
        _fail(f"{target}: cannot write ({exc.strerror or exc})", 2)
    wall = time.perf_counter() - t0
    res = done.mcap
    console.print(
        f"{res.path}: {len(res.counts)} topics, {res.n_messages} messages, "
        f"{res.span_s:.2f} s simulated, in {wall:.2f} s",
        soft_wrap=True,
    )
    if done.layout is not None:
        console.print(f"Foxglove layout: {done.layout}", soft_wrap=True)


@app.command()
def plan(
    scenario: Annotated[
        Path,
        typer.Argument(
            help="Scenario TOML file: start and goal are the first and last of [path] "
            "points_m, the obstacles its static [[obstacles]], the budget its [planner] table."
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder [default: runs/<name>_plan]."),
    ] = None,
    set_: SetOption = None,
) -> None:
    """Plan a short, smooth, obstacle-free path with ABC; write path.csv, plan.json and plots.

    Moving obstacles are ignored (the plan goes around the static ones). Writes path.csv (the
    resampled path, x,y), plan.json (length, smoothness, min clearance, cost, evaluations, the
    visibility-graph shortest length), plan.png and convergence.png.
    """
    from mecanav.outputs import (
        OutputError,
        check_out_dir,
        default_out_dir,
        write_json,
        write_outputs,
    )
    from mecanav.plan_files import PLAN_ROWS, plan_summary, write_path_csv
    from mecanav.scenario.optimized import endpoints, plan_for, static_obstacles

    try:
        sc = load_scenario(scenario)
    except ConfigError as exc:
        _fail(str(exc), 2)
    sc = _with_overrides(sc, set_)
    try:
        start, goal = endpoints(sc)
    except ValueError as exc:
        _fail(f"{scenario}: {exc}", 2)
    out_dir = out if out is not None else default_out_dir(sc.name, "_plan")
    try:
        check_out_dir(out_dir)
    except OutputError as exc:
        _fail(str(exc), 2)
    from mecanav.viz.plan_plots import plot_convergence, plot_plan

    obstacles = static_obstacles(sc)
    cfg = sc.planner
    t0 = time.perf_counter()
    try:
        with console.status(
            f"planning with ABC ({cfg.max_cycles} cycles × {cfg.colony_size} sources, "
            f"{obstacles.shape[0]} static obstacles)..."
        ):
            result = plan_for(sc)
    except ValueError as exc:
        _fail(f"{scenario}: {exc}", 2)
    wall = time.perf_counter() - t0
    summary = plan_summary(result, cfg, wall)
    radius = sc.robot.radius_m
    writers = [
        lambda d: write_path_csv(d / "path.csv", result.path),
        lambda d: write_json(d / "plan.json", summary),
        lambda d: plot_plan(
            result, start, goal, obstacles, radius, cfg.clearance_m, d / "plan.png"
        ),
        lambda d: plot_convergence(result.history, d / "convergence.png"),
    ]
    try:
        files = write_outputs(out_dir, writers)
    except OutputError as exc:
        _fail(str(exc), 2)
    table = Table(title=f"mecanav plan: {sc.name}", show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for key, label, unit in PLAN_ROWS:
        table.add_row(label, _fmt(summary[key]), unit)
    console.print(table)
    console.print(f"files written to {out_dir}/: " + ", ".join(p.name for p in files))


def _print_table(title: str, header: list[str], rows: list[list[str]]) -> None:
    table = Table(title=title, header_style="bold")
    for h in header:
        table.add_column(h, overflow="fold")
    for r in rows:
        table.add_row(*r)
    console.print(table)


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path(
        "runs/reproduce"
    ),
) -> None:
    """Reproduce the paper's Examples 1 and 2: report.md with its Tables 2, 3 and Figs. 7-10.

    Also writes example1.gif and example2.gif, animations of the paper's method.
    """
    from mecanav.outputs import OutputError, check_out_dir
    from mecanav.reproduce import (
        ENCOUNTER_HEADER,
        TOTAL_HEADER,
        encounter_rows,
        reproduce,
        total_rows,
    )

    try:
        check_out_dir(out)
        with console.status("running the paper's examples (6 runs)..."):
            results, files = reproduce(out)
    except OutputError as exc:
        _fail(str(exc), 2)
    for r in results:
        n = r.paper.number
        _print_table(
            f"Table {n + 1} ({r.paper.title}): extra length and time per encounter",
            ENCOUNTER_HEADER,
            encounter_rows(r),
        )
        _print_table(f"Example {n}: totals", TOTAL_HEADER, total_rows(r))
    console.print(f"{len(files)} files written to {out}/; the report is {out / 'report.md'}")


@app.command()
def methods(
    kind: Annotated[
        list[str] | None,
        typer.Argument(help="Kinds to list (e.g. 'avoidance method', tracker); default: all."),
    ] = None,
) -> None:
    """Every method that can be chosen by name, with its options, defaults and units."""
    from mecanav.methods import all_methods, kinds, method_table

    known = kinds()
    wanted = None
    if kind:
        for k in kind:
            if k not in known:
                _fail(f"unknown kind {k!r} (available: {', '.join(known)})", 2)
        wanted = tuple(kind)
    for info in all_methods(wanted):
        console.print(method_table(info, _fmt))


@app.command()
def bench(
    suite: Annotated[
        str, typer.Option("--suite", help="Suite: standard (every family, 100 runs) or quick.")
    ] = "standard",
    families: Annotated[
        str | None,
        typer.Option("--families", help="Comma-separated families [default: the suite's]."),
    ] = None,
    methods: Annotated[
        str | None,
        typer.Option(
            "--methods", help="Comma-separated avoidance methods [default: all registered]."
        ),
    ] = None,
    perception: Annotated[
        str | None,
        typer.Option("--perception", help="Comma-separated trackers [default: oracle,kalman]."),
    ] = None,
    runs: Annotated[
        int | None, typer.Option("--runs", help="Episodes per family [default: the suite's].")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Benchmark seed.")] = 0,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("runs/bench"),
    workers: Annotated[
        int | None, typer.Option("--workers", help="Processes [default: the CPU count].")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help='Run on Dask: "local" starts a LocalCluster, tcp://host:8786 joins a scheduler.',
        ),
    ] = None,
    batch_size: Annotated[
        int, typer.Option("--batch-size", help="Most episodes per batch (one commit each).")
    ] = 100,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="section.key=value: a scenario value (sonar.fov_deg=20), a family option "
            "(crossing.length_m=4) or every family's (family.length_m=4); repeatable.",
        ),
    ] = None,
    report: Annotated[
        Path | None,
        typer.Option("--report", help="Only redraw DIR/report.md and figures from DIR's store."),
    ] = None,
    no_report: Annotated[
        bool, typer.Option("--no-report", help="Store the rows only; draw no report.")
    ] = False,
) -> None:
    """Benchmark avoidance methods on seeded scenario families; resumable.

    Writes OUT/results.sqlite (one row per episode, committed batch by batch), OUT/report.md
    and its figures. Running the same command again computes only the missing rows.
    """
    from mecanav.bench.command import bench_report, bench_run
    from mecanav.bench.config import BenchError, resolve
    from mecanav.bench.run import parse_list
    from mecanav.scenario.overrides import parse_overrides

    if report is not None:
        bench_report(report)
        return
    try:
        config = resolve(
            suite=suite,
            families=parse_list(families),
            methods=parse_list(methods),
            perceptions=parse_list(perception),
            runs=runs,
            seed=seed,
            overrides=parse_overrides(set_ or []),
        )
    except (BenchError, ConfigError) as exc:
        _fail(str(exc), 2)
    bench_run(config, out, workers, scheduler, batch_size, not no_report)


@app.command()
def warmup() -> None:
    """Compile the numba kernels now (or load them from numba's disk cache); print the times."""
    from mecanav.warmup import warm_all

    for name, seconds in warm_all():
        console.print(f"{name:<28} {seconds:7.3f} s")


def _version(value: bool) -> None:
    if value:
        console.print(f"mecanav {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    ctx: typer.Context,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    """Simulate a four-Mecanum-wheeled robot that tracks a path and avoids obstacles."""
    if ctx.invoked_subcommand != "run":  # run starts until its first tick (RunProgress)
        release_collector()


def main() -> None:
    """Entry point: exit 0 on a finished run, 2 on bad input, 1 on an internal error,
    130 or 143 when interrupted by SIGINT or SIGTERM (nothing partial is left)."""
    interrupts.install()
    try:
        with np.errstate(**numerics.float_errors()), warnings.catch_warnings():
            if numerics.float_mode() != "raise":
                warnings.simplefilter("ignore")  # a user never sees a library's warning spew
            plain = plain_run_args(sys.argv[1:])  # the plainest run: no validators to build
            code = app(standalone_mode=False) if plain is None else call_plain(run, plain)
        interrupts.check()  # the command line turns a KeyboardInterrupt into exit code 130
        sys.exit(code if isinstance(code, int) else 0)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("mecanav: interrupted")
        sys.exit(interrupts.exit_code())
    except Exception as exc:  # usage errors carry their own exit code
        code = getattr(exc, "exit_code", None)
        if type(exc).__name__ == "NoArgsIsHelpError":
            console.print(exc.format_message(), markup=False, highlight=False)
            sys.exit(0)
        if code is not None and hasattr(exc, "format_message"):
            err_console.print(f"mecanav: error: {exc.format_message()}", markup=False)
            sys.exit(code)
        err_console.print(f"mecanav: internal error: {type(exc).__name__}: {exc}", markup=False)
        sys.exit(1)


if __name__ == "__main__":
    from mecanav.entry import main as process_main

    process_main(main)  # as the ``mecanav`` command: signals handled, no teardown at the end
