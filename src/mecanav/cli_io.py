"""Terminal output shared by the ``mecanav`` commands: the two consoles, one-line errors, numbers."""

from __future__ import annotations

from typing import Any

import typer
from rich.console import Console

console = Console()
err_console = Console(stderr=True, soft_wrap=True)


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
