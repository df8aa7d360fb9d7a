"""SIGINT and SIGTERM as a clean exit: nothing partial left, exit code 128 + signal number.

:func:`install` makes both signals raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the
main thread; ``finally`` blocks then remove what was being written, and the command exits
with 130 (SIGINT) or 143 (SIGTERM). Only the first signal raises: later ones are recorded and
ignored, so that the cleanup they would interrupt runs to its end. A signal swallowed by a
library (an ``except BaseException`` somewhere) is raised again at the next :func:`check`.

Temporary folders register themselves (:func:`track`, :func:`untrack`) so that
:func:`remove_tracked` can remove any left over when the process ends; :func:`deferred`
holds both signals back over a critical section (creating and registering a folder, moving a
finished folder into place), so that it happens completely or not at all.
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state: dict[str, int | None] = {"signum": None, "depth": 0, "pending": 0}
_tracked: set[Path] = set()


class Interrupted(KeyboardInterrupt):
    """The process received SIGINT or SIGTERM."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_code = 128 + signum


def _handler(signum: int, frame: FrameType | None) -> None:
    if _state["signum"] is not None:
        return  # already unwinding: let the cleanup finish
    _state["signum"] = signum
    if _state["depth"]:
        _state["pending"] = 1  # inside deferred(): raised when the block ends
        return
    if _in_compiler(frame):
        return  # an exception there would be printed and lost: raised at the next check()
    raise Interrupted(signum)


_COMPILER_PARTS = ("/numba/", "/llvmlite/")


def _in_compiler(frame: FrameType | None) -> bool:
    """Whether ``frame`` or a caller runs inside the kernel compiler (numba, llvmlite)."""
    while frame is not None:
        name = frame.f_code.co_filename.replace("\\", "/")
        if any(part in name for part in _COMPILER_PARTS):
            return True
        frame = frame.f_back
    return False


def install() -> None:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` (only the main thread can)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in SIGNALS:
        signal.signal(sig, _handler)


def received() -> int | None:
    """The first signal received, or None."""
    return _state["signum"]


def exit_code() -> int:
    """128 + the signal received (130 when none was recorded, as for a KeyboardInterrupt)."""
    signum = _state["signum"]
    return 130 if signum is None else 128 + signum


def check() -> None:
    """Raise :class:`Interrupted` if a signal was received (even if its exception was lost)."""
    signum = _state["signum"]
    if signum is not None:
        raise Interrupted(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back until the block ends; one received meanwhile is raised
    as :class:`Interrupted` when it ends (blocks may nest)."""
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if not _state["depth"] and _state["pending"]:
            _state["pending"] = 0
            raise Interrupted(_state["signum"])


def track(path: Path) -> None:
    """Remember a temporary folder to remove if the process ends before :func:`untrack`."""
    _tracked.add(Path(path))


def untrack(path: Path) -> None:
    """Forget a temporary folder (it was moved into place or removed)."""
    _tracked.discard(Path(path))


def remove_tracked() -> None:
    """Remove every temporary folder still tracked."""
    for path in list(_tracked):
        shutil.rmtree(path, ignore_errors=True)
        _tracked.discard(path)
