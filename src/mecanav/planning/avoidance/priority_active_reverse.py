"""Holding moving tracks that move away near the robot, for ``priority_active``: a disc seen
moving may turn round.

The predictive planner extrapolates every track at its estimated velocity over the horizon. A
patrolling disc turns round at the ends of its beat, and a tracker's velocity follows a turn
only after a lag (longer still when the turn happens in a sector no cone covers): for that
time the track keeps moving away while the disc comes back. Near the robot that is exactly
when it matters.

:func:`reversal_mask` picks the moving tracks near the robot that move away from it (relative to
the robot's own motion);
:func:`held` predicts them standing where they are now, grown by the distance they would come
back during the tracker's lag. A standing disc lies between where the disc is if it goes on
and where it is if it turns round; the planner keeps clear of it and, having no crossing
direction for it, passes it by the side of the path its centre lies on. Tracks coming toward
the robot are predicted as before: turned round, they would go away. Every world is handled
alike and on its own; the table keeps its shape.

Tried and not kept: a reversed copy of each such track next to it (the copy, moving toward the
robot, became the threat the priority order was chosen from, and the robot passed behind the
copy, i.e. alongside the real disc; see docs/methods/priority_active.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance import geometry as geo

__all__ = ["held", "reversal_mask"]


def reversal_mask(
    tracks: Tracks,
    position_m: np.ndarray,
    velocity_m_s: np.ndarray,
    robot_radius_m: float,
    range_m: float,
    opening_m_s: float,
    static_speed_m_s: float,
    min_readings: int,
    min_age_s: float,
) -> np.ndarray:
    """(N, T) bool: the tracks to hold.

    A track qualifies when it is usable (``min_readings`` readings, ``min_age_s`` old), moving
    (speed at least ``static_speed_m_s`` and twice its velocity's standard deviation), its
    surface within ``range_m`` of the robot's rim, and it is moving away from the robot: its
    velocity relative to the robot's has a component of more than ``opening_m_s`` along the
    line from the robot's centre to it (a disc keeping pace beside the robot is not held).

    Args:
        tracks: This tick's track table.
        position_m: (N, 2) the robot's centre [m].
        velocity_m_s: (N, 2) the robot's velocity [m/s].
        robot_radius_m: The robot's radius [m].
        range_m: Rim-to-surface distance within which a track qualifies [m].
        opening_m_s: Least speed at which a track moves away from the robot [m/s].
        static_speed_m_s: Tracks slower than this are taken as standing [m/s].
        min_readings: Readings a track needs [-].
        min_age_s: Age a track needs [s].
    """
    valid = tracks.valid & (tracks.n_readings >= min_readings) & (tracks.age_s >= min_age_s)
    speed = np.where(valid, tracks.speed_m_s, 0.0)
    moving = valid & (
        speed >= np.maximum(static_speed_m_s, 2.0 * geo.velocity_std(tracks.covariance))
    )
    rel = np.where(valid[..., None], tracks.position_m - position_m[:, None, :], 0.0)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    radius = np.zeros(dist.shape) if tracks.radius_m is None else np.nan_to_num(tracks.radius_m)
    gap = dist - robot_radius_m - radius
    vel = np.where(moving[..., None], tracks.velocity_m_s - velocity_m_s[:, None, :], 0.0)
    opening = np.sum(rel * vel, axis=-1) > opening_m_s * dist
    return moving & opening & (gap < range_m)


def held(tracks: Tracks, mask: np.ndarray, lag_s: float, default_radius_m: float) -> Tracks:
    """The table ``tracks`` with the tracks ``mask`` (N, T) held where they are: velocity 0
    (crossing direction unknown) and radius grown by the distance the track's speed covers in
    ``lag_s`` [s] (how far the disc may come back before its track shows the turn). A table
    without radii takes ``default_radius_m`` [m] for every track."""
    speed = np.where(mask, tracks.speed_m_s, 0.0)
    radius = tracks.radius_m
    if radius is None:
        radius = np.where(tracks.valid, default_radius_m, np.nan)
    return replace(
        tracks,
        velocity_m_s=np.where(mask[..., None], 0.0, tracks.velocity_m_s),
        direction=np.where(mask, 0, tracks.direction).astype(tracks.direction.dtype),
        radius_m=radius + speed * lag_s,
    )
