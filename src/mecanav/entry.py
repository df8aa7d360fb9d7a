"""Process entry of the ``mecanav`` command: signal handling first, then the command line.

SIGINT and SIGTERM are handled from the first moment (before the heavy imports of the command
line), so that an interrupt during start-up exits 130 or 143 like one at any later moment,
and any temporary folder left when the process ends is removed.

While the command starts (its imports, the command line's parsing and, for ``mecanav run``,
numba's set-up and the kernels' loading up to the main run's first tick), Python's cyclic
garbage collector is held off (:func:`hold_collector`): everything made then lives as long
as the process (modules, classes, the kernels), and collecting it over and over took about
0.12 s of ``mecanav run``'s start. :func:`release_collector` then freezes those objects
(later collections skip them) and turns the collector back on.

For ``mecanav run``, numpy's BLAS (OpenBLAS) is asked for one thread before numpy is imported
(:func:`one_blas_thread`), unless the caller chose a number: with its default of one thread a
CPU, OpenBLAS starts its threads and their buffers at numpy's import, which took about 65 ms
of ``mecanav.cli``'s import (median of eight, 527 against 461 ms at load 3.7); a run of one
world has no product large enough for a second BLAS thread.

When the command has finished, the process ends without the interpreter's teardown
(:func:`end_process`): with numba's compiled libraries loaded, freeing every module and
object one by one takes 0.2–0.5 s, longer than many a command's work. The exit functions
still run and the standard streams are flushed first, so nothing a command writes is lost.
"""

from __future__ import annotations

import atexit
import contextlib
import gc
import os
import sys
from collections.abc import Callable

from mecanav import interrupts

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
"""Environment variables that set OpenBLAS's number of threads, in the order it reads them."""

_held: list[bool] = []
"""Whether :func:`hold_collector` turned the collector off (and it is still off)."""


def hold_collector() -> None:
    """Turn Python's cyclic garbage collector off while the command starts (if it is on)."""
    if gc.isenabled() and not _held:
        gc.disable()
        _held.append(True)


def release_collector() -> None:
    """End :func:`hold_collector`'s hold: freeze the objects made so far (the collector
    skips them from now on) and turn the collector back on; nothing if none is held."""
    if _held:
        _held.clear()
        gc.freeze()
        gc.enable()


def one_blas_thread(argv: list[str]) -> bool:
    """Before numpy's import: for ``mecanav run`` (``argv[1]``), set ``OPENBLAS_NUM_THREADS=1``
    unless one of :data:`BLAS_THREAD_VARIABLES` is set; returns whether it was set here (a
    numpy imported already keeps its threads)."""
    if argv[1:2] != ["run"] or any(os.environ.get(v) for v in BLAS_THREAD_VARIABLES):
        return False
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    return True


def exit_code(exc: SystemExit) -> int:
    """The process exit code of a ``SystemExit``, as the interpreter gives it: None is 0,
    an int is itself, anything else is printed on stderr and gives 1."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code
    sys.stderr.write(f"{exc.code}\n")
    return 1


def end_process(code: int) -> None:
    """Run the exit functions, flush the standard streams and end the process with ``code``
    at once (no teardown of the interpreter's modules and objects)."""
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        # a closed pipe or stream: nothing more can be written
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


def _run(command: Callable[[], None] | None) -> None:
    """The command line, with the temporary folders removed however it ends."""
    interrupts.install()
    try:
        try:
            if command is None:
                from mecanav.cli import main as command

            interrupts.check()
            command()
        finally:
            with interrupts.deferred():
                interrupts.remove_tracked()
    except KeyboardInterrupt:
        sys.stderr.write("mecanav: interrupted\n")
        sys.exit(interrupts.exit_code())
    except ImportError:
        # an interrupt inside a compiled extension's import surfaces as its ImportError
        if interrupts.received() is None:
            raise
        sys.stderr.write("mecanav: interrupted\n")
        sys.exit(interrupts.exit_code())


def main(command: Callable[[], None] | None = None) -> None:
    """Run the ``mecanav`` command (``command``: the command line's ``main``, imported here
    when None); exit 130 (SIGINT) or 143 (SIGTERM) when interrupted."""
    hold_collector()  # released by the command (cli) once it has started
    one_blas_thread(sys.argv)
    try:
        _run(command)
    except SystemExit as exc:
        end_process(exit_code(exc))
    end_process(0)


if __name__ == "__main__":
    main()
