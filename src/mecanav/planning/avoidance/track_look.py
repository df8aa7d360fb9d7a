"""Looking at a track: ``priority_active`` turns a cone toward a moving track no cone sees.

Six 15° cones leave the gaps between 0°, ±45° and ±90° of the heading and everything behind
±97.5° unseen. A moving disc in a gap echoes only where it grazes a cone's edge, and one
behind is not heard at all: its track coasts or drifts off the disc while it closes in. The
Mecanum base turns its heading independently of its direction of travel, so the look picks,
per world, the nearest moving track that lies outside every cone and would come within
``look_track_range_m`` of the robot's rim within ``look_track_horizon_s``, and turns the
heading until the cone that needs the smallest turn points at it (the turn from the path's
heading at most ``look_track_max_deg``). It keeps that track while it stays near and moving,
for at most ``look_track_hold_s``, following it from cone to cone as it moves, and turns back
to the path's heading when it lets go. The turn is a first-order approach of time constant
``look_track_tau_s`` under a rate limit ``look_track_rate_deg_s`` and an acceleration limit
``look_track_accel_deg_s2``, so the reference heading and its rate stay smooth for the
backstepping controller.

Everything is over arrays with a leading world axis (N worlds, T slots, S sensors); no loop
over worlds, tracks or sensors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.perception.tracks import Tracks

__all__ = ["ARRIVED_DEG", "TrackLook", "look_targets", "track_look_init", "track_look_step"]

ARRIVED_DEG = 5.0
"""A look's hold (``look_track_hold_s``) counts from when its heading is this near its aim
[deg]."""


@dataclass(frozen=True)
class TrackLook:
    """Per-world look at a track."""

    target_id: np.ndarray
    """(N,) int64 id of the track looked at, -1 none."""
    since_s: np.ndarray
    """(N,) time the look has held its aim [s] (0 while it still turns toward it)."""
    offset: np.ndarray
    """(N,) heading offset the look adds [rad]."""
    rate: np.ndarray
    """(N,) its rate [rad/s]."""
    aim: np.ndarray
    """(N,) world heading the look holds while it lasts [rad]."""
    rest_s: np.ndarray
    """(N,) time left before a new look may begin [s]."""
    cone: np.ndarray
    """(N,) int64 the sensor whose axis the look aims at its track."""

    @property
    def busy(self) -> np.ndarray:
        """(N,) bool: a look is under way or its turn has not yet come back."""
        return (self.target_id >= 0) | (self.offset != 0.0) | (self.rate != 0.0)


def track_look_init(n_worlds: int) -> TrackLook:
    """No look under way, heading along the path."""
    z = np.zeros(n_worlds)
    return TrackLook(
        np.full(n_worlds, -1, dtype=np.int64),
        z.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        z.copy(),
        np.zeros(n_worlds, dtype=np.int64),
    )


def _gaps(
    tracks: Tracks, pose: np.ndarray, velocity: np.ndarray, rim_m: float, o: object
) -> tuple[np.ndarray, np.ndarray]:
    """(N, T) each: the rim gap due within the horizon [m] (inf for tracks that are not
    moving or empty) and the world bearing of each track from the robot [rad]."""
    valid = tracks.valid
    rel = np.where(valid[..., None], tracks.position_m - pose[:, None, :2], 0.0)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    radius = o.obstacle_radius_m if tracks.radius_m is None else tracks.radius_m
    radius = np.where(valid, np.nan_to_num(np.asarray(radius, dtype=float), nan=0.0), 0.0)
    gap = dist - rim_m - radius
    v_rel = np.where(valid[..., None], tracks.velocity_m_s - velocity[:, None, :2], 0.0)
    closing = -np.sum(rel * v_rel, axis=-1) / np.maximum(dist, 1e-9)
    due = gap - np.maximum(closing, 0.0) * o.look_track_horizon_s
    speed = np.hypot(tracks.velocity_m_s[..., 0], tracks.velocity_m_s[..., 1])
    moving = valid & (np.nan_to_num(speed, nan=0.0) >= o.static_speed_m_s)
    return np.where(moving, due, np.inf), np.arctan2(rel[..., 1], rel[..., 0])


def look_targets(
    s: TrackLook,
    tracks: Tracks,
    pose: np.ndarray,
    velocity: np.ndarray,
    t_s: float,
    pointing_rad: np.ndarray,
    half_fov_rad: float,
    rim_m: float,
    o: object,
) -> tuple[np.ndarray, np.ndarray]:
    """The track each world looks at this tick: the one held, while its look lasts and the
    track is there, else the nearest moving track outside every cone due within
    ``look_track_range_m`` (and not nearer than ``look_track_min_gap_m``), once the world's
    rest after its previous look is over.

    Args:
        s: The look before the tick.
        tracks: The tracks the planner reads (T slots).
        pose: (N, 3) robot pose; velocity: (N, 3) its world velocity.
        t_s: Time of the tick [s].
        pointing_rad: (S,) the sensors' pointing angles from the heading [rad].
        half_fov_rad: Half the cone's opening [rad].
        rim_m: Robot radius [m].
        o: ``priority_active``'s options (the ``look_track_*`` fields).

    Returns:
        (N,) int64 the target's id (-1 none) and (N,) its world bearing from the robot [rad]
        (0 where none).
    """
    n, cap = tracks.track_id.shape
    if cap == 0:
        return np.full(n, -1, dtype=np.int64), np.zeros(n)
    due, bearing = _gaps(tracks, pose, velocity, rim_m, o)
    off_axis = wrap_angle(bearing[..., None] - pose[:, None, 2:3] - pointing_rad[None, None, :])
    unseen = np.abs(off_axis).min(axis=-1) > half_fov_rad
    off_heading = np.abs(wrap_angle(bearing - pose[:, None, 2]))
    unseen = unseen & (off_heading >= np.deg2rad(o.look_track_min_bearing_deg))
    quiet = (t_s - np.nan_to_num(tracks.last_seen_s, nan=-np.inf)) >= o.look_track_after_s
    near = (due <= o.look_track_range_m) & (due >= o.look_track_min_gap_m)
    fresh = np.where(unseen & quiet & near & (s.rest_s <= 0.0)[:, None], due, np.inf)
    rows = np.arange(n)
    new_slot = np.argmin(fresh, axis=1)
    has_new = np.isfinite(fresh[rows, new_slot])
    same = (tracks.track_id == s.target_id[:, None]) & (s.target_id[:, None] >= 0)
    keep = same.any(axis=1) & (s.since_s < o.look_track_hold_s)
    slot = np.where(keep, np.argmax(same, axis=1), new_slot)
    engaged = keep | has_new
    target = np.where(engaged, tracks.track_id[rows, slot], -1).astype(np.int64)
    return target, np.where(engaged, bearing[rows, slot], 0.0)


def track_look_step(
    s: TrackLook,
    target_id: np.ndarray,
    bearing: np.ndarray,
    heading_now: np.ndarray,
    path_heading: np.ndarray,
    base_heading: np.ndarray,
    pointing_rad: np.ndarray,
    o: object,
    dt_s: float,
) -> TrackLook:
    """The look one tick later. A look that begins aims, once, at the world heading that
    puts its track on the axis of the cone needing the smallest turn from the robot's heading
    (within ``look_track_max_deg`` of the path's heading), and holds that heading while it
    lasts (``look_track_hold_s`` from when it is within :data:`ARRIVED_DEG` of it); with
    ``look_track_follow`` it keeps that cone on the track's present bearing instead. A look
    that ends leaves ``look_track_rest_s`` before the next one.

    Args:
        s: The look before the tick.
        target_id: (N,) the target's id (-1 none); bearing: (N,) its world bearing [rad].
        heading_now: (N,) the robot's heading [rad].
        path_heading: (N,) the reference heading along the path [rad].
        base_heading: (N,) the reference heading with the other offsets of this tick [rad]
            (the look's offset is added to it).
        pointing_rad: (S,) the sensors' pointing angles from the heading [rad].
        o: ``priority_active``'s options (the ``look_track_*`` fields).
        dt_s: Control period [s].
    """
    aims = bearing[:, None] - pointing_rad[None, :]
    within = np.abs(wrap_angle(aims - path_heading[:, None])) <= np.deg2rad(o.look_track_max_deg)
    cost = np.where(within, np.abs(wrap_angle(aims - heading_now[:, None])), np.inf)
    k = np.argmin(cost, axis=1)
    rows = np.arange(len(k))
    begins = (target_id >= 0) & (target_id != s.target_id)
    held = (target_id >= 0) & (target_id == s.target_id)
    begins = begins & np.isfinite(cost[rows, k])
    cone = np.where(begins, k, s.cone)
    if o.look_track_follow:  # the same cone kept on the track's present bearing
        turn = wrap_angle(aims[rows, cone] - path_heading)
        largest = np.deg2rad(o.look_track_max_deg)
        aim = np.where(begins | held, path_heading + np.clip(turn, -largest, largest), s.aim)
    else:
        aim = np.where(begins, aims[rows, k], s.aim)
    engaged = begins | held
    target = np.where(engaged, target_id, -1).astype(np.int64)
    want = np.where(engaged, wrap_angle(aim - base_heading), 0.0)
    err = want - s.offset
    max_rate = np.deg2rad(o.look_track_rate_deg_s)
    desired = np.clip(err / o.look_track_tau_s, -max_rate, max_rate)
    dv = np.deg2rad(o.look_track_accel_deg_s2) * dt_s
    rate = s.rate + np.clip(desired - s.rate, -dv, dv)
    offset = s.offset + 0.5 * (s.rate + rate) * dt_s
    settled = ~engaged & (np.abs(offset) < 1e-4) & (np.abs(rate) < 1e-3)
    offset, rate = np.where(settled, 0.0, offset), np.where(settled, 0.0, rate)
    arrived = np.abs(want - offset) < np.deg2rad(ARRIVED_DEG)
    counting = held & ((s.since_s > 0.0) | arrived)
    since = np.where(counting, s.since_s + dt_s, 0.0)
    ended = (s.target_id >= 0) & ~engaged
    rest = np.where(ended, o.look_track_rest_s, np.maximum(s.rest_s - dt_s, 0.0))
    return TrackLook(target, since, offset, rate, aim, rest, cone)
