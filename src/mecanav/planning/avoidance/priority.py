"""The paper's priority-table avoidance (Table 1) and an improved predictive variant.

How the paper's two distances are read here. The paper says the avoidance "focused on
detecting and evading obstructions in a circle less than 0.5 meters radius around the robot"
and that "the distance between MR and obstacle was more than 500 mm to avoid collision"
(Eq. 20, centre to centre). Both cannot be centre distances: with R = 0.25 m and R_ob = 0.15 m
a centre distance of 0.5 m leaves 0.10 m between the bodies, so a trigger there would fire at
the moment the safety distance is already reached. We read them as two different numbers:

* ``trigger_distance_m`` (0.5 m) is the *measured* distance, robot rim to obstacle surface,
  as a sonar reports it: the avoidance starts when a tracked obstacle's surface, or any sonar
  echo, comes within 0.5 m of the robot's rim (a detection circle of 0.75 m around the centre);
* ``clearance_m`` (0.10 m) is the margin of Eq. 20: a candidate direction is feasible only if,
  moving that way at constant velocity, the robot's centre stays more than
  R + R_ob + clearance = 0.5 m from every tracked obstacle's predicted centre over the horizon.

A world is in one of four modes (``MODES``): tracking the path, avoiding along a chosen
direction, returning to the path, or stopped. The chosen direction is relative to the path's
direction: +90° and +45° to the left, 0° straight on ("keep going and let it pass"), -45° and
-90° to the right, or stop. The robot keeps facing along the path; its Mecanum wheels let it
translate in any direction. Directions within 45° of the path keep the path's progress rate
(the robot speeds up sideways), ±90° moves sideways only, stop holds still.

The reference the controller follows is the path reference at a progress time tau (which
advances only as fast as the robot progresses along the path) plus a world-frame offset d from
the path; both are driven by the chosen direction through an acceleration limit, so the
reference stays smooth. Returning drives d back to zero once the obstacle is passed, i.e. once
nothing is within the trigger distance and the way back is itself feasible (so the robot does
not cut back into the obstacle).

Files: options in ``priority_options.py``, pure geometry in ``geometry.py``; this module holds
the state and mode machine in numpy, the reference of the compiled loops (``kernel = "numba"``,
default: ``priority_kernels.py``, ``priority_rollouts.py``, via ``priority_compiled.py``): the
same formulas in the same order, equal but for rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    path_direction,
    register_planner,
)
from mecanav.planning.avoidance.priority_options import (
    BACK,
    FINE_ORDERS,
    HURRY_ORDERS,
    ORDER_KEYS,
    SPECIAL_MOTIONS,
    STOP,
    TABLE_ORDERS,
    YIELD,
    PredictiveOptions,
    PriorityOptions,
    rate_lateral,
    sort_key,
)
from mecanav.sensing.sonar import sensor_poses
from mecanav.types import AVOIDING, RETURNING, STOPPED, TRACKING, Reference

__all__ = [
    "BACK",
    "FINE_ORDERS",
    "ORDER_KEYS",
    "SPECIAL_MOTIONS",
    "STOP",
    "TABLE_ORDERS",
    "YIELD",
    "PredictiveOptions",
    "PriorityOptions",
    "PriorityPlanner",
    "PriorityState",
]


@dataclass(frozen=True)
class PriorityState:
    """Per-world planner state, arrays with a leading world axis."""

    progress_s: np.ndarray
    """(N,) tau: time on the path reference the robot has progressed to [s]."""
    rate: np.ndarray
    """(N,) current progress rate dtau/dt."""
    offset_m: np.ndarray
    """(N,) lateral offset of the reference from the path, + to the path's left [m]."""
    lateral_m_s: np.ndarray
    """(N,) current rate of change of the offset [m/s]."""
    ref_velocity: np.ndarray
    """(N, 3) reference velocity of the previous tick, for its finite-difference acceleration."""
    mode: np.ndarray
    """(N,) int8 mode."""
    choice: np.ndarray
    """(N,) index of the chosen candidate."""
    order: np.ndarray
    """(N,) index into ORDER_KEYS of the current priority order."""
    held_s: np.ndarray
    """(N,) time since the last choice [s]."""
    hold_offset: np.ndarray
    """(N,) bool: returning, but the way back is blocked, so the offset is held."""


@dataclass(frozen=True)
class Objects:
    """What the feasibility check keeps clear of: the usable tracks (columns 0..T-1), then the
    sonar echoes as standing points (columns T..T+S-1)."""

    pos: np.ndarray
    """(N, O, 2) centre [m]."""
    vel: np.ndarray
    """(N, O, 2) velocity [m/s] (0 for echoes and tracks judged static)."""
    valid: np.ndarray
    """(N, O) bool: the column holds an object."""
    safe_m: np.ndarray
    """(N, O) centre distance each column must keep [m]."""
    n_tracks: int
    """T, the number of track columns."""


class PriorityPlanner:
    """Table 1 avoidance over N worlds (pure functions of :class:`PriorityState`).

    Options are indexed as the candidates (``names``, C of them), then the way back to the path
    (index C), then the current course (index C + 1).
    """

    def __init__(
        self,
        options: PriorityOptions,
        context: PlannerContext,
        orders: dict[str, tuple] | None = None,
    ) -> None:
        """``orders`` replaces the priority orders the headings name (the same candidates)."""
        self.o, self.ctx = options, context
        if orders is None:
            orders = {"fine": FINE_ORDERS, "hurry": HURRY_ORDERS}.get(
                options.headings, TABLE_ORDERS
            )
        names = sorted({c for order in orders.values() for c in order}, key=sort_key)
        self.names = tuple(names)
        rl = [rate_lateral(c) for c in names]
        self.cand_rate = np.array([r for r, _ in rl])
        self.cand_lat = np.array([lat for _, lat in rl])
        self.orders = np.array([[names.index(c) for c in orders[k]] for k in ORDER_KEYS])
        self.stop_index = names.index(STOP)
        self.straight_index = names.index(0.0)
        self.speed = context.reference.speed_m_s
        self.safe_m = context.params.radius_m + options.obstacle_radius_m + options.clearance_m
        self.side_hold_m = getattr(options, "side_hold_m", 0.0)  # [m], 0: sides never held
        self.cross_speed_m_s = getattr(options, "cross_speed_m_s", 0.0)  # [m/s] 0: sign orders
        self.track_radius = getattr(options, "track_radius", "assumed") == "reported"  # own radii
        self.echo_safe_m = context.params.radius_m + options.clearance_m + options.echo_extra_m
        self.trigger_safe_m = self.safe_m + options.trigger_margin_m
        self.return_speed = self.speed * np.tan(np.deg2rad(options.return_angle_deg))
        self.ts = np.linspace(0.0, options.horizon_s, options.horizon_samples)
        # the distinct progress rates of the candidates and the way back (rate 1), then the
        # current course's own rate: options sharing a rate share their reference samples
        self.fixed_rates, group = np.unique(np.append(self.cand_rate, 1.0), return_inverse=True)
        self.rate_group = np.append(group.reshape(-1), len(self.fixed_rates))
        lay = context.sonar_layout
        self.pointing = None if lay is None else np.asarray(lay.pointing_angle_rad, dtype=float)
        self._compiled = None
        if options.kernel == "numba":  # numba loads only when a compiled planner is made
            from mecanav.planning.avoidance.priority_compiled import CompiledTick

            self._compiled = CompiledTick(self)

    def init(self, n_worlds: int) -> PriorityState:
        """All worlds tracking at the start of the path."""
        z = np.zeros(n_worlds)
        return PriorityState(
            progress_s=z.copy(),
            rate=np.ones(n_worlds),
            offset_m=z.copy(),
            lateral_m_s=z.copy(),
            ref_velocity=np.zeros((n_worlds, 3)),
            mode=np.zeros(n_worlds, dtype=np.int8),
            choice=np.full(n_worlds, self.straight_index),
            order=np.zeros(n_worlds, dtype=int),
            held_s=z.copy(),
            hold_offset=np.zeros(n_worlds, dtype=bool),
        )

    def plan(self, state: PriorityState, inp: PlannerInput) -> tuple[PriorityState, PlannerOutput]:
        """One tick: predict every option once, trigger, choose, return, move the reference."""
        if self._compiled is not None:
            fields, out = self._compiled(state, inp)
            return self._compiled.state_of(fields, PriorityState), out
        base = self.ctx.reference.sample(state.progress_s)
        u, normal = self._frame(base)
        u_move = path_direction(base.velocity[:, :2], base.pose[:, 2])
        valid, pos, vel, direction = self._threat_tables(inp, u_move)
        ret_lat = self._return_rate(state.offset_m)
        options = self._options(state, base, normal, ret_lat)
        obj = self._objects(inp, valid, pos, vel)
        closest, t_star = self._predict(state, inp, options, obj)
        feasible, ret_ok, score = self._feasibility(state, inp, options, obj, closest)
        c, t = len(self.names), obj.n_tracks
        straight = (closest[:, self.straight_index, :t], t_star[:, self.straight_index, :t])
        triggered, threat = self._triggered(
            inp, u_move, closest[:, c + 1, :t], straight, valid, pos
        )
        state = self._transition(
            state, triggered, threat, feasible, ret_ok, inp, pos, direction, normal, score
        )
        return self._advance(state, base, u, normal, ret_lat)

    def extra_radius(self, tracks: object) -> np.ndarray:
        """(N, T) how much larger than ``obstacle_radius_m`` each track's disc is [m]: its
        reported radius less the assumed one with ``track_radius = "reported"`` (0 where the
        table reports none), else 0."""
        radius = getattr(tracks, "radius_m", None)
        if not self.track_radius or radius is None:
            return np.zeros(tracks.track_id.shape)
        return np.nan_to_num(radius - self.o.obstacle_radius_m)

    # -- what is predicted --------------------------------------------------------------------

    def _frame(self, base: Reference) -> tuple[np.ndarray, np.ndarray]:
        """Path direction u and its left normal n (N, 2) at the robot's progress."""
        return geo.frame(base, self.ctx.reference.heading == "tangent")

    def _candidate_velocities(self, base_vel: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """(N, C, 2) world velocity of each candidate."""
        along = self.cand_rate[None, :, None] * base_vel[:, None, :2]
        side = (self.cand_lat[None, :, None] * self.speed) * normal[:, None, :]
        return along + side

    def _options(
        self, s: PriorityState, base: Reference, normal: np.ndarray, ret_lat: np.ndarray
    ) -> np.ndarray:
        """(N, C + 2, 2) world velocity of each candidate, the way back and the current course."""
        cand_v = self._candidate_velocities(base.velocity, normal)
        ret_v = base.velocity[:, :2] + ret_lat[:, None] * normal
        cur_v = s.rate[:, None] * base.velocity[:, :2] + s.lateral_m_s[:, None] * normal
        return np.concatenate([cand_v, ret_v[:, None], cur_v[:, None]], axis=1)

    def _threat_tables(
        self, inp: PlannerInput, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Usable tracks: valid (N, T), centre (N, T, 2), velocity (N, T, 2), and crossing
        direction (N, T) relative to the path direction u (N, 2) at the robot's progress."""
        tr = inp.tracks
        if tr is None:
            n = inp.pose.shape[0]
            return (
                np.zeros((n, 0), bool),
                np.zeros((n, 0, 2)),
                np.zeros((n, 0, 2)),
                np.zeros((n, 0)),
            )
        valid = tr.valid & (tr.n_readings >= self.o.min_track_readings)
        pos = np.where(valid[..., None], tr.position_m, 0.0)
        speed = np.where(valid, tr.speed_m_s, 0.0)
        moving = valid & (
            speed >= np.maximum(self.o.static_speed_m_s, 2.0 * geo.velocity_std(tr.covariance))
        )
        vel = np.where(moving[..., None], tr.velocity_m_s, 0.0)
        cross = u[:, None, 0] * vel[..., 1] - u[:, None, 1] * vel[..., 0]
        along = u[:, None, 0] * vel[..., 0] + u[:, None, 1] * vel[..., 1]
        crossing = moving & ~((along < 0.0) & (np.abs(cross) < self.cross_speed_m_s))
        return valid, pos, vel, np.where(crossing, np.sign(cross), 0).astype(np.int8)

    def _echo_points(self, inp: PlannerInput) -> tuple[np.ndarray, np.ndarray]:
        """Each sonar's latest echo as a point on its axis (N, S, 2), and which are near (N, S).

        The robot's body must stay ``clearance_m`` plus ``echo_extra_m`` (the cone's sideways
        uncertainty) from such a point.
        """
        n = inp.pose.shape[0]
        if not self.o.echo_points or inp.ranges is None or self.ctx.sonar_layout is None:
            return np.zeros((n, 0, 2)), np.zeros((n, 0), dtype=bool)
        sensors = sensor_poses(self.ctx.sonar_layout, inp.pose)
        return geo.echo_points(sensors, inp.ranges, self.o.echo_points_range_m)

    def _objects(
        self, inp: PlannerInput, valid: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> Objects:
        """The tracks, then the sonar echoes as standing points."""
        echo_pos, echo_near = self._echo_points(inp)
        n_tracks, n_echoes = pos.shape[1], echo_pos.shape[1]
        extra = self._extra(inp, n_tracks)
        return Objects(
            pos=np.concatenate([pos, echo_pos], axis=1),
            vel=np.concatenate([vel, np.zeros_like(echo_pos)], axis=1),
            valid=np.concatenate([valid, echo_near], axis=1),
            safe_m=np.concatenate(
                [self.safe_m + extra, np.full((len(pos), n_echoes), self.echo_safe_m)], axis=1
            ),
            n_tracks=n_tracks,
        )

    def _extra(self, inp: PlannerInput, n_tracks: int) -> np.ndarray:
        """(N, T) :meth:`extra_radius` of this tick's tracks (N, 0 without perception)."""
        if inp.tracks is None or n_tracks == 0:
            return np.zeros((inp.pose.shape[0], n_tracks))
        return self.extra_radius(inp.tracks)

    def _predict(
        self, s: PriorityState, inp: PlannerInput, options: np.ndarray, obj: Objects
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closest centre distance over the horizon and its time (N, V, O) of every option to
        every object; +inf and 0 where there is no object. Only the (world, object) pairs that
        exist are evaluated, and rollouts are made only for worlds that have one."""
        n, v = options.shape[:2]
        closest = np.full((n, v, obj.valid.shape[1]), np.inf)
        when = np.zeros_like(closest)
        active, row, world, col = geo.pairs(obj.valid)
        if len(world) == 0:
            return closest, when
        p, pos, vel = inp.pose[:, :2], obj.pos[world, col], obj.vel[world, col]
        if self.o.prediction == "path":
            robot = self._rollouts(s, p, active)
            closest[world, :, col], when[world, :, col] = geo.closest_along(
                robot[row], pos, vel, self.ts
            )
        else:
            closest[world, :, col], when[world, :, col] = geo.closest_straight(
                p[world], options[world], pos, vel, self.o.horizon_s
            )
        return closest, when

    def _rollouts(self, s: PriorityState, p: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Robot positions (A, V, M, 2) of the worlds ``active`` over the horizon for every
        option, following the path (see :func:`geometry.rollouts`): each candidate holds its
        progress rate and sideways speed, the way back shrinks the offset at the return speed,
        the current course holds the current rate and sideways speed."""
        a, c = len(active), len(self.names)
        rates = np.concatenate(
            [np.broadcast_to(self.fixed_rates, (a, len(self.fixed_rates))),
             s.rate[active, None]], axis=1,
        )  # fmt: skip
        lat = np.concatenate(
            [np.broadcast_to(self.cand_lat * self.speed, (a, c)), np.zeros((a, 1)),
             s.lateral_m_s[active, None]], axis=1,
        )  # fmt: skip
        return geo.rollouts(
            self.ctx.reference, self.ts, p[active], s.progress_s[active], s.offset_m[active],
            rates, self.rate_group, lat, self.return_speed, c,
        )  # fmt: skip

    # -- decisions ----------------------------------------------------------------------------

    def _clear(
        self,
        closest: np.ndarray,
        now: np.ndarray,
        valid: np.ndarray,
        margin: float,
        safe: np.ndarray | float | None = None,
    ) -> np.ndarray:
        """(N, V) bool: over the horizon, nothing comes closer than its safety distance (the
        planner's, or ``safe`` per column) plus ``margin`` (or, already inside it, than now)."""
        safe = self.safe_m if safe is None else safe
        return geo.clear(closest, now, valid, np.asarray(safe + margin))

    def _feasibility(
        self,
        s: PriorityState,
        inp: PlannerInput,
        options: np.ndarray,
        obj: Objects,
        closest: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Feasible candidates (N, C), whether the way back is free (N,), and with
        ``fallback = "best"`` each candidate's worst gap to the safety distance (N, C)."""
        p, c = inp.pose[:, :2], len(self.names)
        now = np.hypot(p[:, None, 0] - obj.pos[..., 0], p[:, None, 1] - obj.pos[..., 1])
        echo_ok = self._echo_free(inp, options)
        keep = self._clear(closest, now, obj.valid, 0.0, obj.safe_m) & echo_ok
        switch = (
            self._clear(closest[:, :c], now, obj.valid, self.o.switch_margin_m, obj.safe_m)
            & echo_ok[:, :c]
        )
        current = np.arange(c)[None, :] == s.choice[:, None]
        corridor = self._within_corridor(s.offset_m)
        feasible = np.where(current, keep[:, :c], switch) & corridor
        score = None
        if self.o.fallback == "best":  # only needed to pick the least bad candidate
            gaps = np.where(obj.valid[:, None, :], closest[:, :c] - obj.safe_m[:, None], np.inf)
            score = np.where(corridor, np.min(gaps, axis=2, initial=np.inf), -np.inf)
        return feasible, keep[:, c], score

    def _echo_free(self, inp: PlannerInput, velocities: np.ndarray) -> np.ndarray:
        """(N, V) bool: no sonar echo closer than echo_margin_m around each motion direction
        (standing still is never blocked)."""
        n, c = velocities.shape[:2]
        if inp.ranges is None or self.pointing is None:
            return np.ones((n, c), dtype=bool)
        return geo.echo_free(
            self.pointing,
            inp.pose[:, 2],
            inp.ranges,
            velocities,
            self.o.echo_margin_m,
            np.deg2rad(self.o.echo_cone_deg),
        )

    def _triggered(
        self,
        inp: PlannerInput,
        u: np.ndarray,
        course: np.ndarray,
        straight: tuple[np.ndarray, np.ndarray],
        valid: np.ndarray,
        pos: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(N,) bool trigger and (N,) index of the most threatening track.

        Args:
            inp: This tick's input.
            u: (N, 2) path direction at the robot's progress.
            course: (N, T) closest approach to each track on the current course [m].
            straight: (closest approach, its time) (N, T) each, going straight on along the path.
            valid: (N, T) usable tracks; pos: (N, T, 2) their centres.
        """
        p = inp.pose[:, :2]
        if not valid.shape[1]:  # no tracks (no perception): nothing triggers
            return np.zeros(p.shape[0], dtype=bool), np.zeros(p.shape[0], int)
        rel = pos - p[:, None, :]
        ahead = np.sum(rel * u[:, None, :], axis=2) > -0.1  # not yet passed
        extra = self._extra(inp, valid.shape[1])
        rim = (
            np.hypot(rel[..., 0], rel[..., 1]) - self.ctx.params.radius_m - self.o.obstacle_radius_m
        ) - extra
        rim = np.where(valid & ahead, rim, np.inf)
        measured = rim < self.o.trigger_distance_m
        score = rim
        safe = self.safe_m + extra
        if self.o.trigger == "predicted":
            mature = inp.tracks.age_s >= self.o.min_track_age_s
            close = valid & ahead & mature & (course < self.trigger_safe_m + extra)
            measured = measured | close
            score = np.where(close, course - safe, rim)
        # the threat is the track that blocks going straight on soonest, else the nearest trigger
        blocking = valid & ahead & (straight[0] < safe)
        soonest = np.argmin(np.where(blocking, straight[1], np.inf), axis=1)
        nearest = np.argmin(np.where(measured, score, np.inf), axis=1)
        return measured.any(axis=1), np.where(blocking.any(axis=1), soonest, nearest)

    def _order_for(
        self,
        inp: PlannerInput,
        threat: np.ndarray,
        pos: np.ndarray,
        direction: np.ndarray,
        normal: np.ndarray,
        held: np.ndarray | None = None,
    ) -> np.ndarray:
        """(N,) index into ORDER_KEYS for the threatening track's crossing direction (or side)."""
        n = inp.pose.shape[0]
        if pos.shape[1] == 0:
            return np.full(n, 2)
        rows = np.arange(n)
        d = direction[rows, threat]
        side = geo.path_side(self.ctx.reference.points_m, pos[rows, threat], held, self.side_hold_m)
        young = inp.tracks.age_s[rows, threat] < self.o.min_track_age_s
        d = np.where(young, 0, d)  # a direction from a track this young is not yet trusted
        still = np.where(young, np.where(side > 0, 4, 5), np.where(side > 0, 2, 3))
        order = np.where(d > 0, 0, np.where(d < 0, 1, still))
        if not self.o.escape:
            return order
        rel = pos[rows, threat] - inp.pose[:, :2]
        gap = np.hypot(rel[:, 0], rel[:, 1]) - self.ctx.params.radius_m - self.o.obstacle_radius_m
        gap = gap - self._extra(inp, pos.shape[1])[rows, threat]
        u = np.column_stack([normal[:, 1], -normal[:, 0]])  # the path direction
        ahead = np.sum(rel * u, axis=1) > 0.0
        close = (
            (inp.tracks.age_s[rows, threat] < self.o.escape_age_s)
            & ahead
            & (gap < self.o.escape_distance_m)
        )
        return np.where(close, np.where(side > 0, 6, 7), order)

    def _choose(
        self, order: np.ndarray, feasible: np.ndarray, score: np.ndarray | None = None
    ) -> np.ndarray:
        """(N,) first feasible candidate of each world's priority order; if none, stop, or with
        ``fallback = "best"`` the candidate of largest ``score`` (N, C) (first in the order on
        a tie)."""
        rows = np.arange(len(order))
        ranked = self.orders[order]
        ok = np.take_along_axis(feasible, ranked, axis=1)
        first = ranked[rows, np.argmax(ok, axis=1)]
        if self.o.fallback == "best" and score is not None:
            least_bad = ranked[rows, np.argmax(np.take_along_axis(score, ranked, axis=1), axis=1)]
        else:
            least_bad = np.full(len(order), self.stop_index)
        return np.where(ok.any(axis=1), first, least_bad)

    def _within_corridor(self, offset: np.ndarray) -> np.ndarray:
        """(N, C) bool: the candidate does not move the robot farther out than max_offset_m."""
        outward = self.cand_lat[None, :] * np.sign(offset)[:, None] > 0
        return ~(outward & (np.abs(offset)[:, None] >= self.o.max_offset_m))

    def _return_rate(self, offset: np.ndarray) -> np.ndarray:
        """(N,) lateral speed back toward the path: at the return angle, easing in the last 0.1 m."""
        top = self.speed * np.tan(np.deg2rad(self.o.return_angle_deg))
        return -np.sign(offset) * np.minimum(top, np.abs(offset) * top / 0.1)

    def _transition(
        self,
        s: PriorityState,
        triggered: np.ndarray,
        threat: np.ndarray,
        feasible: np.ndarray,
        ret_ok: np.ndarray,
        inp: PlannerInput,
        pos: np.ndarray,
        direction: np.ndarray,
        normal: np.ndarray,
        score: np.ndarray | None = None,
    ) -> PriorityState:
        """Mode changes of every world, as masks.

        A trigger while tracking or returning fixes the priority order from the threatening
        track and takes its first feasible candidate. While avoiding or stopped, the first
        feasible candidate of that order is taken again whenever the current one becomes
        infeasible or has been held for ``min_hold_s`` (so the robot always moves along the
        highest-priority direction that is free). Once nothing triggers and the way back is
        free, the robot returns; back on the path it tracks again.
        """
        rows = np.arange(len(s.mode))
        dt = self.ctx.control_period_s
        engaged = (s.mode == AVOIDING) | (s.mode == STOPPED)
        start = triggered & ~engaged
        still_ok = feasible[rows, s.choice] & (s.choice != self.stop_index)
        due = engaged & ((s.held_s >= self.o.min_hold_s) | ~still_ok)
        rechoose = start | due
        fresh = rechoose & triggered  # the threat's crossing direction as it is estimated now
        kept = geo.held_order(s.order, s.offset_m, engaged, self.side_hold_m)
        order = np.where(fresh, self._order_for(inp, threat, pos, direction, normal, kept), s.order)
        choice = np.where(rechoose, self._choose(order, feasible, score), s.choice)
        changed = rechoose & ((choice != s.choice) | start)
        held = np.where(changed, 0.0, s.held_s + dt)
        mode = np.where(rechoose, np.where(choice == self.stop_index, STOPPED, AVOIDING), s.mode)
        clear = engaged & ~triggered & ret_ok & (s.held_s >= self.o.min_hold_s)
        mode = np.where(clear, RETURNING, mode)
        back = (np.abs(s.offset_m) < 0.005) & (np.abs(s.lateral_m_s) < 0.02)
        mode = np.where((mode == RETURNING) & back & (np.abs(s.rate - 1.0) < 0.02), TRACKING, mode)
        hold = (mode == RETURNING) & ~ret_ok
        return replace(
            s, mode=mode.astype(np.int8), choice=choice, order=order, held_s=held, hold_offset=hold
        )

    def _advance(
        self,
        s: PriorityState,
        base: Reference,
        u: np.ndarray,
        normal: np.ndarray,
        ret_lat: np.ndarray,
    ) -> tuple[PriorityState, PlannerOutput]:
        """Drive rate and offset toward the mode's targets and build the reference."""
        dt = self.ctx.control_period_s
        avoiding, stopped = s.mode == AVOIDING, s.mode == STOPPED
        target_rate = np.where(avoiding, self.cand_rate[s.choice], np.where(stopped, 0.0, 1.0))
        target_lat = np.where(avoiding, self.cand_lat[s.choice] * self.speed, 0.0)
        returning = (s.mode == RETURNING) & ~s.hold_offset
        target_lat = np.where(returning, ret_lat, target_lat)
        dv = self.o.accel_m_s2 * dt
        rate = s.rate + np.clip(target_rate - s.rate, -dv / self.speed, dv / self.speed)
        lat = s.lateral_m_s + np.clip(target_lat - s.lateral_m_s, -dv, dv)
        tracking = s.mode == TRACKING
        offset = np.where(tracking, 0.0, s.offset_m)
        lat = np.where(tracking, 0.0, lat)
        rate = np.where(tracking, 1.0, rate)
        pose = base.pose.copy()
        pose[:, :2] += offset[:, None] * normal
        vel = base.velocity * rate[:, None]
        turn = vel[:, 2]  # the frame turns with the desired heading
        vel[:, :2] += lat[:, None] * normal - (offset * turn)[:, None] * u
        acc = (vel - s.ref_velocity) / dt
        new = replace(
            s,
            progress_s=s.progress_s + rate * dt,
            rate=rate,
            offset_m=offset + lat * dt,
            lateral_m_s=lat,
            ref_velocity=vel,
        )
        return new, PlannerOutput(
            Reference(pose, vel, acc), u, s.mode.astype(np.int8), progress_s=s.progress_s
        )


@register_planner("priority", PriorityOptions)
def _priority(options: PriorityOptions, context: PlannerContext) -> PriorityPlanner:
    return PriorityPlanner(options, context)


@register_planner("priority_predictive", PredictiveOptions)
def _predictive(options: PredictiveOptions, context: PlannerContext) -> PriorityPlanner:
    return PriorityPlanner(options, context)
