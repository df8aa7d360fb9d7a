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
)
from rich.text import Text


def _rate(task: Task) -> float | None:
    """Episodes per second computed by this run (stored ones excluded), None before any."""
    done = task.completed - task.fields.get("initial", 0)
    elapsed = task.elapsed
    return done / elapsed if done > 0 and elapsed else None


class RateColumn(ProgressColumn):
    """Episodes per second of this run, over its whole elapsed time (batches end in bursts)."""

    def render(self, task: Task) -> Text:
        """The rate, or a dash before the first batch ends."""
        rate = _rate(task)
        return Text("— ep/s" if rate is None else f"{rate:.3g} ep/s")


class EtaColumn(ProgressColumn):
    """Time left at this run's rate."""

    def render(self, task: Task) -> Text:
        """h:mm:ss, or a dash before the first batch ends."""
        rate = _rate(task)
        if rate is None or task.total is None:
            return Text("-:--:--")
        left = round(max(task.total - task.completed, 0) / rate)
        return Text(f"{left // 3600}:{left % 3600 // 60:02d}:{left % 60:02d}")


class RichProgress:
    """A rich progress bar for :func:`mecanav.bench.run.run_bench`; use as a context manager."""

    def __init__(
        self, console: Console | None = None, label: str = "episodes", header: str = ""
    ) -> None:
        """The bar on ``console`` (stderr by default); ``header`` is printed above it when the
        work starts (after the store was opened and the workers or the cluster reached), so
        that a bad input gives its one error line only."""
        self.header = header
        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            RateColumn(),
            TextColumn("elapsed"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            EtaColumn(),
            console=console or Console(stderr=True),
            transient=False,
        )
        self.label = label
        self.task: Any = None

    def __enter__(self) -> RichProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.task is not None:
            self.bar.stop()

    def start(self, total: int, done: int) -> None:
        """Print the header and show ``done`` of ``total`` episodes stored already."""
        if self.header:
            self.bar.console.print(self.header, highlight=False)
        self.bar.start()
        self.task = self.bar.add_task(self.label, total=total, completed=done, initial=done)

    def advance(self, n: int) -> None:
        """``n`` more episodes stored."""
        if self.task is not None:
            self.bar.advance(self.task, n)
