"""Output folders that appear complete or not at all, and the checks made before any work.

A scenario name is a label, never a path: :func:`folder_name` turns it into one folder name
under ``runs/``. :func:`check_out_dir` tells, before a simulation starts, whether a folder
can be written ("cannot write DIR: reason"); :func:`write_outputs` fills a hidden temporary
folder and moves it into place only when every file is written, removing it on any failure,
full disk or signal (with :mod:`mecanav.interrupts`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mecanav import interrupts


class OutputError(ValueError):
    """An output folder cannot be written: ``cannot write DIR: reason`` (the user's to fix)."""


FOLDER_NAME_CHARS = 100
"""Longest folder name made from a scenario name."""


def folder_name(name: str) -> str:
    """A scenario name as one folder name: never a path.

    Letters, digits, ``.``, ``-`` and ``_`` are kept; every other run of characters (``/``,
    spaces, ...) becomes one ``_``; leading dots are dropped (no hidden folder, no ``..``);
    the result is cut to FOLDER_NAME_CHARS characters, and is ``run`` when nothing is left.
    """
    out = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".")[:FOLDER_NAME_CHARS]
    return out if out.strip("_") else "run"


def default_out_dir(name: str, suffix: str = "") -> Path:
    """``runs/<folder name><suffix>`` of a scenario name."""
    return Path("runs") / f"{folder_name(name)}{suffix}"


def _reason(exc: OSError) -> str:
    return (exc.strerror or str(exc)).lower()


def _probe(folder: Path) -> None:
    """Create and remove an empty hidden folder in ``folder`` (OSError if that fails)."""
    with interrupts.deferred():
        os.rmdir(tempfile.mkdtemp(prefix=".mecanav-probe-", dir=folder))


def check_out_dir(out_dir: Path) -> None:
    """Check, before any work, that ``out_dir`` can be created or written into.

    Raises:
        OutputError: "cannot write DIR: reason" for an existing file, a path below a file, or a
            folder that cannot be written (permissions, read-only file system, disk full).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"cannot write {out_dir}: it is an existing file")
    ancestor = out_dir if out_dir.exists() else out_dir.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"cannot write {out_dir}: {ancestor} is a file")
    try:
        _probe(ancestor)
        if ancestor == out_dir and out_dir.parent != out_dir:
            _probe(out_dir.parent)  # where the temporary folder goes
    except OSError as exc:
        raise OutputError(f"cannot write {out_dir}: {_reason(exc)}") from exc


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _commit(tmp: Path, out_dir: Path) -> list[Path]:
    """Move the finished files of ``tmp`` into ``out_dir`` (a rename when it does not exist)."""
    if not out_dir.exists():
        os.chmod(tmp, 0o777 & ~_umask())
        os.rename(tmp, out_dir)
        return sorted(p for p in out_dir.rglob("*") if p.is_file())
    files = []
    for item in sorted(tmp.rglob("*")):
        if item.is_file():
            dest = out_dir / item.relative_to(tmp)
            dest.parent.mkdir(parents=True, exist_ok=True)
            item.replace(dest)
            files.append(dest)
    return files


def write_outputs(out_dir: Path, writers: list[Callable[[Path], Any]]) -> list[Path]:
    """Run each writer into a fresh temporary folder, then move its files into ``out_dir``.

    The folder appears complete or not at all: the writers fill a hidden temporary sibling
    folder, which then becomes ``out_dir`` in one rename (or, when ``out_dir`` already
    exists, has its files moved in with SIGINT and SIGTERM held back). A failing writer, a
    full disk or a signal removes the temporary folder.

    Raises:
        OutputError: when the folder cannot be written (the OSError's reason in one line).
    """
    out_dir = Path(out_dir)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        with interrupts.deferred():
            tmp = Path(tempfile.mkdtemp(prefix=".mecanav-", dir=out_dir.parent))
            interrupts.track(tmp)
    except OSError as exc:
        raise OutputError(f"cannot write {out_dir}: {_reason(exc)}") from exc
    try:
        for writer in writers:
            writer(tmp)
        interrupts.check()
        with interrupts.deferred():
            return _commit(tmp, out_dir)
    except OSError as exc:
        raise OutputError(f"cannot write {out_dir}: {_reason(exc)}") from exc
    finally:
        with interrupts.deferred():
            shutil.rmtree(tmp, ignore_errors=True)
            interrupts.untrack(tmp)


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON."""
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path
