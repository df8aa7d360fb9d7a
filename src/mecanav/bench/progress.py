"""The benchmark's progress bar on stderr (rich): episodes done / total, rate and ETA."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text


class RateColumn(ProgressColumn):
    """Episodes per second (of this run's, not the stored ones)."""

    def render(self, task: Task) -> Text:
        """The rate, or a dash before the first batch ends."""
        speed = task.finished_speed or task.speed
        return Text("— ep/s" if speed is None else f"{speed:.2f} ep/s")


class RichProgress:
    """A rich progress bar for :func:`mecanav.bench.run.run_bench`; use as a context manager."""

    def __init__(self, console: Console | None = None, label: str = "episodes") -> None:
        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            RateColumn(),
            TextColumn("elapsed"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console or Console(stderr=True),
            transient=False,
        )
        self.label = label
        self.task: Any = None

    def __enter__(self) -> RichProgress:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def start(self, total: int, done: int) -> None:
        """Show ``done`` of ``total`` episodes stored already."""
        self.task = self.bar.add_task(self.label, total=total, completed=done)

    def advance(self, n: int) -> None:
        """``n`` more episodes stored."""
        if self.task is not None:
            self.bar.advance(self.task, n)
