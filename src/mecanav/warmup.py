"""Compile every numba kernel ahead of time, so that the first run pays no compile time.

numba compiles a kernel on its first call and keeps the machine code in its disk cache
(``cache=True``); later processes load it from there. ``mecanav warmup`` (and ``make demo``)
calls each kernel once on a tiny input. A kernel is compiled again after its source file
changes.
"""

from __future__ import annotations

import time
from collections.abc import Callable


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


KERNELS: dict[str, Callable[[], None]] = {
    "dynamics (RK4)": _dynamics,
    "controller (backstepping)": _controller,
    "obstacles (motion)": _obstacles,
    "sonar (ranges)": _sonar,
    "tracker (kalman)": _tracker,
    "planner (priority)": _planner,
    "sensor health monitor": _health,
    "wheel monitor": _wheels,
}
"""Kernel groups by name, each warmed by calling it once."""


def warm_all() -> list[tuple[str, float]]:
    """Compile or load every kernel; returns (name, seconds) for each, numba's import first."""
    t0 = time.perf_counter()
    import numba  # noqa: F401  (its import time is part of what every first call pays)

    times = [("import numba", time.perf_counter() - t0)]
    for name, warm in KERNELS.items():
        t0 = time.perf_counter()
        warm()
        times.append((name, time.perf_counter() - t0))
    return times
