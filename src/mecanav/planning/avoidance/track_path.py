"""Whether a track's centre went where its velocity says: a moving test on the track's own path.

A standing disc's Kalman track in clutter often reads a false speed: its echoes slide over
the surface as the robot moves, and the filter takes the slide up as a velocity, while every
echo pulls the centre back to about where it was. A moving disc's track moves. The test kept
here compares, per track slot, how far the track's centre has moved over the last
``window_s`` with how far its present speed would have taken it: a track whose centre moved
at least ``fraction`` of speed × time *moves on its path*.

:class:`PathLog` holds, per world and track slot, the track ids and centres of the last
``SAMPLES`` + 1 samples, one every ``window_s / SAMPLES`` (a ring); :func:`path_step` writes
a sample when one is due and :func:`on_path` reads the test against the oldest sample of the
same track within the window. Batch first: no loop over worlds or tracks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["SAMPLES", "PathLog", "on_path", "path_init", "path_step"]

SAMPLES = 8
"""Sample intervals the window is cut into (the ring keeps one more sample) [-]."""


@dataclass(frozen=True)
class PathLog:
    """Past track ids and centres of every world's track slots (a ring per world)."""

    track_id: np.ndarray
    """(N, T, L) each sample's track id (-1: none)."""
    position_m: np.ndarray
    """(N, T, L, 2) each sample's track centre [m] (NaN: none)."""
    t_s: np.ndarray
    """(N, L) each sample's time [s] (NaN: not written yet)."""
    head: np.ndarray
    """(N,) index of the sample each world writes next."""
    next_s: np.ndarray
    """(N,) time from which the next sample is due [s]."""


def path_init(n_worlds: int, capacity: int, length: int = SAMPLES + 1) -> PathLog:
    """An empty ring of ``length`` samples for ``n_worlds`` worlds of ``capacity`` slots, its
    first sample due at once."""
    return PathLog(
        track_id=np.full((n_worlds, capacity, length), -1, dtype=np.int64),
        position_m=np.full((n_worlds, capacity, length, 2), np.nan),
        t_s=np.full((n_worlds, length), np.nan),
        head=np.zeros(n_worlds, dtype=np.int64),
        next_s=np.full(n_worlds, -np.inf),
    )


def path_step(log: PathLog, tracks: Any, t_s: float | np.ndarray, every_s: float) -> PathLog:
    """``log`` with the table ``tracks`` (``track_id`` (N, T), ``position_m`` (N, T, 2))
    written over the oldest sample of the worlds whose sample is due at the tick's time
    ``t_s`` [s] (one for all worlds or (N,)); the next one due ``every_s`` [s] later."""
    n = log.t_s.shape[0]
    now = np.broadcast_to(np.reshape(t_s, (-1,)), (n,)).astype(float)
    due = np.nonzero(now >= log.next_s - 1e-9)[0]
    if due.size == 0:
        return log
    k = log.head[due]
    ids, pos, ts = log.track_id.copy(), log.position_m.copy(), log.t_s.copy()
    ids[due, :, k] = np.asarray(tracks.track_id)[due]
    pos[due, :, k] = np.asarray(tracks.position_m)[due]
    ts[due, k] = now[due]
    head, next_s = log.head.copy(), log.next_s.copy()
    head[due] = (k + 1) % ids.shape[2]
    next_s[due] = now[due] + every_s
    return PathLog(ids, pos, ts, head, next_s)


def on_path(
    log: PathLog,
    tracks: Any,
    t_s: float | np.ndarray,
    window_s: float,
    min_s: float,
    fraction: float,
) -> np.ndarray:
    """(N, T) bool: the tracks of ``tracks`` (the table :func:`path_step` wrote last) whose
    centre moved at least ``fraction`` of their present speed times the time since their
    oldest sample within ``window_s`` [s] of ``t_s`` [s], that sample at least ``min_s`` [s]
    old (a younger track, or one whose slot held another track before, does not count)."""
    ids = np.asarray(tracks.track_id)
    now = np.reshape(t_s, (-1, 1))
    age = now - log.t_s  # (N, L)
    same = (log.track_id == ids[..., None]) & (ids[..., None] >= 0)
    within = np.nan_to_num(age, nan=np.inf) <= window_s + 1e-9
    usable = same & within[:, None, :]
    ages = np.where(usable, age[:, None, :], -np.inf)  # (N, T, L)
    oldest = np.argmax(ages, axis=2)
    elapsed = np.take_along_axis(ages, oldest[..., None], axis=2)[..., 0]
    known = np.isfinite(elapsed)
    elapsed = np.where(known, elapsed, 0.0)
    then = np.take_along_axis(log.position_m, oldest[..., None, None], axis=2)[:, :, 0]
    moved = np.hypot(*np.moveaxis(np.asarray(tracks.position_m) - then, -1, 0))
    speed = np.nan_to_num(np.hypot(*np.moveaxis(np.asarray(tracks.velocity_m_s), -1, 0)))
    far = np.nan_to_num(moved, nan=-1.0) >= fraction * speed * elapsed
    return known & (elapsed >= min_s - 1e-9) & far
