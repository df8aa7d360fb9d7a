"""Run the mecanav command in a subprocess, as a user would."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def mecanav(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``mecanav ARGS...`` with captured text output (5 min limit)."""
    return subprocess.run(
        [sys.executable, "-m", "mecanav.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )
