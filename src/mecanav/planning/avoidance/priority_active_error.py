"""``priority_active``'s error floor for moving tracks: a disc widened by how wrong tracks are.

The Kalman tracks are further off their discs than their covariance says: about 0.1 m where
the covariance says 0.02 m while they take echoes (successive echoes of one disc do not have
independent errors), and 0.18–0.27 m after 0.5–2 s without one (docs/perception.md, "how wrong
the tracks are"). A margin drawn from the covariance (:mod:`priority_active_margin`) inherits
its over-confidence. With ``track_error_m`` or ``track_error_rate_m_s`` > 0 each Kalman track
the planner predicts moving (speed at least ``static_speed_m_s`` and ``track_error_moving_k``
times its velocity's RMS standard deviation; every one with
``track_error_tracks = "all"``) grows instead by

    min(track_error_max_m, track_error_m + track_error_rate_m_s · (t − last_seen_s))

through the planner's per-track extra radius (the input the reported radius and the
covariance margin use), so the kernels are unchanged. Tracks without a covariance (the
oracle's, the remembered standing discs) are not widened. The time ``t`` is the tick's, set
by :meth:`ErrorFloorPlanner.plan` and by :meth:`ErrorFloorPlanner.at` (for the decisions
read before the planner's own: giving way, the way to the goal).

Nor are, with ``track_error_standing_m`` >= 0 (the default), the tracks at a standing disc's
place (the stand memory's test, handed over by :meth:`ErrorFloorPlanner.at`): in static
clutter most tracks the planner predicts moving are standing discs' with a false speed. Off
by default: ``track_error_hold_s`` (a track widened only once it has been surely moving for
that long: :class:`MovingRun`, kept in the method's state), ``track_error_max_speed_m_s`` and
``track_error_stale_s``; and ``track_path_fraction`` (a track widened only once its centre
moves on its own path, :mod:`track_path`, handed over by :meth:`ErrorFloorPlanner.at`, with
``track_error_path_m`` its floor's base then). Where a track lies (the robot's pose handed
over by :meth:`ErrorFloorPlanner.at` and each plan call), all off by default:
``track_error_near_m`` fades the floor and the covariance margin with the track's distance
from the robot's rim, ``track_error_behind_m`` raises the floor of a track behind every cone
(beyond ``track_error_behind_deg`` of the heading), and ``uncertainty_behind`` keeps the
covariance margin to those tracks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput
from mecanav.planning.avoidance.priority import PriorityState
from mecanav.planning.avoidance.priority_active_margin import MarginPlanner

__all__ = [
    "ErrorFloorPlanner",
    "MovingRun",
    "error_floor",
    "moving_run",
    "wants_floor",
]


@dataclass(frozen=True)
class MovingRun:
    """Since when each track slot's track has been surely moving, tick after tick."""

    track_id: np.ndarray
    """(N, T) the slots' track ids the runs belong to (-1: empty)."""
    since_s: np.ndarray
    """(N, T) time the track's current run of surely moving ticks began [s] (NaN: not
    surely moving this tick)."""


def moving_run(
    prev: MovingRun | None,
    tracks: Any,
    t_s: float | np.ndarray,
    static_speed_m_s: float,
    moving_k: float,
    max_speed_m_s: float = np.inf,
) -> MovingRun:
    """The runs of ``prev`` (None: none yet) carried on to the table ``tracks`` at the tick's
    time ``t_s`` [s]: a run goes on while its slot holds the same track and it is still
    surely moving (:func:`mecanav.planning.avoidance.geometry.surely_moving`), begins at
    ``t_s`` for a track that just became so, and ends (NaN) otherwise."""
    ids = np.asarray(tracks.track_id)
    moving = geo.surely_moving(tracks, static_speed_m_s, moving_k, max_speed_m_s) & (ids >= 0)
    now = np.broadcast_to(np.reshape(t_s, (-1, 1)), ids.shape)
    if prev is not None and prev.track_id.shape == ids.shape:
        began = np.where(prev.track_id == ids, prev.since_s, np.nan)
    else:
        began = np.full(ids.shape, np.nan)
    since = np.where(moving, np.where(np.isnan(began), now, began), np.nan)
    return MovingRun(track_id=ids.copy(), since_s=since)


def error_floor(
    tracks: Any,
    t_s: float | np.ndarray,
    base_m: float,
    rate_m_s: float,
    max_m: float,
    static_speed_m_s: float | None,
    moving_k: float = 0.0,
    max_speed_m_s: float = np.inf,
    stale_s: float = np.inf,
    moving_for_s: np.ndarray | None = None,
    hold_s: float = 0.0,
) -> np.ndarray:
    """(N, T) extra radius [m] of each track: ``base_m`` + ``rate_m_s`` times its time since
    its latest echo, up to ``max_m``.

    Args:
        tracks: the table (``velocity_m_s``, ``covariance``, ``last_seen_s``).
        t_s: the tick's time [s], one for all worlds or (N,).
        base_m: margin of a track that took an echo this tick [m].
        rate_m_s: growth per second without an echo [m/s].
        max_m: the largest margin [m].
        static_speed_m_s: tracks slower than this get none (None: every track).
        moving_k: ... and those slower than this many of their velocity's RMS standard
            deviations [-].
        max_speed_m_s: ... and those faster than this [m/s] (with ``static_speed_m_s``).
        stale_s: ... and those without an echo for longer than this [s] (with
            ``static_speed_m_s``).
        moving_for_s: (N, T) how long each track has been surely moving [s] (NaN: not;
            None: not known, every track counts as long enough).
        hold_s: ... and those surely moving for less than this [s] (with
            ``static_speed_m_s``).

    Returns:
        (N, T) extra radius [m], 0 where the track has no covariance or stands.
    """
    since = np.reshape(t_s, (-1, 1)) - tracks.last_seen_s
    margin = np.minimum(max_m, base_m + rate_m_s * np.maximum(np.nan_to_num(since), 0.0))
    kalman = np.isfinite(tracks.covariance[..., 0, 0])
    if static_speed_m_s is not None:
        kalman &= geo.surely_moving(tracks, static_speed_m_s, moving_k, max_speed_m_s)
        kalman &= ~(since > stale_s)
        if hold_s > 0.0 and moving_for_s is not None:
            kalman &= np.nan_to_num(moving_for_s, nan=-1.0) >= hold_s
    return np.where(kalman, margin, 0.0)


def wants_floor(options: Any) -> bool:
    """Whether ``options`` ask for the error floor."""
    return (
        getattr(options, "track_error_m", 0.0) > 0.0
        or getattr(options, "track_error_rate_m_s", 0.0) > 0.0
    )


class ErrorFloorPlanner(MarginPlanner):
    """:class:`PriorityPlanner` whose tracks' extra radius adds :func:`error_floor` (and the
    covariance margin of :class:`MarginPlanner` with ``uncertainty_sigma`` > 0)."""

    def __init__(
        self, options: Any, context: PlannerContext, orders: dict[str, tuple] | None = None
    ) -> None:
        super().__init__(options, context, orders)
        self.now_s: float | np.ndarray = 0.0
        """The tick's time [s] the margins are taken at."""
        self.run: MovingRun | None = None
        """Since when the tracks have been surely moving (``track_error_hold_s`` > 0)."""

        self.standing: np.ndarray | None = None
        """(N, T) bool: the tracks at a standing disc's place, not widened (None: none)."""
        self.on_path: np.ndarray | None = None
        """(N, T) bool: the tracks that move on their own path (:mod:`track_path`; None: not
        known, with ``track_path_fraction`` 0)."""
        self.robot_pose: np.ndarray | None = None
        """(N, 3) the robot's pose [m, m, rad] the margins fade with (``track_error_near_m``)
        and the tracks behind it are found from (``track_error_behind_m``)."""

    def at(
        self,
        t_s: float | np.ndarray,
        run: MovingRun | None = None,
        standing: np.ndarray | None = None,
        on_path: np.ndarray | None = None,
        robot_pose: np.ndarray | None = None,
    ) -> None:
        """Take the margins at the time ``t_s`` [s] from now on, with the tracks' runs of
        surely moving ticks ``run``, the tracks at a standing disc's place ``standing`` and
        those that move on their own path ``on_path`` ((N, T) bool) and the robot's pose
        ``robot_pose`` ((N, 3) [m, m, rad]; all of the worlds the planner is handed next)."""
        self.now_s = t_s
        self.run = run
        self.standing = standing
        self.on_path = on_path
        self.robot_pose = robot_pose

    def _standing(self, ids: np.ndarray) -> np.ndarray:
        """(N, T) bool :attr:`standing` for a table of track ids ``ids`` (False where not
        known)."""
        return _fit(self.standing, ids.shape)

    def _path_base(
        self, ids: np.ndarray, tracks: Any
    ) -> tuple[np.ndarray | float, np.ndarray | bool]:
        """The floor's base [m] per track of the table ``tracks`` (its track ids ``ids``), the
        tracks behind the robot's cones raised by ``track_error_behind_m``, and whether the
        moving test on the track's path lets it be widened ((N, T) each; True with
        ``track_path_fraction`` 0 or ``track_path_gate`` off)."""
        o = self.o
        start = o.track_error_m + self._behind(tracks)
        if o.track_path_fraction <= 0.0:
            return start, np.True_
        ok = _fit(self.on_path, ids.shape)
        base = np.where(ok, np.maximum(start, o.track_error_path_m), start)
        return base, ok if o.track_path_gate else np.True_

    def _behind(self, tracks: Any) -> np.ndarray | float:
        """(N, T) ``track_error_behind_m`` [m] for the tracks behind every cone
        (:meth:`_behind_mask`), else 0 (0 everywhere with ``track_error_behind_m`` 0)."""
        o = self.o
        mask = self._behind_mask(tracks) if o.track_error_behind_m > 0.0 else None
        return 0.0 if mask is None else np.where(mask, o.track_error_behind_m, 0.0)

    def _behind_mask(self, tracks: Any) -> np.ndarray | None:
        """(N, T) bool: the tracks whose centre lies beyond ``track_error_behind_deg`` of the
        robot's heading, behind every cone (None without the robot's pose for the table's
        worlds)."""
        pose = self.robot_pose
        pos = np.asarray(tracks.position_m)
        if pose is None or pose.shape[0] != pos.shape[0]:
            return None
        rel = pos - pose[:, None, :2]
        bearing = np.arctan2(rel[..., 1], rel[..., 0]) - pose[:, None, 2]
        off = np.abs(wrap_angle(np.nan_to_num(bearing)))
        return off > np.deg2rad(self.o.track_error_behind_deg)

    def moving_for(self, tracks: Any) -> np.ndarray | None:
        """(N, T) how long each track of ``tracks`` has been surely moving [s] (NaN: not, or
        not known for a table of other worlds or slots than the run's); None with
        ``track_error_hold_s`` 0."""
        if self.o.track_error_hold_s <= 0.0:
            return None
        ids = np.asarray(tracks.track_id)
        out = np.full(ids.shape, np.nan)
        run = self.run
        if run is None or run.track_id.shape[0] != ids.shape[0]:
            return out
        t = min(run.track_id.shape[1], ids.shape[1])  # (the remembered discs come after)
        now = np.reshape(self.now_s, (-1, 1))
        same = run.track_id[:, :t] == ids[:, :t]
        out[:, :t] = np.where(same, now - run.since_s[:, :t], np.nan)
        return out

    def plan(self, state: PriorityState, inp: PlannerInput) -> tuple[PriorityState, Any]:
        """:meth:`PriorityPlanner.plan` at the time and robot position of ``inp``."""
        self.now_s = inp.t_s
        self.robot_pose = np.asarray(inp.pose)
        return super().plan(state, inp)

    def extra_radius(self, tracks: object) -> np.ndarray:
        """(N, T) the reported radius's extra, the covariance margin (if on) and the error
        floor [m]."""
        o = self.o
        reach = super() if o.uncertainty_sigma > 0.0 else super(MarginPlanner, self)
        base = reach.extra_radius(tracks)
        moving = o.static_speed_m_s if o.track_error_tracks == "moving" else None
        ids = np.asarray(tracks.track_id)
        start_m, on_path = self._path_base(ids, tracks)
        floor = error_floor(
            tracks, self.now_s, start_m, o.track_error_rate_m_s, o.track_error_max_m,
            moving, o.track_error_moving_k, o.track_error_max_speed_m_s, o.track_error_stale_s,
            self.moving_for(tracks), o.track_error_hold_s,
        )  # fmt: skip
        floor = np.where(self._standing(ids) | ~on_path, 0.0, floor)
        behind_only = o.uncertainty_sigma > 0.0 and o.uncertainty_behind
        if o.track_error_near_m <= 0.0 and not behind_only:
            return base + floor
        reported = super(MarginPlanner, self).extra_radius(tracks)
        margin = base - reported
        if behind_only:  # (the covariance margin only where no cone reaches, as the floor
            # not at a standing disc's place)
            mask = self._behind_mask(tracks)
            margin = margin if mask is None else np.where(mask, margin, 0.0)
            margin = np.where(self._standing(ids), 0.0, margin)
        return reported + (margin + floor) * self._near(tracks, reported)

    def _near(self, tracks: Any, extra: np.ndarray) -> np.ndarray | float:
        """(N, T) share of the margins a track gets by its distance from the robot: 1 with its
        disc (``obstacle_radius_m`` + ``extra`` [m]) within ``track_error_near_m`` of the
        robot's rim, 0 beyond twice that, linear between (1 everywhere with 0, or without the
        robot's position for the table's worlds)."""
        near = self.o.track_error_near_m
        pose = self.robot_pose
        pos = np.asarray(tracks.position_m)
        if near <= 0.0 or pose is None or pose.shape[0] != pos.shape[0]:
            return 1.0
        xy = pose[:, :2]
        centre = np.hypot(*np.moveaxis(pos - xy[:, None, :], -1, 0))
        gap = centre - self.ctx.params.radius_m - self.o.obstacle_radius_m - extra
        return np.clip(2.0 - np.nan_to_num(gap, nan=np.inf) / near, 0.0, 1.0)


def _fit(mask: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
    """(N, T) bool ``mask`` (of the tracker's slots) for a table of ``shape`` (N, T'): False
    where not known (None, other worlds, or the remembered discs' columns after the slots)."""
    out = np.zeros(shape, dtype=bool)
    if mask is not None and mask.shape[0] == shape[0]:
        t = min(mask.shape[1], shape[1])
        out[:, :t] = mask[:, :t]
    return out
