"""Terminal output shared by the ``mecanav`` commands: the two consoles, one-line errors, numbers."""

from __future__ import annotations

import os
import sys
from typing import Any

import typer
from rich.console import Console

PIPE_WIDTH = 160
"""Columns of the output when it goes to a file or a pipe (not a terminal) and ``COLUMNS`` is
unset: wide enough that the comparison tables are not folded cell by cell."""


def _stdout_width() -> int | None:
    """The terminal's width (None: rich asks it), or :data:`PIPE_WIDTH` when not a terminal."""
    if os.environ.get("COLUMNS") or sys.stdout.isatty():
        return None
    return PIPE_WIDTH


console = Console(width=_stdout_width(), emoji=False)
err_console = Console(stderr=True, soft_wrap=True, emoji=False)
"""The consoles print text as it is: no ``:name:`` emoji codes are replaced (none is written
on purpose, and rich's table of them took about 8 ms to import at the end of every command)."""


def fail(message: str, code: int) -> None:
    """Print ``mecanav: error: MESSAGE`` on stderr and exit with ``code``."""
    err_console.print(f"mecanav: error: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def fmt(value: Any) -> str:
    """A value as a table cell: None as a dash, booleans as yes/no, floats to 4 digits."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
