"""Compile every numba kernel ahead of time, so that the first run pays no compile time.

numba compiles a kernel on its first call and keeps the machine code in its disk cache
(``cache=True``); later processes load it from there. ``mecanav warmup`` (and ``make demo``)
calls each kernel once on a tiny input. A kernel is compiled again after its source file
changes.

:func:`first_dispatch` is ``mecanav run``'s numba set-up: numba's import and its registries,
without what the kernels do not need (scipy and yaml at the import, the BLAS probe, the
LLVM lock's event callbacks).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator


def _dynamics() -> None:
    from mecanav.model import compiled

    compiled.warm()


def _controller() -> None:
    from mecanav.control import compiled

    compiled.warm()


def _obstacles() -> None:
    from mecanav.world import compiled

    compiled.warm()


def _sonar() -> None:
    from mecanav.sensing import compiled

    compiled.warm()


def _tracker() -> None:
    from mecanav.perception.kalman import compiled

    compiled.warm()


def _planner() -> None:
    from mecanav.planning.avoidance import priority_compiled

    priority_compiled.warm()


def _health() -> None:
    from mecanav.perception import health_compiled

    health_compiled.warm()


def _wheels() -> None:
    from mecanav.control import reallocation_compiled

    reallocation_compiled.warm()


def _actuation() -> None:
    from mecanav.control import actuation_compiled

    actuation_compiled.warm()


KERNELS: dict[str, Callable[[], None]] = {
    "dynamics (RK4)": _dynamics,
    "controller (backstepping)": _controller,
    "obstacles (motion)": _obstacles,
    "sonar (ranges)": _sonar,
    "tracker (kalman)": _tracker,
    "planner (priority)": _planner,
    "sensor health monitor": _health,
    "wheel monitor": _wheels,
    "actuation (controller, wheel monitor, RK4)": _actuation,
}
"""Kernel groups by name, each warmed by calling it once."""


_BLAS_MODULE = "scipy.linalg.cython_blas"


@contextlib.contextmanager
def _no_blas_probe() -> Iterator[None]:
    """Make numba's BLAS probe fail at once for the block.

    numba's first dispatch imports ``numba.np.arraymath``, which imports scipy.linalg to learn
    whether ``np.dot`` and friends can be compiled (about 0.25 s). No kernel of mecanav uses
    them (tested), so the probe is answered "no" by a ``None`` entry in ``sys.modules`` for
    the module it imports; the entry is removed afterwards, so scipy.linalg imports normally
    later. If the probe has run already or scipy's BLAS module is loaded, nothing changes.
    """
    if _BLAS_MODULE in sys.modules or "numba.np.arraymath" in sys.modules:
        yield
        return
    sys.modules[_BLAS_MODULE] = None  # type: ignore[assignment]
    try:
        yield
    finally:
        if _BLAS_MODULE in sys.modules and sys.modules[_BLAS_MODULE] is None:
            del sys.modules[_BLAS_MODULE]


_NUMBA_CONFIG_FILE = ".numba_config.yaml"
"""The configuration file numba reads (from the working folder) with yaml, when it is there."""


@contextlib.contextmanager
def _numba_import_without_extras() -> Iterator[None]:
    """Make numba's import skip scipy and yaml for the block, where they are not imported yet.

    numba imports scipy only to check its version (mecanav's requirement on scipy is
    higher), and yaml only to read :data:`_NUMBA_CONFIG_FILE`, so yaml is skipped only when
    that file is not in the working folder. Like :func:`_no_blas_probe`, a ``None`` entry in
    ``sys.modules`` makes the import fail at once, and the entries are removed afterwards, so
    that both import normally later."""
    if "numba" in sys.modules:  # imported already: nothing to skip
        yield
        return
    skipped = [m for m in ("scipy", "yaml") if m not in sys.modules]
    if os.path.exists(_NUMBA_CONFIG_FILE):
        skipped = [m for m in skipped if m != "yaml"]
    for m in skipped:
        sys.modules[m] = None  # type: ignore[assignment]
    try:
        yield
    finally:
        for m in skipped:
            if m in sys.modules and sys.modules[m] is None:
                del sys.modules[m]


def _no_llvm_lock_events() -> int:
    """Unregister the callbacks numba gives llvmlite's lock (returns how many).

    Every call into LLVM (llvmlite's ``ffi``) takes that lock, and numba has llvmlite call
    two functions of its own then, which broadcast its ``numba:llvm_lock`` events: their only
    use is the time spent under the lock in a compilation's statistics (numba's timers,
    which then read 0). A cached kernel's load makes thousands of such calls (its symbols
    are read one by one: 2,920 calls for the tracker's packed tick), so that the callbacks
    took about 45 ms of CPU of the loads and numba's set-up in ``mecanav run`` (medians of
    three processes each way, load 3.8). The lock itself is kept."""
    from llvmlite.binding import ffi

    callbacks = list(getattr(getattr(ffi.lib, "_lock", None), "_cblist", ()))
    for acquire, release in callbacks:
        ffi.unregister_lock_callback(acquire, release)
    return len(callbacks)


def first_dispatch() -> float:
    """numba's import and its one-time set-up of a process (its typing and lowering
    registries, which the first call of any kernel loads), without what the kernels do not
    need: scipy and yaml at the import (:func:`_numba_import_without_extras`), the BLAS probe
    (:func:`_no_blas_probe`) and numba's LLVM-lock events (:func:`_no_llvm_lock_events`);
    returns the seconds it took. No kernel is loaded: the dynamics kernel, which a first call
    would load, is one ``mecanav run`` does not call (its fused actuation steps the
    dynamics). A process that forks afterwards gives its children all of it."""
    t0 = time.perf_counter()
    with _numba_import_without_extras():
        import numba  # noqa: F401
    with _no_blas_probe():
        from numba.core.registry import cpu_target  # (numba.core.base gives the callbacks)

        _no_llvm_lock_events()
        cpu_target.typing_context.refresh()
        cpu_target.target_context.refresh()
    return time.perf_counter() - t0


def byte_compile() -> bool:
    """Write the bytecode of every module of the package next to its source (``__pycache__``),
    so that later processes load it instead of compiling the sources on every start (Python
    writes it itself on import, except where ``PYTHONDONTWRITEBYTECODE`` is set). Returns
    whether every file was compiled; a folder that cannot be written is skipped quietly."""
    import compileall
    import io
    from pathlib import Path

    package = Path(__file__).resolve().parent
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            return bool(compileall.compile_dir(package, quiet=2, workers=1))
        except OSError:
            return False


def warm_all() -> list[tuple[str, float]]:
    """Byte-compile the package, then compile or load every kernel; returns (name, seconds)
    for each step, numba's import after the bytecode."""
    t0 = time.perf_counter()
    byte_compile()
    times = [("bytecode of the package", time.perf_counter() - t0)]
    t0 = time.perf_counter()
    import numba  # noqa: F401  (its import time is part of what every first call pays)

    times.append(("import numba", time.perf_counter() - t0))
    for name, warm in KERNELS.items():
        t0 = time.perf_counter()
        warm()
        times.append((name, time.perf_counter() - t0))
    return times
