"""The obstacles a velocity-command method avoids: tracks, and optionally raw sonar echoes.

Every method reads the same table built here from :class:`~mecanav.perception.base.Tracks`,
so any tracker serves any method: a track counts once it has absorbed ``min_track_readings``
sonar readings, its disc has the radius the tracker reports (``Tracks.radius_m``: the Kalman
tracker's size estimate, the oracle's true radius) with ``track_radius = "reported"``, or the
one every track is assumed to have (``PlannerContext.obstacle_radius_m``) with ``"assumed"``
or where the table reports none, and its velocity is used only when it is significant (faster than
``static_speed_m_s`` and than twice its standard deviation, where the tracker keeps a
covariance); otherwise it is taken to stand still. With ``echo_points``, each sonar's latest
echo nearer than ``echo_range_m`` is added as a standing disc of ``echo_radius_m`` on the
sensor's axis at the measured range, which covers what the sonars see before a track has
formed (or where a wrong track has drifted away).

The shared layer and its options are described in docs/methods/velocity_command.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput
from mecanav.sensing.sonar import sensor_poses

TRACK_RADII = ("reported", "assumed")
"""The values of ``ObstacleOptions.track_radius`` (and ``ActiveOptions.track_radius``)."""


@dataclass(frozen=True)
class ObstacleOptions:
    """Which tracks and echoes a velocity-command method avoids, and by how much."""

    clearance_m: float = 0.1
    """Margin kept between the robot's rim and an obstacle's surface [m] (the paper's 0.1 m
    safety distance; added to the sum of both radii)."""
    min_track_readings: int = 2
    """Tracks with fewer sonar readings are ignored."""
    static_speed_m_s: float = 0.05
    """Tracks estimated slower than this (or than twice their velocity standard deviation)
    are taken to stand still [m/s]."""
    echo_points: bool = False
    """Also avoid each sonar's latest echo as a standing disc on the sensor's axis."""
    echo_range_m: float = 1.0
    """Echoes farther than this are left to the tracks [m]."""
    echo_radius_m: float = 0.05
    """Radius of the disc put at an echo [m]."""
    track_radius: str = "reported"
    """A track's disc: "reported" (the table's ``radius_m`` where it gives one) or "assumed"
    (``PlannerContext.obstacle_radius_m`` for every track)."""

    def _check_obstacles(self) -> None:
        for name in ("clearance_m", "static_speed_m_s", "echo_radius_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 (got {getattr(self, name)})")
        if not self.echo_range_m > 0:
            raise ValueError(f"echo_range_m: must be > 0 (got {self.echo_range_m})")
        if not isinstance(self.min_track_readings, int) or self.min_track_readings < 1:
            raise ValueError(
                f"min_track_readings: must be an integer >= 1 (got {self.min_track_readings!r})"
            )
        if self.track_radius not in TRACK_RADII:
            raise ValueError(
                f"track_radius: must be one of {', '.join(TRACK_RADII)} (got {self.track_radius!r})"
            )


@dataclass(frozen=True)
class Neighbours:
    """Obstacle discs of N worlds in K slots (tracks first, then echoes), world frame."""

    position_m: np.ndarray
    """(N, K, 2) centres [m] (0 in unused slots)."""
    velocity_m_s: np.ndarray
    """(N, K, 2) velocities [m/s] (0 for standing ones and unused slots)."""
    radius_m: np.ndarray
    """(N, K) radii [m]."""
    valid: np.ndarray
    """(N, K) bool, slots in use."""


def _track_radius(tracks: object, valid: np.ndarray, assumed_m: float, mode: str) -> np.ndarray:
    """(N, T) disc radius of each track slot [m]: the reported one where valid and given."""
    reported = None if tracks is None else getattr(tracks, "radius_m", None)
    if mode == "assumed" or reported is None:
        return np.full(valid.shape, assumed_m)
    given = valid & np.isfinite(reported) & (reported > 0.0)
    return np.where(given, reported, assumed_m)


def neighbours(inp: PlannerInput, context: PlannerContext, options: ObstacleOptions) -> Neighbours:
    """The obstacle table of this tick from the tracks (and the echoes, if asked)."""
    n = inp.pose.shape[0]
    tr = inp.tracks
    if tr is None:
        pos, vel = np.zeros((n, 0, 2)), np.zeros((n, 0, 2))
        valid = np.zeros((n, 0), dtype=bool)
    else:
        valid = tr.valid & (tr.n_readings >= options.min_track_readings)
        pos = np.where(valid[..., None], tr.position_m, 0.0)
        speed = np.where(valid, tr.speed_m_s, 0.0)
        moving = valid & (
            speed >= np.maximum(options.static_speed_m_s, 2.0 * geo.velocity_std(tr.covariance))
        )
        vel = np.where(moving[..., None], tr.velocity_m_s, 0.0)
    radius = _track_radius(tr, valid, context.obstacle_radius_m, options.track_radius)
    if options.echo_points and inp.ranges is not None and context.sonar_layout is not None:
        poses = sensor_poses(context.sonar_layout, inp.pose)
        r = inp.ranges
        near = np.where(np.isnan(r), False, r < options.echo_range_m)
        r = np.where(near, r + options.echo_radius_m, 0.0)
        echo = poses[..., :2] + r[..., None] * np.stack(
            [np.cos(poses[..., 2]), np.sin(poses[..., 2])], axis=-1
        )
        pos = np.concatenate([pos, np.where(near[..., None], echo, 0.0)], axis=1)
        vel = np.concatenate([vel, np.zeros_like(echo)], axis=1)
        radius = np.concatenate([radius, np.full(near.shape, options.echo_radius_m)], axis=1)
        valid = np.concatenate([valid, near], axis=1)
    return Neighbours(pos, vel, radius, valid)


def nearest_first(
    rel_pos: np.ndarray, eligible: np.ndarray, limit: int
) -> tuple[np.ndarray, np.ndarray]:
    """Slot order (N, L) putting each world's eligible neighbours nearest first, at most
    ``limit`` of them, and which of the L columns are in use (N, L).

    L is the largest number in use in any world, so columns that no world needs are dropped.
    """
    d2 = rel_pos[..., 0] * rel_pos[..., 0] + rel_pos[..., 1] * rel_pos[..., 1]
    key = np.where(eligible, d2, np.inf)
    width = int(min(limit, eligible.sum(axis=1).max(initial=0)))
    order = np.argsort(key, axis=1, kind="stable")[:, :width]
    return order, np.take_along_axis(eligible, order, axis=1)


def gather(values: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``values`` (N, K, ...) reordered along the slot axis by ``order`` (N, L)."""
    idx = order.reshape(*order.shape, *([1] * (values.ndim - 2)))
    return np.take_along_axis(values, idx, axis=1)
