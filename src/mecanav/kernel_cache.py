"""Numba's disk cache of mecanav's kernels, kept consistent with all of their sources.

Numba checks a cached kernel against the file that defines it only: a kernel compiled with
another kernel, or with a constant, from another module keeps its cached machine code when
only that other module changes (a ``git pull`` or an edit in a source checkout), and would
then run the old code. :func:`check` runs once per process when ``mecanav`` is imported,
before any kernel is loaded: it compares the sources every kernel is built from
(:data:`KERNEL_SOURCES`) with those the cache was written for and, when any differs, deletes
the package's cached kernels (``__pycache__/*.nbi`` and ``*.nbc``), which are then compiled
again on their first call.

Cheap when nothing changed: the files' sizes and modification times are compared with the
stamp first (about 30 ``stat`` calls); their contents are hashed only when those differ, so
touching a file or a fresh checkout of the same sources deletes nothing (a cache without a
stamp is of unknown sources, and is deleted). Where the package's
folders cannot be written (an installed package whose cache numba keeps elsewhere; every
install writes every file anew, which numba's own check sees), nothing is done.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

KERNEL_SOURCES = (
    "control/actuation_compiled.py", "control/backstepping.py", "control/compiled.py",
    "control/reallocation.py", "control/reallocation_compiled.py", "model/__init__.py",
    "model/compiled.py", "model/params.py", "perception/health_compiled.py",
    "perception/kalman/compiled/algebra.py", "perception/kalman/compiled/constants.py",
    "perception/kalman/compiled/echoes.py", "perception/kalman/compiled/extent.py",
    "perception/kalman/compiled/lifecycle.py", "perception/kalman/compiled/locus.py",
    "perception/kalman/compiled/motion.py", "perception/kalman/compiled/packed.py",
    "perception/kalman/compiled/rings.py",
    "perception/kalman/compiled/steps.py", "perception/kalman/compiled/table.py",
    "perception/kalman/compiled/update.py", "perception/kalman/motion.py",
    "planning/avoidance/priority_kernels.py", "planning/avoidance/priority_packed.py",
    "planning/avoidance/priority_rollouts.py", "planning/avoidance/priority_scratch.py",
    "planning/reference_kernel.py", "sensing/compiled.py", "sensing/sonar.py", "threads.py",
    "types.py", "world/compiled.py",
    "world/obstacles.py",
)  # fmt: skip
"""The package's files that define a kernel, and those the kernels import (their constants
and the kernels they call), relative to the package folder (a test keeps it complete)."""

STAMP = "__pycache__/kernel_sources.txt"
"""Where the stamp is kept, relative to the package folder: the files' sizes and times, then
the hash of their contents."""


def _stat_key(root: Path) -> str:
    """The sizes and modification times of every kernel source."""
    parts = []
    for rel in KERNEL_SOURCES:
        try:
            st = (root / rel).stat()
        except OSError:
            parts.append(f"{rel}:-")
            continue
        parts.append(f"{rel}:{st.st_size}:{st.st_mtime_ns}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _content_key(root: Path) -> str:
    """The hash of every kernel source's contents."""
    h = hashlib.sha256()
    for rel in KERNEL_SOURCES:
        h.update(rel.encode() + b"\0")
        try:
            h.update((root / rel).read_bytes())
        except OSError:
            h.update(b"-")
    return h.hexdigest()


def clear(root: Path) -> int:
    """Delete the cached kernels under the package folder ``root``; returns how many files."""
    n = 0
    for pattern in ("*.nbi", "*.nbc"):
        for path in root.rglob(f"__pycache__/{pattern}"):
            try:
                path.unlink()
                n += 1
            except OSError:
                pass
    return n


def check(root: Path | None = None) -> bool:
    """Delete the package's cached kernels if a kernel source changed since they were
    written; returns whether they were deleted.

    Args:
        root: The package folder (default: this package's).
    """
    root = Path(__file__).resolve().parent if root is None else root
    stamp = root / STAMP
    try:
        old = stamp.read_text(encoding="ascii").split()
    except (OSError, UnicodeDecodeError):
        old = []
    stat_key = _stat_key(root)
    if len(old) == 2 and old[0] == stat_key:
        return False
    content_key = _content_key(root)
    cleared = len(old) != 2 or old[1] != content_key  # (no stamp: a cache of unknown sources)
    if not os.access(root, os.W_OK):
        return False
    if cleared:
        clear(root)
    try:
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}")
        tmp.write_text(f"{stat_key}\n{content_key}\n", encoding="ascii")
        os.replace(tmp, stamp)
    except OSError:
        pass
    return cleared
