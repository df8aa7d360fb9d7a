"""What comes from behind: ``priority_active``'s rear look and its giving way to an overtaker.

No sonar looks behind ±97.5° of the heading, and the priority table only reacts to tracks
ahead of the robot, so an obstacle faster than the robot that follows its path runs into it
from behind. Two per-world policies, over arrays with a leading world axis:

* **Rear look** (:func:`look_step`). The visibility record (:mod:`sectors`) knows how much
  free space is verified in the sectors behind the direction of travel. When some sector
  within ``rear_window_deg`` of straight back has had less than ``rear_need_m`` verified (and
  no fresh echo there) for ``rear_stale_s``, the reference heading turns by
  ``rear_look_deg`` (90°: a side sonar then looks straight back, the other straight ahead)
  along a smooth half-cosine in ``rear_turn_s``, while the base keeps translating along its
  path; it holds there at least ``rear_hold_s``, as long as the rear is stale or a track
  behind is closing in, and turns back. Looks start only while the robot tracks its path or
  gives way (never while it avoids something ahead); with ``rear_clear_m`` (off by default),
  neither while something lies near ahead (:func:`near_ahead`).
* **Giving way** (:func:`threats` and :func:`impose`). A track behind the robot, closing in
  along the path faster than ``give_way_closing_m_s``, that would reach the robot within
  ``give_way_horizon_s`` with a lateral separation below the safety distance (robot radius +
  track radius + clearance) plus ``give_way_margin_m``, makes the world give way: the
  predictive planner's state is set to avoiding, along the candidate direction that moves the
  reference toward an offset that clears the track's predicted line on the side nearer the
  current offset, then straight on (which holds the offset) once there. The planner's own
  feasibility check still decides every tick (an infeasible candidate is replaced by the
  first feasible one of the side's priority order), and once the track has gone past (it is
  ahead by more than the safety distance plus the trigger distance), or its predicted time to
  pass has run out when the sonars lost it, the world is released and returns to its path
  through the planner's own return, which waits until the way back is free of the
  overtaker's predicted motion. Near the goal, a track blocks only if it is due before the
  reference reaches its goal, and at the goal only a blocking track keeps the world giving
  way (a track of a standing disc with a false speed behind a robot that has stopped at its
  goal had kept it giving way there until the time ran out).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance import sectors as sec
from mecanav.types import AVOIDING, RETURNING, TRACKING

__all__ = [
    "GiveWayState",
    "LookState",
    "frame_at",
    "free_to_impose",
    "give_way_init",
    "give_way_step",
    "impose",
    "look_init",
    "look_step",
    "near_ahead",
    "rear_stale",
    "threats",
]

LEFT_ORDER, RIGHT_ORDER = 3, 2
"""Indices into ``ORDER_KEYS`` of the orders that pass on the left ("static_right") and on
the right ("static_left")."""


@dataclass(frozen=True)
class LookState:
    """Per-world rear look."""

    stale_s: np.ndarray
    """(N,) time the rear sectors have been stale without a break [s]."""
    looking: np.ndarray
    """(N,) bool: a look is under way (turning, holding or about to turn back)."""
    look_s: np.ndarray
    """(N,) time since the current look began [s]."""
    gain: np.ndarray
    """(N,) fraction of the turn in use [-], 0 (path heading) to 1 (``rear_look_deg``)."""
    side: np.ndarray
    """(N,) side of the turn: +1 counter-clockwise (the left sonar looks back), -1 clockwise."""


@dataclass(frozen=True)
class GiveWayState:
    """Per-world giving way to an overtaking track."""

    active: np.ndarray
    """(N,) bool: the world is giving way."""
    side: np.ndarray
    """(N,) side it gives way to: +1 left of the path, -1 right."""
    target_m: np.ndarray
    """(N,) offset from the path it moves to [m], + left."""
    until_s: np.ndarray
    """(N,) time up to which it keeps giving way without a new threat [s]."""


def look_init(n_worlds: int) -> LookState:
    """No look under way; the first look will turn counter-clockwise."""
    z = np.zeros(n_worlds)
    return LookState(
        z.copy(), np.zeros(n_worlds, dtype=bool), z.copy(), z.copy(), -np.ones(n_worlds)
    )


def give_way_init(n_worlds: int) -> GiveWayState:
    """No world giving way."""
    z = np.zeros(n_worlds)
    return GiveWayState(np.zeros(n_worlds, dtype=bool), np.ones(n_worlds), z.copy(), z - np.inf)


def rear_stale(
    rec: sec.SectorRecord,
    travel: np.ndarray,
    window_rad: float,
    need_m: float,
    t_s: float,
    known_s: float,
) -> np.ndarray:
    """(N,) bool: some sector within ``window_rad`` of straight back from ``travel`` (N, 2,
    unit) has less than ``need_m`` verified free, and no echo there younger than ``known_s``
    (what an echo shows is a track, not an unseen sector)."""
    back = np.arctan2(-travel[:, 1], -travel[:, 0])
    a = np.abs(wrap_angle(sec.sector_bearings(rec.free_m.shape[1])[None, :] - back[:, None]))
    known = rec.echo & (rec.seen_s >= t_s - known_s)
    return np.any((a <= window_rad) & (rec.free_m < need_m) & ~known, axis=1)


def near_ahead(
    tracks: object | None,
    rec: sec.SectorRecord,
    pose: np.ndarray,
    travel: np.ndarray,
    rim_m: float,
    within_m: float,
    t_s: float,
    known_s: float,
) -> np.ndarray:
    """(N,) bool: something lies ahead within ``within_m`` of the robot's rim (robot radius
    ``rim_m``): a track whose surface (its reported radius) is that near in the half-plane
    ahead of the direction of travel ``travel`` (N, 2, unit), or an echo younger than
    ``known_s`` that near in a sector within 90° of it. A look would turn the forward sonars
    away from it."""
    heading = np.arctan2(travel[:, 1], travel[:, 0])
    a = np.abs(wrap_angle(sec.sector_bearings(rec.free_m.shape[1])[None, :] - heading[:, None]))
    fresh = rec.echo & (rec.seen_s >= t_s - known_s)
    near = np.any(fresh & (a < 0.5 * np.pi) & (rec.free_m - rim_m < within_m), axis=1)
    if tracks is None or tracks.capacity == 0:
        return near
    valid = tracks.valid
    pos = np.where(valid[..., None], tracks.position_m, 0.0)
    rel = pos - pose[:, None, :2]
    ahead = np.sum(rel * travel[:, None, :], axis=2) > 0.0
    radius = np.zeros(valid.shape) if tracks.radius_m is None else tracks.radius_m
    gap = np.hypot(rel[..., 0], rel[..., 1]) - rim_m - np.nan_to_num(radius)
    return near | np.any(valid & ahead & (gap < within_m), axis=1)


def look_step(
    s: LookState,
    stale: np.ndarray,
    may_start: np.ndarray,
    may_go_on: np.ndarray,
    watch: np.ndarray,
    prefer_side: np.ndarray | None,
    o: object,
    dt_s: float,
) -> tuple[LookState, np.ndarray, np.ndarray]:
    """The look one tick later, and its heading offset [rad] and rate [rad/s] (N,) each.

    Args:
        s: The look before the tick.
        stale: (N,) bool, the rear sectors are stale now (:func:`rear_stale`).
        may_start: (N,) bool, a look may begin (the world tracks its path or gives way).
        may_go_on: (N,) bool, a look under way may go on (else it turns back).
        watch: (N,) bool, a track behind is closing in: the look holds while it does.
        prefer_side: (N,) turn side (+1/-1) a look beginning now takes, 0 for none (None: all
            0): the other side of the previous look's where 0.
        o: ``priority_active``'s options (the ``rear_*`` fields).
        dt_s: Control period [s].
    """
    stale_s = np.where(stale, s.stale_s + dt_s, 0.0)
    start = o.rear_look & ~s.looking & (s.gain <= 0.0) & (stale_s >= o.rear_stale_s) & may_start
    pref = np.zeros_like(s.side) if prefer_side is None else prefer_side
    side = np.where(start, np.where(pref != 0.0, pref, -s.side), s.side)
    look_s = np.where(start, 0.0, s.look_s + dt_s)
    looking = s.looking | start
    done = (look_s >= o.rear_turn_s + o.rear_hold_s) & ~stale & ~watch
    looking = looking & ~done & may_go_on
    stale_s = np.where(looking, 0.0, stale_s)
    rate_g = dt_s / o.rear_turn_s
    step = np.clip(looking * 1.0 - s.gain, -rate_g, rate_g)
    gain = s.gain + step
    amp = np.deg2rad(o.rear_look_deg)
    offset = side * amp * 0.5 * (1.0 - np.cos(np.pi * gain))
    rate = side * amp * 0.5 * np.pi * np.sin(np.pi * (s.gain + 0.5 * step)) * step / dt_s
    return LookState(stale_s, looking, look_s, gain, side), offset, rate


def threats(
    tracks: object,
    base_xy: np.ndarray,
    u: np.ndarray,
    normal: np.ndarray,
    pose: np.ndarray,
    velocity: np.ndarray,
    offset_m: np.ndarray,
    safe_m: np.ndarray,
    o: object,
    remaining_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tracks behind closing in on the robot, in the path's frame at its progress.

    Args:
        tracks: This tick's :class:`~mecanav.perception.tracks.Tracks` (T slots).
        base_xy: (N, 2) the path's point at the robot's progress [m].
        u: (N, 2) path direction there; normal: (N, 2) its left normal.
        pose: (N, 3) robot pose; velocity: (N, 3) robot world velocity.
        offset_m: (N,) the reference's offset from the path [m], + left.
        safe_m: (N, T) centre distance each track must keep (radii and clearance) [m].
        o: ``priority_active``'s options (``give_way_*``, ``min_track_age_s``,
            ``static_speed_m_s``, ``trigger_distance_m``).
        remaining_s: (N,) path time left to the robot's goal [s] (None: unbounded). A track
            due only after the robot has reached its goal does not block: the robot stops
            there, and a detour so late only walks it off its goal.

    Returns:
        blocking (N, T) bool: closing in, due within the horizon, on a line that meets the
        robot; the band of its lateral position on the path's normal (2, N, T) [m], from the
        smaller to the larger of where it is now and where it is predicted level with the
        robot;
        alongside (N, T) bool: faster than the robot and not yet clear ahead of it, on a line
        within the safety distance plus the margin and 0.15 m; closing (N, T) bool: behind
        and closing in (what the rear look keeps watching); the time until each track is
        predicted clear ahead (N, T) [s] (+inf for those neither blocking nor alongside).
    """
    valid = tracks.valid & (tracks.n_readings >= o.give_way_min_readings)
    valid = valid & (tracks.age_s >= o.min_track_age_s)
    pos = np.where(valid[..., None], tracks.position_m, 0.0)
    vel = np.where(valid[..., None], np.nan_to_num(tracks.velocity_m_s), 0.0)
    # only a track that is surely moving, at a speed an obstacle can have, overtakes
    speed = np.hypot(vel[..., 0], vel[..., 1])
    sure = speed >= np.maximum(o.static_speed_m_s, 2.0 * geo.velocity_std(tracks.covariance))
    valid = valid & sure & (speed <= o.give_way_max_speed_m_s)
    rel = pos - pose[:, None, :2]
    along = np.sum(rel * u[:, None, :], axis=2)
    lat = np.sum((pos - base_xy[:, None, :]) * normal[:, None, :], axis=2)
    v_along = np.sum(vel * u[:, None, :], axis=2)
    v_lat = np.sum(vel * normal[:, None, :], axis=2)
    robot_along = np.sum(velocity[:, :2] * u, axis=1)
    closing_m_s = v_along - np.maximum(robot_along, 0.0)[:, None]
    faster = closing_m_s > o.give_way_closing_m_s
    closing = valid & faster & (along < 0.0) & (along > -o.give_way_range_m)
    level_s = np.where(closing, -along / np.maximum(closing_m_s, 1e-6), np.inf)
    contact_s = np.maximum(-along - safe_m, 0.0) / np.maximum(closing_m_s, 1e-6)
    horizon_s = np.full(len(pose), o.give_way_horizon_s)
    if remaining_s is not None:
        horizon_s = np.minimum(horizon_s, np.maximum(remaining_s, 0.0))
    due = closing & (contact_s <= horizon_s[:, None])
    lat_level = lat + v_lat * np.minimum(level_s, o.give_way_horizon_s)
    # a track seen from behind by one narrow cone has a poor lateral velocity: the line it
    # is on now counts as much as the one it is predicted on
    lo, hi = np.minimum(lat, lat_level), np.maximum(lat, lat_level)
    off = offset_m[:, None]
    apart = np.maximum(np.maximum(lo - off, off - hi), 0.0)
    blocking = due & (apart < safe_m + o.give_way_margin_m)
    ahead_clear = safe_m + o.trigger_distance_m + 0.1
    near_line = np.abs(lat - offset_m[:, None]) < safe_m + o.give_way_margin_m + 0.15
    alongside = valid & faster & (along > -o.give_way_range_m) & (along < ahead_clear) & near_line
    pass_s = np.where(
        blocking | alongside, (ahead_clear - along) / np.maximum(closing_m_s, 1e-6), np.inf
    )
    return blocking, np.stack([lo, hi]), alongside, closing, pass_s


def give_way_step(
    s: GiveWayState,
    blocking: np.ndarray,
    lat_level: np.ndarray,
    alongside: np.ndarray,
    pass_s: np.ndarray,
    safe_m: np.ndarray,
    offset_m: np.ndarray,
    t_s: float,
    o: object,
    may_start: np.ndarray,
    arrived: np.ndarray | None = None,
) -> GiveWayState:
    """Giving way one tick later, from :func:`threats`' blocking (N, T), lateral bands
    (2, N, T) [m], alongside (N, T) and time to pass (N, T) [s], the tracks' safety distances
    (N, T) [m] and the reference's offset (N,) [m]; a world not giving way begins only where
    ``may_start`` (N,).

    The side is the one whose offset lies nearer the current one (for one track, the side
    away from its line: it never crosses it). Giving way lasts while a track threatens or is
    alongside, and then as long as the latest one's predicted time to pass (at most
    ``give_way_pass_max_s``, at least ``give_way_hold_s``): a track the sonars lose is still
    let past. In the worlds ``arrived`` (N,) (the reference has reached its goal), only a
    blocking track keeps giving way: the wait for a pass and a track alongside end there,
    and the world returns to its goal."""
    if not o.give_way:
        return s
    room = o.give_way_margin_m
    left = np.max(
        np.where(blocking, lat_level[1] + safe_m + room, -np.inf), axis=1, initial=-np.inf
    )
    right = np.min(np.where(blocking, lat_level[0] - safe_m - room, np.inf), axis=1, initial=np.inf)
    cost_left = np.abs(left - offset_m) + np.where(left > o.max_offset_m, 1e3, 0.0)
    cost_right = np.abs(offset_m - right) + np.where(right < -o.max_offset_m, 1e3, 0.0)
    threat = blocking.any(axis=1)
    start = threat & ~s.active & may_start
    nearer = np.where(cost_left <= cost_right, 1.0, -1.0)
    side = np.where(start, nearer, s.side)
    target = np.where(side > 0.0, left, right)
    target = np.clip(target, -o.max_offset_m, o.max_offset_m)
    near = alongside.any(axis=1)
    hold = near | (t_s < s.until_s)
    if arrived is not None:
        hold = hold & ~arrived
    keep = s.active & (threat | hold)
    active = start | keep
    # while it goes on, the target only moves outward: a later, worse estimate of the
    # overtaker's line does not bring the robot back into it
    ratchet = s.active & ~start
    target = np.where(ratchet, side * np.maximum(side * target, side * s.target_m), target)
    target_m = np.where(threat & active, target, s.target_m)
    wait_s = np.clip(
        np.min(np.where(np.isfinite(pass_s), pass_s, np.inf), axis=1, initial=np.inf),
        o.give_way_hold_s,
        o.give_way_pass_max_s,
    )
    wait_s = np.where(np.isfinite(wait_s), wait_s, o.give_way_hold_s)
    until = np.where((threat | near) & active, t_s + wait_s, s.until_s)
    return GiveWayState(active, side, target_m, until)


def impose(
    inner: object,
    gw: GiveWayState,
    where: np.ndarray,
    names: tuple,
) -> object:
    """The predictive planner's state with the worlds ``where`` (N,) set to give way: avoiding
    along the shallowest candidate toward ``gw.side`` that closes the gap to ``gw.target_m``
    (45° beyond 0.15 m, 22.5° beyond 0.02 m; the nearest to those the set has), else straight
    on (which holds the offset), with the side's priority order and a fresh hold."""
    if not where.any():
        return inner
    straight = names.index(0.0)
    steep = {s: _nearest(names, 45.0 * s) for s in (1.0, -1.0)}
    shallow = {s: _nearest(names, 22.5 * s) for s in (1.0, -1.0)}
    need = (gw.target_m - inner.offset_m) * gw.side
    left = gw.side > 0.0
    cand = np.where(
        need > 0.15,
        np.where(left, steep[1.0], steep[-1.0]),
        np.where(need > 0.02, np.where(left, shallow[1.0], shallow[-1.0]), straight),
    )
    mode = np.where(where, AVOIDING, inner.mode).astype(np.int8)
    return replace(
        inner,
        mode=mode,
        choice=np.where(where, cand, inner.choice),
        order=np.where(where, np.where(left, LEFT_ORDER, RIGHT_ORDER), inner.order),
        held_s=np.where(where, 0.0, inner.held_s),
        hold_offset=np.where(where, False, inner.hold_offset),
    )


def free_to_impose(mode: np.ndarray, giving_way: np.ndarray) -> np.ndarray:
    """(N,) bool: the planner's state may be set to give way: it tracks its path or returns
    to it, or it already gives way (it is not avoiding something of its own)."""
    return (mode == TRACKING) | (mode == RETURNING) | giving_way


def _nearest(names: tuple, angle_deg: float) -> int:
    """Index of the direction candidate nearest ``angle_deg`` on the same side."""
    dirs = [
        (abs(c - angle_deg), i)
        for i, c in enumerate(names)
        if not isinstance(c, str) and c * angle_deg > 0
    ]
    return min(dirs)[1]


def frame_at(reference: object, progress_s: np.ndarray) -> tuple[np.ndarray, ...]:
    """The path's point (N, 2), direction and left normal (N, 2 each) at ``progress_s``."""
    base = reference.sample(progress_s)
    u, normal = geo.frame(base, reference.heading == "tangent")
    return base.pose[:, :2], u, normal
