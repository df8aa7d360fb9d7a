"""Where standing tracks last stood: ``priority_active``'s memory of discs a track let go of.

In clutter, the kalman track of a standing disc often stops standing where the disc is: its
echoes slide over the disc's surface as the robot moves (or come from a neighbouring disc),
the track takes that slide up as a velocity and drifts off, or it goes unseen in a blind
sector and expires. The disc is still there. This memory keeps, per track slot, the place a
track last stood at (old enough, read often enough, slower than ``static_speed_m_s``); when
that track is gone from its slot, or no longer stands, its last standing place becomes a
*remembered disc* (its position and radius) for ``lost_hold_s``, handed to the planner as one
more standing track. A remembered disc is forgotten earlier once a trusted sonar that fired
looks at it and hears nothing before its surface (silence within range, or an echo beyond it
by more than ``lost_see_m``) on ``lost_see_readings`` readings with no echo from it in
between (a single silence may be a dropout): its place has been seen free.

Everything is over arrays with a leading world axis (N worlds, T slots); no loop over worlds
or tracks.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance import geometry as geo
from mecanav.sensing.layout import sensor_poses

__all__ = ["StandMemory", "at_standing_place", "memory_init", "memory_step", "with_remembered"]

REMEMBERED_ID = 1 << 40
"""Track identifiers of remembered discs start here (slot j: REMEMBERED_ID + j), far above any
tracker's own identifiers."""


@dataclass(frozen=True)
class StandMemory:
    """Per-world, per-slot standing places and remembered discs (T: the tracks' capacity)."""

    stand_id: np.ndarray
    """(N, T) int64 id of the track whose standing place is kept, -1 none."""
    stand_xy: np.ndarray
    """(N, T, 2) where that track last stood [m]."""
    stand_r: np.ndarray
    """(N, T) its radius there [m]."""
    disc_xy: np.ndarray
    """(N, T, 2) remembered disc centre [m]."""
    disc_r: np.ndarray
    """(N, T) remembered disc radius [m]."""
    until_s: np.ndarray
    """(N, T) time until which the disc is remembered [s] (-inf: none)."""
    seen_free: np.ndarray
    """(N, T) int64 readings that saw the disc's place free since one last heard an echo
    there."""


def memory_init(n_worlds: int, capacity: int) -> StandMemory:
    """Nothing standing, nothing remembered."""
    return StandMemory(
        np.full((n_worlds, capacity), -1, dtype=np.int64),
        np.zeros((n_worlds, capacity, 2)),
        np.zeros((n_worlds, capacity)),
        np.zeros((n_worlds, capacity, 2)),
        np.zeros((n_worlds, capacity)),
        np.full((n_worlds, capacity), -np.inf),
        np.zeros((n_worlds, capacity), dtype=np.int64),
    )


def _standing(tracks: Tracks, o: object) -> np.ndarray:
    """(N, T) bool: the track stands (slower than ``static_speed_m_s`` and than twice its
    velocity's standard deviation would let it tell)."""
    speed = np.where(tracks.valid, tracks.speed_m_s, np.inf)
    return speed < np.maximum(o.static_speed_m_s, 2.0 * geo.velocity_std(tracks.covariance))


def memory_step(
    m: StandMemory,
    tracks: Tracks,
    t_s: float,
    pose: np.ndarray,
    readings: object | None,
    ok: np.ndarray | None,
    half_fov_rad: float,
    range_max_m: float,
    default_radius_m: float,
    o: object,
) -> StandMemory:
    """The memory one tick later.

    Args:
        m: The memory before this tick (its capacity the tracks').
        tracks: This tick's tracks.
        t_s: Time [s].
        pose: (N, 3) robot pose at the reading.
        readings: This tick's sonar readings (None: none).
        ok: (N, S) bool, the sensors the health monitor trusts (None: all).
        half_fov_rad: Half the cone angle [rad].
        range_max_m: Farthest range a silent sonar verifies [m].
        default_radius_m: Radius of a track the table gives none for [m].
        o: ``priority_active``'s options (``lost_*``, ``static_speed_m_s``).
    """
    radius = tracks.radius_m
    if radius is None:
        radius = np.full(tracks.track_id.shape, default_radius_m)
    radius = np.nan_to_num(radius, nan=default_radius_m)
    standing = _standing(tracks, o)
    sure = (
        standing & (tracks.n_readings >= o.lost_min_readings) & (tracks.age_s >= o.lost_min_age_s)
    )
    # the kept track is gone from its slot, or no longer stands: its place is remembered
    lost = (m.stand_id >= 0) & ~((tracks.track_id == m.stand_id) & standing)
    disc_xy = np.where(lost[..., None], m.stand_xy, m.disc_xy)
    disc_r = np.where(lost, m.stand_r, m.disc_r)
    until = np.where(lost, t_s + o.lost_hold_s, m.until_s)
    stand_id = np.where(sure, tracks.track_id, np.where(lost, -1, m.stand_id))
    stand_xy = np.where(sure[..., None], tracks.position_m, m.stand_xy)
    stand_r = np.where(sure, radius, m.stand_r)
    free, heard = _looked_at(disc_xy, disc_r, pose, readings, ok, half_fov_rad, range_max_m,
                             o.lost_see_m)  # fmt: skip
    # a single silence may be a dropout: the place is forgotten after lost_see_readings
    count = np.where(lost | heard, 0, m.seen_free + free)
    until = np.where(count >= o.lost_see_readings, -np.inf, until)
    until = np.where(until > t_s, until, -np.inf)
    count = np.where(until > t_s, count, 0)
    return StandMemory(stand_id, stand_xy, stand_r, disc_xy, disc_r, until, count)


def _looked_at(
    disc_xy: np.ndarray,
    disc_r: np.ndarray,
    pose: np.ndarray,
    readings: object | None,
    ok: np.ndarray | None,
    half_fov_rad: float,
    range_max_m: float,
    see_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(N, T) bool each: a trusted sonar that fired has the disc's centre inside its cone and
    heard nothing before its near surface (plus ``see_m``), within its range (free); or heard
    an echo there (heard)."""
    n, t = disc_r.shape
    none = np.zeros((n, t), dtype=bool)
    if readings is None or t == 0:
        return none, none
    usable = np.asarray(readings.fired, dtype=bool)
    if ok is not None:
        usable = usable & np.asarray(ok, dtype=bool)
    if not usable.any():
        return none, none
    sensors = sensor_poses(readings.layout, pose)  # (N, S, 3)
    rel = disc_xy[:, None, :, :] - sensors[:, :, None, :2]  # (N, S, T, 2)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    bearing = np.arctan2(rel[..., 1], rel[..., 0])
    inside = np.abs(wrap_angle(bearing - sensors[:, :, None, 2])) <= half_fov_rad
    surface = dist - disc_r[:, None, :]
    echo_m = np.where(np.isfinite(readings.ranges_m), readings.ranges_m, np.inf)[..., None]
    look = inside & usable[..., None] & (surface + see_m < range_max_m)
    free = look & (surface + see_m < echo_m)
    return free.any(axis=1), (look & ~free).any(axis=1)


def with_remembered(tracks: Tracks, m: StandMemory, t_s: float) -> Tracks:
    """``tracks`` with the remembered discs appended as standing tracks (T more slots: id
    ``REMEMBERED_ID`` + slot, velocity 0, the readings and age of a long-seen track)."""
    active = m.until_s > t_s
    if not active.any():
        return tracks
    n, t = active.shape
    ids = np.where(active, REMEMBERED_ID + np.arange(t)[None, :], -1).astype(np.int64)
    pos = np.where(active[..., None], m.disc_xy, np.nan)
    radius = tracks.radius_m
    if radius is None:
        radius = np.full(tracks.track_id.shape, np.nan)
    big = np.iinfo(np.int32).max
    extra = {
        "track_id": ids,
        "position_m": pos,
        "velocity_m_s": np.where(active[..., None], np.zeros((n, t, 2)), np.nan),
        "covariance": np.zeros((n, t, 4, 4)),
        "age_s": np.where(active, big, 0.0),
        "n_readings": np.where(active, big, 0).astype(tracks.n_readings.dtype),
        "last_seen_s": np.where(active, t_s, np.nan),
        "direction": np.zeros((n, t), dtype=tracks.direction.dtype),
    }
    cat = {k: np.concatenate([getattr(tracks, k), v], axis=1) for k, v in extra.items()}
    cat["radius_m"] = np.concatenate([radius, np.where(active, m.disc_r, np.nan)], axis=1)
    return replace(tracks, **cat)


def at_standing_place(
    tracks: Tracks, m: StandMemory, t_s: float, default_radius_m: float, near_m: float
) -> np.ndarray:
    """(N, T) bool: the track's disc comes within ``near_m`` [m] of a remembered disc or of
    the place another track stands at (kept in ``m``): what it reports there is likely that
    standing disc's echo, whatever speed its track took up."""
    n, t = tracks.track_id.shape
    if t == 0:
        return np.zeros((n, t), dtype=bool)
    radius = tracks.radius_m
    if radius is None:
        radius = np.full((n, t), default_radius_m)
    radius = np.nan_to_num(radius, nan=default_radius_m)
    remembered = m.until_s > t_s
    other = (m.stand_id >= 0)[:, :, None] & (m.stand_id[:, :, None] != tracks.track_id[:, None, :])
    # places (N, P): the remembered discs, then the standing places (each but the track's own)
    xy = np.concatenate([m.disc_xy, m.stand_xy], axis=1)
    r = np.concatenate([m.disc_r, m.stand_r], axis=1)
    usable = np.concatenate(
        [np.broadcast_to(remembered[:, :, None], (n, t, t)), other], axis=1
    )  # (N, P, T)
    pos = np.nan_to_num(tracks.position_m)
    gap = np.hypot(*(pos[:, None, :, :] - xy[:, :, None, :]).transpose(3, 0, 1, 2))
    gap = gap - r[:, :, None] - radius[:, None, :]
    return tracks.valid & (usable & (gap < near_m)).any(axis=1)
