"""The ``mecanav`` command."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from mecanav import __version__
from mecanav.scenario.config import default_scenario, load_scenario
from mecanav.scenario.validate import ConfigError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Simulate a four-Mecanum-wheeled robot that tracks a path and avoids obstacles.",
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)
console = Console()
err_console = Console(stderr=True, soft_wrap=True)


def _fail(message: str, code: int) -> None:
    err_console.print(f"mecanav: error: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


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
        int | None, typer.Option("--seed", help="Random seed; overrides [simulation] seed.")
    ] = None,
) -> None:
    """Run one scenario; write summary.json, trace.csv and plots."""
    from mecanav.runner import run_scenario

    try:
        sc = default_scenario() if scenario is None else load_scenario(scenario)
    except ConfigError as exc:
        _fail(str(exc), 2)
    if seed is not None:
        sc = sc.with_seed(seed)
    out_dir = out if out is not None else Path("runs") / sc.name
    result = run_scenario(sc, out_dir)
    console.print(summary_table(result.summary, f"mecanav run: {sc.name}"))
    console.print(f"files written to {out_dir}/: " + ", ".join(p.name for p in result.files))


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
    """Reproduce the paper's Examples 1 and 2: report.md with its Tables 2, 3 and Figs. 7-10."""
    from mecanav.reproduce import (
        ENCOUNTER_HEADER,
        TOTAL_HEADER,
        encounter_rows,
        reproduce,
        total_rows,
    )

    with console.status("running the paper's examples (6 runs)..."):
        results, files = reproduce(out)
    for r in results:
        n = r.paper.number
        _print_table(
            f"Table {n + 1} ({r.paper.title}): extra length and time per encounter",
            ENCOUNTER_HEADER,
            encounter_rows(r),
        )
        _print_table(f"Example {n}: totals", TOTAL_HEADER, total_rows(r))
    console.print(f"{len(files)} files written to {out}/; the report is {out / 'report.md'}")


def _version(value: bool) -> None:
    if value:
        console.print(f"mecanav {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    """Simulate a four-Mecanum-wheeled robot that tracks a path and avoids obstacles."""


def main() -> None:
    """Entry point: exit 0 on a finished run, 2 on bad input, 1 on an internal error."""
    try:
        code = app(standalone_mode=False)
        sys.exit(code if isinstance(code, int) else 0)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("mecanav: interrupted")
        sys.exit(130)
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
    main()
