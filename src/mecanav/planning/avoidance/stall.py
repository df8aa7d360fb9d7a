"""Stall detection and the worlds-subset helpers the recovery runs on.

A world stalls when it is not tracking its path and its progress along the path has not grown
by ``stall_progress_s`` (path time) for ``stall_time_s``. It then recovers for
``stall_recovery_s`` with another strategy (:mod:`detour`: back off, then pass the cluster on
one side with wider room), decided for the stalled worlds only, and their mode is recorded as
``stalled``. Each stall picks its side: the first the side its caller names (see
:func:`detour.cluster_side`), each later one the other side of the previous. The subset is
gathered and scattered back with :func:`take` and :func:`put`, so the recovery costs only what
the stalled worlds need.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from mecanav.types import TRACKING


@dataclass(frozen=True)
class StallState:
    """Per-world progress watch."""

    best_progress_s: np.ndarray
    """(N,) progress at the last real gain [s of path time]."""
    since_s: np.ndarray
    """(N,) time since that gain while not tracking [s]."""
    recover_s: np.ndarray
    """(N,) recovery time left [s] (0: not recovering)."""
    count: np.ndarray | None = None
    """(N,) int64 stalls so far (None: 0 everywhere)."""
    side: np.ndarray | None = None
    """(N,) side the current (or latest) recovery passes on: +1 left of the path, -1 right
    (None: +1 everywhere)."""


def stall_init(n_worlds: int) -> StallState:
    """No world stalled."""
    z = np.zeros(n_worlds)
    return StallState(
        z.copy(), z.copy(), z.copy(), np.zeros(n_worlds, dtype=np.int64), np.ones(n_worlds)
    )


def stall_step(
    s: StallState,
    progress_s: np.ndarray,
    mode: np.ndarray,
    dt_s: float,
    stall_time_s: float,
    stall_progress_s: float,
    recovery_s: float,
    first_side: np.ndarray | None = None,
    alternate: bool = True,
) -> StallState:
    """The watch one tick later, given this tick's progress (N,) and mode (N,); a world's
    first stall passes on ``first_side`` (N,) (+1 left, -1 right; None: left), a later one on
    the other side of the previous (``alternate``) or on ``first_side`` again."""
    n = len(progress_s)
    count = np.zeros(n, dtype=np.int64) if s.count is None else s.count
    side = np.ones(n) if s.side is None else s.side
    gained = progress_s >= s.best_progress_s + stall_progress_s
    best = np.where(gained, progress_s, s.best_progress_s)
    calm = gained | (mode == TRACKING)
    since = np.where(calm, 0.0, s.since_s + dt_s)
    start = (since >= stall_time_s) & (s.recover_s <= 0.0)
    recover = np.where(start, recovery_s, np.maximum(s.recover_s - dt_s, 0.0))
    best = np.where(start, progress_s, best)
    first = np.ones(n) if first_side is None else first_side
    later = -side if alternate else first
    side = np.where(start, np.where(count == 0, first, later), side)
    count = count + start
    return StallState(best, np.where(start, 0.0, since), recover, count, side)


def take(obj: Any, idx: np.ndarray, n: int) -> Any:
    """``obj`` with every array of leading size ``n`` (in it or its nested dataclasses) cut to
    the rows ``idx``."""
    if isinstance(obj, np.ndarray):
        return obj[idx] if obj.ndim and obj.shape[0] == n else obj
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {f.name: take(getattr(obj, f.name), idx, n) for f in dataclasses.fields(obj)}
        return dataclasses.replace(obj, **changes)
    return obj


def put(obj: Any, idx: np.ndarray, part: Any, n: int) -> Any:
    """``obj`` with the rows ``idx`` of its arrays (leading size ``n``) replaced by ``part``'s."""
    if isinstance(obj, np.ndarray):
        if not (obj.ndim and obj.shape[0] == n) or part is None:
            return obj
        out = obj.copy()
        out[idx] = part
        return out
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {
            f.name: put(getattr(obj, f.name), idx, getattr(part, f.name), n)
            for f in dataclasses.fields(obj)
        }
        return dataclasses.replace(obj, **changes)
    return obj
