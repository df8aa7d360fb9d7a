"""What each world has seen around it: a record of free space over world-frame bearing sectors.

The circle around the robot is cut into B equal bearing sectors, fixed in the world frame
(sector k is centred on bearing (k + ½)·2π/B). For each world and sector the record keeps the
distance from the robot's centre out to which that bearing was last verified free
(``free_m``), the time of that observation (``seen_s``) and whether it ended on an echo
(``echo``).

* Observing: a sensor that fired and that the health monitor trusts updates the sectors whose
  centre lies inside its cone: an echo at range r verifies r (plus the mount radius) and marks
  the sector occupied there; silence verifies the sensor's full range. A sensor that did not
  fire, or that is not trusted, leaves its sectors as they were (its silence is no evidence).
  Sectors outside every cone are never updated by that reading: what falls between the cones
  stays unseen.
* Ageing: between observations the verified distance shrinks by the robot's own motion toward
  the sector and by the speed an unseen obstacle is assumed to move at (``unseen_speed_m_s``),
  so free space that has not been looked at for a while stops counting as free.

All functions are pure, over arrays with a leading world axis; the cost is O(N·S·B) per reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.model.kinematics import wrap_angle


@dataclass(frozen=True)
class SectorRecord:
    """Free space seen around N worlds over B world-frame bearing sectors."""

    free_m: np.ndarray
    """(N, B) distance from the robot's centre verified free along each sector [m]."""
    seen_s: np.ndarray
    """(N, B) time of each sector's latest observation [s] (-inf: never)."""
    echo: np.ndarray
    """(N, B) bool: the latest observation ended on an echo (the sector is occupied there)."""


def sector_bearings(n_sectors: int) -> np.ndarray:
    """(B,) world-frame bearing of each sector's centre [rad]."""
    return (np.arange(n_sectors) + 0.5) * (2.0 * np.pi / n_sectors)


def empty_record(n_worlds: int, n_sectors: int, free_m: float = 0.0) -> SectorRecord:
    """A record in which nothing has been seen yet (but ``free_m`` taken as free all round)."""
    return SectorRecord(
        free_m=np.full((n_worlds, n_sectors), float(free_m)),
        seen_s=np.full((n_worlds, n_sectors), -np.inf),
        echo=np.zeros((n_worlds, n_sectors), dtype=bool),
    )


def cone_cover(
    heading: np.ndarray, pointing: np.ndarray, n_sectors: int, half_fov_rad: float
) -> np.ndarray:
    """(N, S, B) bool: sector b's centre lies inside sensor s's cone for robot heading (N,)."""
    axis = heading[:, None] + pointing[None, :]
    diff = wrap_angle(sector_bearings(n_sectors)[None, None, :] - axis[..., None])
    return np.abs(diff) <= half_fov_rad


def observe(
    rec: SectorRecord,
    t_s: float,
    heading: np.ndarray,
    ranges_m: np.ndarray,
    fired: np.ndarray,
    ok: np.ndarray | None,
    pointing: np.ndarray,
    mount_radius_m: float,
    half_fov_rad: float,
    range_max_m: float,
) -> SectorRecord:
    """The record after one reading of S sensors.

    Args:
        rec: The record before the reading.
        t_s: Time of the reading [s].
        heading: (N,) robot heading at the reading [rad].
        ranges_m: (N, S) range of each sensor [m], NaN for no echo.
        fired: (N, S) bool, the sensors that produced a reading.
        ok: (N, S) bool, the sensors the health monitor trusts (None: all).
        pointing: (S,) body-frame heading of each sensor's axis [rad].
        mount_radius_m: Distance of the sensors from the robot's centre [m].
        half_fov_rad: Half the cone angle [rad].
        range_max_m: Farthest range a silent sensor verifies [m].
    """
    usable = fired if ok is None else fired & ok
    if not usable.any():
        return rec
    echo = np.isfinite(ranges_m)
    dist = mount_radius_m + np.where(echo, np.minimum(ranges_m, range_max_m), range_max_m)
    cover = cone_cover(heading, pointing, rec.free_m.shape[1], half_fov_rad) & usable[..., None]
    # several cones over one sector: the nearest verified distance wins
    candidates = np.where(cover, dist[..., None], np.inf)
    nearest = np.argmin(candidates, axis=1)
    seen_dist = np.take_along_axis(candidates, nearest[:, None, :], axis=1)[:, 0, :]
    seen_echo = np.take_along_axis(echo, nearest, axis=1)
    hit = cover.any(axis=1)
    return SectorRecord(
        free_m=np.where(hit, seen_dist, rec.free_m),
        seen_s=np.where(hit, t_s, rec.seen_s),
        echo=np.where(hit, seen_echo, rec.echo),
    )


def age(
    rec: SectorRecord, velocity: np.ndarray, dt_s: float, unseen_speed_m_s: float
) -> SectorRecord:
    """The record ``dt_s`` later: each sector's verified distance shrinks by the robot's motion
    toward it (world velocity (N, 2 or 3) [m/s]) and by ``unseen_speed_m_s``."""
    b = sector_bearings(rec.free_m.shape[1])
    toward = velocity[:, 0, None] * np.cos(b)[None, :] + velocity[:, 1, None] * np.sin(b)[None, :]
    shrink = (np.maximum(toward, 0.0) + unseen_speed_m_s) * dt_s
    return SectorRecord(np.maximum(rec.free_m - shrink, 0.0), rec.seen_s, rec.echo)


def confidence(rec: SectorRecord, t_s: float, range_m: float) -> np.ndarray:
    """(N, B) free-space confidence in [0, 1]: the verified free distance as a fraction of
    ``range_m`` (0 for a sector never seen)."""
    seen = np.isfinite(rec.seen_s) & (rec.seen_s <= t_s)
    return np.where(seen, np.clip(rec.free_m / range_m, 0.0, 1.0), 0.0)


def verified_ahead(
    rec: SectorRecord,
    direction: np.ndarray,
    half_width_m: float,
    lookahead_m: float,
    t_s: float = 0.0,
    known_s: float = 0.0,
) -> np.ndarray:
    """(N,) distance along ``direction`` (N, 2, unit) out to which a corridor of half-width
    ``half_width_m`` is verified free, capped at ``lookahead_m`` [m].

    A sector at angle a from the direction (taken at its edge nearest the direction) bounds the
    corridor where its unverified part begins inside it: at free·cos a, if free·|sin a| is
    within the half-width. Sectors behind the robot do not bound it, nor do sectors whose
    latest observation ended on an echo while it is still within ``known_s`` (what is there is
    known, and the avoidance keeps clear of it; what it hides is not on the way).
    """
    n_sec = rec.free_m.shape[1]
    heading = np.arctan2(direction[:, 1], direction[:, 0])
    a = np.abs(wrap_angle(sector_bearings(n_sec)[None, :] - heading[:, None]))
    a = np.maximum(a - np.pi / n_sec, 0.0)
    free = rec.free_m
    known = rec.echo & (rec.seen_s >= t_s - known_s)
    inside = (a < 0.5 * np.pi) & (free * np.sin(a) < half_width_m) & ~known
    bound = np.where(inside, free * np.cos(a), np.inf)
    return np.minimum(np.min(bound, axis=1), lookahead_m)


def stale_within(
    rec: SectorRecord, direction: np.ndarray, window_rad: float, need_m: float
) -> np.ndarray:
    """(N,) bool: some sector within ``window_rad`` of ``direction`` (N, 2) has less than
    ``need_m`` verified free."""
    heading = np.arctan2(direction[:, 1], direction[:, 0])
    a = np.abs(wrap_angle(sector_bearings(rec.free_m.shape[1])[None, :] - heading[:, None]))
    return np.any((a <= window_rad) & (rec.free_m < need_m), axis=1)
