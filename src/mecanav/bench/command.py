"""The work behind ``mecanav bench``: run a resolved benchmark with progress, redraw a report.

Bad input exits 2 with one line; Ctrl-C exits 130 with the rows so far kept for a resume.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from mecanav import interrupts
from mecanav.cli_io import console, err_console, fail


def bench_report(out: Path) -> None:
    """``mecanav bench --report OUT``: redraw the report from OUT's store."""
    from mecanav.bench.config import BenchError
    from mecanav.bench.report import write_report

    try:
        files = write_report(out)
    except BenchError as exc:
        fail(str(exc), 2)
    console.print(f"report redrawn in {out}/: {len(files)} files")


def bench_run(
    config: Any,
    out: Path,
    workers: int | None,
    scheduler: str | None,
    batch_size: int,
    report: bool,
) -> None:
    """Run a resolved benchmark with a progress bar; exit 130 on Ctrl-C, 2 on bad input."""
    import os

    from mecanav.bench.config import BenchError
    from mecanav.bench.progress import RichProgress
    from mecanav.bench.report import write_report
    from mecanav.bench.run import BenchInterruptedError, run_bench
    from mecanav.bench.store import StoreError

    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if n_workers < 1 or batch_size < 1:
        flag, value = ("--workers", n_workers) if n_workers < 1 else ("--batch-size", batch_size)
        fail(f"{flag}: must be >= 1 (got {value})", 2)
    if out.exists() and not out.is_dir():
        fail(f"--out {out}: exists and is not a folder", 2)
    where = f"Dask ({scheduler})" if scheduler else f"{n_workers} worker(s)"
    header = (
        f"mecanav bench: {len(config.families)} families × {len(config.methods)} methods × "
        f"{len(config.perceptions)} trackers × {config.runs} runs on {where}"
    )
    try:
        with RichProgress(err_console, header=header) as bar:
            outcome = run_bench(config, out, n_workers, scheduler, batch_size, bar)
    except (BenchError, StoreError) as exc:
        fail(str(exc), 2)
    except BenchInterruptedError as exc:
        err_console.print(
            f"mecanav bench: interrupted; {exc.stored} rows stored in {exc.path}; "
            "run the same command again to resume",
            highlight=False,
        )
        raise typer.Exit(130) from None
    try:
        console.print(
            f"{outcome.computed} episodes computed, {outcome.stored} rows in {outcome.store_path}"
        )
        if report:
            with console.status("drawing the report..."):
                files = write_report(out)
            console.print(f"report: {out / 'report.md'} ({len(files)} files)")
    except KeyboardInterrupt:  # every row is stored: only the report is missing
        err_console.print(
            f"mecanav bench: interrupted before the report; {outcome.stored} rows stored in "
            f"{outcome.store_path}; run the same command again to draw it",
            highlight=False,
        )
        raise typer.Exit(interrupts.exit_code()) from None
