"""The strategies of ``priority_active``'s stall recovery: back off, then pass on one side.

A stalled world (:mod:`stall`) has been avoiding without progress along its path: it is in a
pocket of a cluster, or it keeps choosing between two sides. For ``stall_recovery_s`` it is
decided by a priority planner with wider room (``stall_offset_m`` from the path) whose
priority orders are fixed whatever the obstacle:

1. for the first ``backoff_s`` of the recovery it backs off along the path (reversing at half
   speed), else moves toward the chosen side, else goes on, yields or stops;
2. then it passes on the chosen side: the directions toward that side first (the shallowest
   first, so that it keeps progressing where it can), then straight on, yielding, backing off
   and stopping, and only then the directions toward the other side.

The side is chosen when the stall begins (:func:`cluster_side`): the one on which the tracks
ahead (the cluster the robot could not get through) are cleared with the smaller sideways
move from where the robot is, within the recovery's room; a later stall of the same world
takes the other side of the previous one.

The feasibility check is the predictive planner's, over ``stall_horizon_s`` when that is set
(a shorter look ahead lets the robot edge out of a pocket whose way out a 3 s straight motion
would overshoot; every tick checks again): a strategy only reorders what is feasible, it never
makes a motion acceptable that comes within the safety distance over its horizon. One planner per (phase, side)
pair decides for its worlds only.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance import priority_active_margin as margin
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput
from mecanav.planning.avoidance.priority import PriorityPlanner, PriorityState
from mecanav.planning.avoidance.priority_options import (
    BACK,
    ORDER_KEYS,
    STOP,
    YIELD,
)

SIDES = (1.0, -1.0)
"""The sides a recovery may pass on: +1 left of the path, -1 right."""


def side_order(candidates: tuple, side: float, back_first: bool) -> tuple:
    """One priority order over ``candidates`` that passes on ``side`` (+1 left, -1 right),
    backing off first when ``back_first``; special motions the set lacks are left out."""
    dirs = [c for c in candidates if not isinstance(c, str)]
    toward = sorted((d for d in dirs if d * side > 0), key=abs)
    away = sorted((d for d in dirs if d * side < 0), key=abs)
    special = [c for c in (YIELD, BACK, STOP) if c in candidates]
    rest = [c for c in candidates if isinstance(c, str) and c not in special]
    if back_first and BACK in special:
        head = [BACK, *toward, 0.0, *(c for c in special if c != BACK)]
    else:
        head = [*toward, 0.0, *special]
    return (*head, *away, *rest)


def side_orders(candidates: tuple, side: float, back_first: bool) -> dict[str, tuple]:
    """The same order (:func:`side_order`) for every situation of ORDER_KEYS."""
    order = side_order(candidates, side, back_first)
    return dict.fromkeys(ORDER_KEYS, order)


class Detours:
    """The recovery planners, one per (backing off, side), over the candidates of ``base``."""

    def __init__(self, base: PriorityPlanner, options: Any, context: PlannerContext) -> None:
        """``options``: ``priority_active``'s (the stall and cluster fields)."""
        room = replace(
            options,
            max_offset_m=options.stall_offset_m,
            horizon_s=options.stall_horizon_s or options.horizon_s,
        )
        self.planners = {
            (back, side): margin.planner_for(room, context, side_orders(base.names, side, back))
            for back in (True, False)
            for side in SIDES
        }
        for p in self.planners.values():  # choices are candidate indices: the same set
            assert p.names == base.names
        self.o, self.ctx, self.base = options, context, base
        self.clear_m = base.safe_m

    def side(self, inp: PlannerInput, state: PriorityState) -> np.ndarray:
        """(N,) side a stall beginning now would pass on (:func:`cluster_side`, or
        :func:`predicted_side` with ``stall_side_predict_s`` > 0)."""
        o = self.o
        if getattr(o, "stall_side_predict_s", 0.0) > 0.0:
            extra = None
            if inp.tracks is not None and inp.tracks.capacity:
                extra = PriorityPlanner.extra_radius(self.base, inp.tracks)  # reported radii
            return predicted_side(
                inp.tracks, self.ctx, state.progress_s, state.offset_m, self.clear_m,
                o.cluster_ahead_m, o.stall_offset_m, o.min_track_readings,
                o.stall_side_predict_s, o.static_speed_m_s, extra,
                getattr(o, "stall_side_moving_k", 0.0), getattr(o, "stall_side_standing", True),
            )  # fmt: skip
        return cluster_side(
            inp.tracks, self.ctx, state.progress_s, state.offset_m, self.clear_m,
            o.cluster_ahead_m, o.stall_offset_m, o.min_track_readings,
        )  # fmt: skip

    def groups(
        self, recovering: np.ndarray, backing: np.ndarray, side: np.ndarray
    ) -> list[tuple[PriorityPlanner, np.ndarray]]:
        """The planner of each (phase, side) pair and the indices of the worlds it decides
        for, among the ``recovering`` (N,) worlds; ``backing`` (N,) bool, ``side`` (N,) ±1."""
        out = []
        for (back, s), planner in self.planners.items():
            idx = np.flatnonzero(recovering & (backing == back) & (side == s))
            if idx.size:
                out.append((planner, idx))
        return out


def cluster_side(
    tracks: Tracks | None,
    context: PlannerContext,
    progress_s: np.ndarray,
    offset_m: np.ndarray,
    clear_m: float,
    ahead_m: float,
    room_m: float,
    min_readings: int,
) -> np.ndarray:
    """(N,) side (+1 left, -1 right) on which the tracks ahead are passed with the smaller
    sideways move.

    In the path's frame at each world's progress, the tracks from 0.5 m behind to ``ahead_m``
    ahead along the path ask for an offset above their largest lateral position plus
    ``clear_m`` (their assumed radius, the robot's and the clearance) to pass on the left, or
    below their smallest less ``clear_m`` on the right; the side whose offset lies nearer the
    current one ``offset_m`` (N,) [m] wins, a side beyond ``room_m`` only if both are. Without
    tracks ahead: the side opposite the current offset (the other side of what it met).
    """
    n = len(offset_m)
    other = np.where(offset_m > 0.0, -1.0, 1.0)
    if tracks is None or tracks.capacity == 0:
        return other
    _, _, along, lat = _path_frame(tracks, context, progress_s)
    use = tracks.valid & (tracks.n_readings >= min_readings) & (along > -0.5) & (along < ahead_m)
    left = np.max(np.where(use, lat + clear_m, -np.inf), axis=1, initial=-np.inf)
    right = np.min(np.where(use, lat - clear_m, np.inf), axis=1, initial=np.inf)
    cost_left = np.maximum(left - offset_m, 0.0) + np.where(left > room_m, 1e3, 0.0)
    cost_right = np.maximum(offset_m - right, 0.0) + np.where(right < -room_m, 1e3, 0.0)
    side = np.where(cost_left < cost_right, 1.0, np.where(cost_right < cost_left, -1.0, other))
    return np.where(use.any(axis=1), side, other)[:n]


def _path_frame(
    tracks: Tracks, context: PlannerContext, progress_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The path's direction and left normal (N, 2) at each world's progress ``progress_s``
    (N,) [s], and each track's position along and across the path from there (N, T) [m]
    (0 for empty slots)."""
    base = context.reference.sample(progress_s)
    u, normal = geo.frame(base, context.reference.heading == "tangent")
    rel = np.where(np.isfinite(tracks.position_m), tracks.position_m, 0.0) - base.pose[:, None, :2]
    return u, normal, np.sum(rel * u[:, None, :], axis=2), np.sum(rel * normal[:, None, :], axis=2)


def predicted_side(
    tracks: Tracks | None,
    context: PlannerContext,
    progress_s: np.ndarray,
    offset_m: np.ndarray,
    clear_m: float,
    ahead_m: float,
    room_m: float,
    min_readings: int,
    predict_s: float,
    static_speed_m_s: float,
    extra_m: np.ndarray | None = None,
    moving_k: float = 0.0,
    standing: bool = True,
) -> np.ndarray:
    """(N,) side (+1 left, -1 right) of the nearest free lane, each moving track's lateral
    position taken over the time until the robot reaches it.

    The tracks are those :func:`cluster_side` takes (0.5 m behind to ``ahead_m`` ahead), less
    the ones behind the robot (``along`` < 0) that move backward along the path (the robot
    moves away from them). A track at ``along`` metres ahead is reached in
    t = clip(along / v_ref, 0, ``predict_s``) [s] (v_ref: the reference's nominal speed); one
    faster than ``static_speed_m_s`` [m/s] covers the band between its present lateral
    position and the one its velocity predicts at t, widened by ``clear_m`` plus its disc's
    ``extra_m`` (N, T) [m] (how much larger than the assumed radius it is; None: 0) either
    side (a standing one its present position so widened). The lane nearest the robot's offset
    ``offset_m`` (N,) [m] that no band covers is looked for on each side; the side with the
    smaller move wins, a side beyond ``room_m`` only if both are. The side a crossing disc
    moves toward (passing ahead of it) so costs what the disc will have moved by then, the
    side behind it does not, and a track out on the far side of a free lane does not count.
    With ``moving_k`` > 0 the tracks not surely moving (slower than ``static_speed_m_s`` or
    than ``moving_k`` times their velocity's RMS standard deviation: standing discs, as in
    clutter, whose true sizes and neighbours a lane between tracks may not show) also make
    one block from the lowest of their bands to the highest, which no lane crosses, as in
    :func:`cluster_side`. Without such tracks, or with the robot's own lane free (no move
    either way), or, with ``standing`` False, with a track of the cluster slower than
    ``static_speed_m_s`` (a standing disc, or a remembered one): :func:`cluster_side`.
    """
    present = cluster_side(
        tracks, context, progress_s, offset_m, clear_m, ahead_m, room_m, min_readings
    )
    if tracks is None or tracks.capacity == 0:
        return present
    u, normal, along, lat = _path_frame(tracks, context, progress_s)
    vel = np.where(np.isfinite(tracks.velocity_m_s), tracks.velocity_m_s, 0.0)
    v_lat = np.sum(vel * normal[:, None, :], axis=2)
    moving = np.hypot(vel[..., 0], vel[..., 1]) >= static_speed_m_s
    t_s = np.clip(along / context.reference.speed_m_s, 0.0, predict_s)
    later = lat + np.where(moving, v_lat * t_s, 0.0)
    receding = moving & (along < 0.0) & (np.sum(vel * u[:, None, :], axis=2) < 0.0)
    use = tracks.valid & (tracks.n_readings >= min_readings) & (along > -0.5) & (along < ahead_m)
    use &= ~receding
    clear = clear_m + (0.0 if extra_m is None else extra_m)
    lo = np.where(use, np.minimum(lat, later) - clear, np.inf)  # (N, T) bands, unused empty
    hi = np.where(use, np.maximum(lat, later) + clear, -np.inf)
    if moving_k > 0.0:  # the tracks not surely moving make one block, as item 4's cluster
        block = use & ~geo.surely_moving(tracks, static_speed_m_s, moving_k)
        lo = np.concatenate([lo, np.min(np.where(block, lo, np.inf), axis=1)[:, None]], axis=1)
        hi = np.concatenate([hi, np.max(np.where(block, hi, -np.inf), axis=1)[:, None]], axis=1)
    left = _free_lane(offset_m, lo, hi, hi, 1.0)
    right = _free_lane(offset_m, lo, hi, lo, -1.0)
    cost_left = left - offset_m + np.where(left > room_m, 1e3, 0.0)
    cost_right = offset_m - right + np.where(right < -room_m, 1e3, 0.0)
    side = np.where(cost_left < cost_right, 1.0, np.where(cost_right < cost_left, -1.0, present))
    decide = use.any(axis=1) & (cost_left > 0.0)
    if not standing:
        decide &= ~(use & ~moving).any(axis=1)
    return np.where(decide, side, present)


def _free_lane(
    offset_m: np.ndarray, lo: np.ndarray, hi: np.ndarray, edges: np.ndarray, side: float
) -> np.ndarray:
    """(N,) the lateral position nearest ``offset_m`` (N,) [m] toward ``side`` (+1: up, -1:
    down) that lies inside none of the open bands (``lo``, ``hi``) (N, T) [m]: the offset
    itself or one of the bands' ``edges`` (N, T) on that side of it."""
    cand = np.concatenate([offset_m[:, None], edges], axis=1)  # (N, 1 + T)
    inside = (lo[:, None, :] < cand[:, :, None]) & (cand[:, :, None] < hi[:, None, :])
    ok = ~inside.any(axis=2) & np.isfinite(cand) & ((cand - offset_m[:, None]) * side >= 0.0)
    dist = np.where(ok, (cand - offset_m[:, None]) * side, np.inf)
    return offset_m + side * np.min(dist, axis=1)
