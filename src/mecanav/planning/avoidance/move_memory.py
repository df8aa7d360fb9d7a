"""Where moving tracks were going when they ended: ``priority_active``'s memory of *ghosts*.

A moving disc behind the sonars (beyond the side cones' 97.5°) gets no echo; its kalman track
coasts, and the tracker drops it (``track_timeout_s``, a position spread over 1 m, or a merge)
while the disc is still there and still moving. The moment the track ends, the planner would
take that space for empty. This memory keeps, per track slot, the last state of a track that
is surely moving (old and read often enough, faster than ``static_speed_m_s`` and than
``ghost_moving_k`` times its velocity's RMS standard deviation): its id, centre, velocity,
radius, the tick's time and its latest echo's time. When that track is gone from its slot
(the slot empty or holding another id) while its disc, extrapolated at its last velocity,
lies within ``ghost_range_m`` of the robot's rim, it becomes a *ghost* for ``ghost_hold_s``:
its centre extrapolated at that velocity from the kept time, its radius grown by
``ghost_grow_m_s`` per second since the track ended (up to ``ghost_grow_max_m``), handed to
the planner as one more moving track (:func:`with_ghosts`). A ghost is forgotten earlier
when the centre of a live track old and read often enough lies within ``ghost_near_m`` of
the ghost's (the disc has a track again), or when trusted cones that fired with its centre
inside them heard nothing before its surface (plus ``lost_see_m``) on ``lost_see_readings``
readings with no echo from it in between (its place seen free, the stand memory's test).

Everything is over arrays with a leading world axis (N worlds, T slots); no loop over worlds
or tracks.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mecanav.perception.tracks import Tracks, world_column
from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.stand_memory import _looked_at as looked_at

__all__ = ["GHOST_ID", "MoveMemory", "ghost_centres", "ghost_init", "ghost_step", "with_ghosts"]

GHOST_ID = 2 << 40
"""Track identifiers of ghosts start here (slot j: GHOST_ID + j), above the stand memory's
remembered discs and far above any tracker's own identifiers."""


@dataclass(frozen=True)
class MoveMemory:
    """Per-world, per-slot kept moving tracks and ghosts (T: the tracks' capacity)."""

    keep_id: np.ndarray
    """(N, T) int64 id of the surely moving track whose state is kept, -1 none."""
    keep_xy: np.ndarray
    """(N, T, 2) its centre at ``keep_t`` [m]."""
    keep_v: np.ndarray
    """(N, T, 2) its velocity [m/s]."""
    keep_r: np.ndarray
    """(N, T) its radius [m]."""
    keep_t: np.ndarray
    """(N, T) time of the kept state [s]."""
    keep_seen: np.ndarray
    """(N, T) time of its latest echo [s]."""
    ghost_xy: np.ndarray
    """(N, T, 2) ghost centre at ``ghost_t`` [m]."""
    ghost_v: np.ndarray
    """(N, T, 2) ghost velocity [m/s]."""
    ghost_r: np.ndarray
    """(N, T) ghost radius when its track ended [m]."""
    ghost_t: np.ndarray
    """(N, T) time of the ghost's kept state [s]."""
    ghost_end: np.ndarray
    """(N, T) time the ghost's track was found gone [s]."""
    ghost_seen: np.ndarray
    """(N, T) time of the ghost's track's latest echo [s]."""
    until_s: np.ndarray
    """(N, T) time until which the ghost is kept [s] (-inf: none)."""
    seen_free: np.ndarray
    """(N, T) int64 readings that saw the ghost's place free since one last heard an echo
    there."""


def ghost_init(n_worlds: int, capacity: int) -> MoveMemory:
    """Nothing kept, no ghost."""
    n, t = n_worlds, capacity
    return MoveMemory(
        np.full((n, t), -1, dtype=np.int64),
        np.zeros((n, t, 2)),
        np.zeros((n, t, 2)),
        np.zeros((n, t)),
        np.zeros((n, t)),
        np.zeros((n, t)),
        np.zeros((n, t, 2)),
        np.zeros((n, t, 2)),
        np.zeros((n, t)),
        np.zeros((n, t)),
        np.zeros((n, t)),
        np.zeros((n, t)),
        np.full((n, t), -np.inf),
        np.zeros((n, t), dtype=np.int64),
    )


def ghost_centres(m: MoveMemory, t_s: float | np.ndarray) -> np.ndarray:
    """(N, T, 2) the ghosts' centres at ``t_s`` [s] (one time or (N,)), extrapolated at their
    velocity from their kept time [m]."""
    dt = world_column(t_s) - m.ghost_t
    return m.ghost_xy + m.ghost_v * dt[..., None]


def ghost_radii(m: MoveMemory, t_s: float | np.ndarray, o: Any) -> np.ndarray:
    """(N, T) the ghosts' radii at ``t_s`` [s]: the track's, grown by ``ghost_grow_m_s`` per
    second since it ended, up to ``ghost_grow_max_m`` more [m]."""
    since = np.maximum(world_column(t_s) - m.ghost_end, 0.0)
    return m.ghost_r + np.minimum(o.ghost_grow_m_s * since, o.ghost_grow_max_m)


def _radius(tracks: Tracks, default_radius_m: float) -> np.ndarray:
    """(N, T) the tracks' radii [m], ``default_radius_m`` where the table gives none."""
    radius = tracks.radius_m
    if radius is None:
        return np.full(tracks.track_id.shape, default_radius_m)
    return np.nan_to_num(radius, nan=default_radius_m)


def _keep(
    m: MoveMemory,
    tracks: Tracks,
    now: np.ndarray,
    radius: np.ndarray,
    o: Any,
    standing: np.ndarray | None,
) -> tuple:
    """The kept states one tick later (id, centre, velocity, radius, time, latest echo), and
    (N, T) bool: the slots whose kept track is gone (the slot empty or another id); the
    tracks ``standing`` ((N, T) bool, None: none) are neither kept nor keep their state."""
    ids = tracks.track_id
    at_stand = np.zeros(ids.shape, dtype=bool) if standing is None else standing
    sure = (
        geo.surely_moving(tracks, o.static_speed_m_s, o.ghost_moving_k)
        & (ids >= 0)
        & (tracks.n_readings >= o.ghost_min_readings)
        & (tracks.age_s >= o.ghost_min_age_s)
        & ~at_stand
    )
    same = (m.keep_id >= 0) & (ids == m.keep_id)
    gone = (m.keep_id >= 0) & ~same
    # the same track, now slower than static_speed_m_s (or at a standing disc's place): it
    # stands, the planner sees it so
    stands = same & (~(np.nan_to_num(tracks.speed_m_s) >= o.static_speed_m_s) | at_stand)
    keep_id = np.where(sure, ids, np.where(gone | stands, -1, m.keep_id))
    s2 = sure[..., None]
    return (
        keep_id,
        np.where(s2, np.nan_to_num(tracks.position_m), m.keep_xy),
        np.where(s2, np.nan_to_num(tracks.velocity_m_s), m.keep_v),
        np.where(sure, radius, m.keep_r),
        np.where(sure, now, m.keep_t),
        np.where(sure, np.nan_to_num(tracks.last_seen_s), m.keep_seen),
    ), gone


def _near_robot(xy: np.ndarray, r: np.ndarray, pose: np.ndarray, rim_m: float, range_m: float):
    """(N, T) bool: discs (centres ``xy`` (N, T, 2), radii ``r``) whose surface lies within
    ``range_m`` of the robot's rim (robot radius ``rim_m``, pose (N, 3)) [m]."""
    rel = xy - pose[:, None, :2]
    return np.hypot(rel[..., 0], rel[..., 1]) - r - rim_m < range_m


def _reacquired(
    centre: np.ndarray, velocity: np.ndarray, tracks: Tracks, near_m: float, o: Any
) -> np.ndarray:
    """(N, T) bool: some live track old and read often enough (``ghost_min_age_s``,
    ``ghost_min_readings``: a young one may be a stray echo's, and go again) has its centre
    within ``near_m`` of the ghost centre ``centre`` (N, T, 2) [m] and its velocity within
    ``ghost_near_speed_m_s`` of the ghost's ``velocity`` (N, T, 2) [m/s] (the survivor of a
    merge that moves otherwise is another disc's)."""
    live = (
        (tracks.track_id >= 0)
        & (tracks.n_readings >= o.ghost_min_readings)
        & (tracks.age_s >= o.ghost_min_age_s)
    )
    if live.shape[1] == 0:
        return np.zeros(centre.shape[:2], dtype=bool)
    pos = np.nan_to_num(tracks.position_m)
    gap = centre[:, :, None, :] - pos[:, None, :, :]  # (N, T ghosts, T tracks, 2)
    close = np.hypot(gap[..., 0], gap[..., 1]) < near_m
    dv = velocity[:, :, None, :] - np.nan_to_num(tracks.velocity_m_s)[:, None, :, :]
    close &= np.hypot(dv[..., 0], dv[..., 1]) < o.ghost_near_speed_m_s
    return (close & live[:, None, :]).any(axis=2)


def ghost_step(
    m: MoveMemory,
    tracks: Tracks,
    t_s: float | np.ndarray,
    pose: np.ndarray,
    readings: object | None,
    ok: np.ndarray | None,
    geometry: tuple[float, float, float, float],
    o: Any,
    standing: np.ndarray | None = None,
) -> MoveMemory:
    """The memory one tick later.

    Args:
        m: The memory before this tick (its capacity the tracks').
        tracks: This tick's tracker tracks (without remembered discs or ghosts).
        t_s: Time [s], one for all worlds or (N,).
        pose: (N, 3) robot pose at the reading [m, m, rad].
        readings: This tick's sonar readings (None: none).
        ok: (N, S) bool, the sensors the health monitor trusts (None: all).
        geometry: (half the cone angle [rad], the sonars' farthest range [m], the radius of a
            track the table gives none for [m], the robot's radius [m]).
        o: ``priority_active``'s options (``ghost_*``, ``lost_see_*``, ``static_speed_m_s``).
        standing: (N, T) bool, the tracks at a standing disc's place, never kept (None:
            none; ``ghost_standing_m``).
    """
    half_fov, range_max, default_r, rim = geometry
    now = np.broadcast_to(world_column(t_s), tracks.track_id.shape)
    (kid, kxy, kv, kr, kt, kseen), gone = _keep(
        m, tracks, now, _radius(tracks, default_r), o, standing
    )
    # a kept track gone from its slot, its disc extrapolated near the robot: a ghost
    ahead = m.keep_xy + m.keep_v * (now - m.keep_t)[..., None]
    start = gone & _near_robot(ahead, m.keep_r, pose, rim, o.ghost_range_m)
    s2 = start[..., None]
    m = replace(
        m,
        ghost_xy=np.where(s2, m.keep_xy, m.ghost_xy),
        ghost_v=np.where(s2, m.keep_v, m.ghost_v),
        ghost_r=np.where(start, m.keep_r, m.ghost_r),
        ghost_t=np.where(start, m.keep_t, m.ghost_t),
        ghost_end=np.where(start, now, m.ghost_end),
        ghost_seen=np.where(start, m.keep_seen, m.ghost_seen),
        until_s=np.where(start, now + o.ghost_hold_s, m.until_s),
    )
    centre = ghost_centres(m, t_s)
    free, heard = looked_at(centre, m.ghost_r, pose, readings, ok, half_fov, range_max,
                            o.lost_see_m)  # fmt: skip
    count = np.where(start | heard, 0, m.seen_free + free)
    until = np.where(count >= o.lost_see_readings, -np.inf, m.until_s)
    until = np.where(_reacquired(centre, m.ghost_v, tracks, o.ghost_near_m, o), -np.inf, until)
    until = np.where(until > now, until, -np.inf)
    count = np.where(until > now, count, 0)
    return replace(
        m, keep_id=kid, keep_xy=kxy, keep_v=kv, keep_r=kr, keep_t=kt, keep_seen=kseen,
        until_s=until, seen_free=count,
    )  # fmt: skip


def with_ghosts(tracks: Tracks, m: MoveMemory, t_s: float | np.ndarray, o: Any) -> Tracks:
    """``tracks`` with the ghosts appended as moving tracks (T more slots: id ``GHOST_ID`` +
    slot, the centre extrapolated to ``t_s``, the kept velocity, a zero covariance (so the
    planner predicts them moving at any speed above ``static_speed_m_s`` and the error floor
    treats them as the moving kalman track they were, from their latest echo), the radius
    grown since the track ended, the readings and age of a long-seen track, direction 0: the
    planner derives the crossing direction from the velocity); ``tracks``
    itself when no ghost is kept."""
    active = m.until_s > world_column(t_s)
    if not active.any():
        return tracks
    n, t = active.shape
    a2 = active[..., None]
    big = np.iinfo(np.int32).max
    v = np.where(a2, m.ghost_v, np.nan)
    extra = {
        "track_id": np.where(active, GHOST_ID + np.arange(t)[None, :], -1).astype(np.int64),
        "position_m": np.where(a2, ghost_centres(m, t_s), np.nan),
        "velocity_m_s": v,
        "covariance": np.zeros((n, t, 4, 4)),
        "age_s": np.where(active, big, 0.0),
        "n_readings": np.where(active, big, 0).astype(tracks.n_readings.dtype),
        "last_seen_s": np.where(active, m.ghost_seen, np.nan),
        "direction": np.zeros((n, t), dtype=tracks.direction.dtype),
    }
    cat = {k: np.concatenate([getattr(tracks, k), x], axis=1) for k, x in extra.items()}
    radius = tracks.radius_m
    if radius is None:
        radius = np.full(tracks.track_id.shape, np.nan)
    ghost_r = np.where(active, ghost_radii(m, t_s, o), np.nan)
    cat["radius_m"] = np.concatenate([radius, ghost_r], axis=1)
    return replace(tracks, **cat)
