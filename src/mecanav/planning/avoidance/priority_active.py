"""``priority_active``: the predictive priority table, turning its sonars where it cannot see.

Six 15° cones cover a quarter of the circle around the robot. An obstacle on a collision
course keeps a constant bearing, so one that comes in from between two cones is not seen until
it is almost in contact. A Mecanum base can turn its heading independently of its direction of
travel; this method uses that freedom to look where it has not looked, and drives no faster
than what it has seen allows. Each tick it

1. ages and updates a per-world record of free space over world-frame bearing sectors
   (:mod:`sectors`): a sector is free only out to what a trusted, fired cone verified, and
   that shrinks with time;
2. runs ``priority_predictive`` (:class:`PriorityPlanner`) unchanged for the direction of travel
   and the mode (with ``reverse_range_m`` > 0, off by default, the moving tracks near the
   robot that move away from it predicted standing and grown, as they may turn round:
   :mod:`priority_active_reverse`; with ``uncertainty_sigma`` > 0, off by default, every track's disc grown
   by its covariance: :mod:`priority_active_margin`; with ``track_error_m`` or
   ``track_error_rate_m_s`` > 0, on by default, every surely moving track's disc grown by an
   error floor and its time without an echo: :mod:`priority_active_error`), and in the
   worlds giving way to a track that overtakes from behind (:mod:`behind`) from a state set
   to avoiding sideways, away from the track's line; with
   ``side_hold_m``, a world out on the side it passes a standing track on keeps that side
   while the track's estimated centre lies near the path (it wobbles across the path line);
3. limits the speed so that the robot can stop, at the deceleration it counts on, within the
   distance that the sectors ahead leave verified: the reference's whole motion (progress along
   the path and offset from it) is slowed alike, so it keeps the path the predictive planner
   checked and only its timing changes;
4. adds a heading scan to the reference heading: an oscillation about the path's heading,
   always or while sectors within the watch window ahead are stale, whose amplitude fades in and
   out smoothly;
5. adds the rear look (:mod:`behind`): while the sectors straight behind stay stale, a turn of
   the heading by ``rear_look_deg`` that points a side sonar back, held while a track behind
   closes in (the scan fades out meanwhile).
6. once the progress has reached the path's end while the world does not track it, leads its
   reference to the goal by the first free direction of a fan (:mod:`priority_active_goal`):
   there the path's frame leaves only the sideways way back, which a disc behind the end
   may block for good.
7. turns a cone toward the nearest moving track behind every cone that closes in
   (``look_track``, on by default: :mod:`track_look`), holding the aimed heading for a while;
   the tracks it reads include the ghosts of moving tracks that ended behind the robot
   (``ghost_hold_s``, :mod:`move_memory`), so it looks where such a disc should be.

In a world in which the health monitor holds a sensor failed (``PlannerInput.sensor_ok``), the
scan runs all the time and the speed limit applies (``failed_scan``, ``failed_speed_limit``),
whatever ``scan_trigger`` and ``speed_limit`` say; the other worlds are not touched.

The tracker already places every reading with the robot's pose, so tracks survive the turning,
and the controller tracks the heading reference like any other.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.planning.avoidance import behind, detour, stall
from mecanav.planning.avoidance import move_memory as ghosts
from mecanav.planning.avoidance import priority_active_error as floor
from mecanav.planning.avoidance import priority_active_goal as goal
from mecanav.planning.avoidance import priority_active_margin as margin
from mecanav.planning.avoidance import priority_active_reverse as rev
from mecanav.planning.avoidance import sectors as sec
from mecanav.planning.avoidance import stand_memory as mem
from mecanav.planning.avoidance import track_look as tlook
from mecanav.planning.avoidance import track_path as tpath
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    register_planner,
)
from mecanav.planning.avoidance.priority import PriorityState
from mecanav.sensing.sonar import SonarConfig
from mecanav.types import AVOIDING, RETURNING, STALLED, STOPPED, TRACKING, Reference

__all__ = ["ActivePlanner", "ActiveState", "dynamics_deceleration_m_s2"]


@dataclass(frozen=True)
class ActiveState:
    """Per-world state: the predictive planner's, the visibility record, scan and speed."""

    inner: PriorityState
    """State of the underlying ``priority_predictive`` planner."""
    record: sec.SectorRecord
    """Free space seen over bearing sectors."""
    scan_phase: np.ndarray
    """(N,) phase of the heading oscillation [rad]."""
    scan_gain: np.ndarray
    """(N,) current fraction of the scan amplitude in use [-]."""
    speed_factor: np.ndarray
    """(N,) fraction of the along-path speed the speed limit leaves [-]."""
    ref_velocity: np.ndarray
    """(N, 3) reference velocity of the previous tick (for its acceleration)."""
    watch: stall.StallState
    """Progress watch of the stall recovery."""
    look: behind.LookState
    """The rear look."""
    give_way: behind.GiveWayState
    """Giving way to a track that overtakes from behind."""
    memory: mem.StandMemory | None = None
    """Where standing tracks last stood (None: no tracks seen yet, or ``lost_hold_s`` 0)."""
    goal: goal.GoalState | None = None
    """The way to the goal after the path's end (None: ``goal_approach`` off)."""
    moving: floor.MovingRun | None = None
    """Since when the tracks have been surely moving (None: ``track_error_hold_s`` 0 or the
    error floor off)."""
    path: tpath.PathLog | None = None
    """The tracks' last centres, for the moving test on their path (None:
    ``track_path_fraction`` 0, the error floor off or no tracks yet)."""
    track_look: tlook.TrackLook | None = None
    """The look at a track no cone sees (None: ``look_track`` off)."""
    ghost: ghosts.MoveMemory | None = None
    """Surely moving tracks' last states and the ghosts of those that ended (None:
    ``ghost_hold_s`` 0 or no tracks yet)."""


def dynamics_deceleration_m_s2(params: object) -> float:
    """Straight-line deceleration of the base at the wheels' stall torque [m/s²]: four wheels
    of torque τ on radius r against the translational inertia m̄."""
    return 4.0 * params.max_wheel_torque_nm / (params.wheel_radius_m * params.mass_bar_kg)


class ActivePlanner:
    """``priority_predictive`` with a visibility record, a heading scan and a seen-speed limit."""

    def __init__(self, options: ActiveOptions, context: PlannerContext) -> None:
        self.o, self.ctx = options, context
        self.inner = margin.planner_for(options, context)
        self.detours = detour.Detours(self.inner, options, context)
        self.approach = goal.GoalApproach(self.inner, options, context)
        self.speed = context.reference.speed_m_s
        self.dt = context.control_period_s
        self.decel = min(options.brake_m_s2, dynamics_deceleration_m_s2(context.params))
        self.half_width = context.params.radius_m + options.clearance_m
        self.amplitude = np.deg2rad(options.scan_amplitude_deg)
        self.omega = 2.0 * np.pi / options.scan_period_s
        self.gain_step = self.dt / (0.5 * options.scan_period_s)
        self.sensing = context.sonar_layout is not None
        """Without sonars there is nothing to look at: no scan and no speed limit."""
        self._looks_at_tracks = options.look_track and self.sensing
        self._pointing = (
            np.asarray(context.sonar_layout.pointing_angle_rad, dtype=float)
            if self.sensing
            else np.zeros(0)
        )
        """(S,) the sensors' pointing angles from the heading [rad]."""

    def init(self, n_worlds: int) -> ActiveState:
        """All worlds tracking at the start of the path, nothing seen yet, no scan."""
        z = np.zeros(n_worlds)
        return ActiveState(
            inner=self.inner.init(n_worlds),
            record=sec.empty_record(n_worlds, self.o.sectors, self.o.start_free_m),
            scan_phase=z.copy(),
            scan_gain=z.copy(),
            speed_factor=np.ones(n_worlds),
            ref_velocity=np.zeros((n_worlds, 3)),
            watch=stall.stall_init(n_worlds),
            look=behind.look_init(n_worlds),
            give_way=behind.give_way_init(n_worlds),
            goal=goal.goal_init(n_worlds) if self.o.goal_approach else None,
            track_look=tlook.track_look_init(n_worlds) if self._looks_at_tracks else None,
        )

    def plan(self, state: ActiveState, inp: PlannerInput) -> tuple[ActiveState, PlannerOutput]:
        """One tick: see, plan as ``priority_predictive``, limit the speed, add the scan."""
        record = self._see(state.record, inp)
        memory, seen = self._remember(state.memory, inp)
        ghost, seen = self._ghosts(state.ghost, inp, seen, memory)
        moving = self._moving(state.moving, inp)
        path, on_path = self._path(state.path, inp)
        if hasattr(self.inner, "at"):  # (the error floor's margins are taken at this tick)
            self.inner.at(inp.t_s, moving, self._standing(inp, memory), on_path, inp.pose)
        give_way, closing = self._give_way(state, self._not_standing(inp, memory))
        inner, out = self._decide(state, self._reversed(seen), give_way)
        ref = out.reference
        travel = _unit_or(ref.velocity[:, :2], out.path_dir)
        failed = _any_failed(inp.sensor_ok, len(state.scan_phase))
        factor = self._speed_factor(
            state.speed_factor, record, travel, ref.velocity, inp.t_s, failed
        )
        # the whole reference motion is slowed alike: its path stays the one the predictive
        # planner chose and checked, only its timing changes
        vel = ref.velocity * factor[:, None]
        look, look_offset, look_rate = self._look(
            state, record, travel, inp, closing, give_way, out.mode
        )
        busy = look.looking | (look.gain > 0.0)
        if state.track_look is not None and not self.o.look_track_scan:
            busy = busy | state.track_look.busy
        phase, gain, offset, rate = self._scan(state, record, travel, failed, busy)
        pose = ref.pose.copy()
        pose[:, 2] += offset + look_offset
        vel[:, 2] += rate + look_rate
        track_look = self._look_at_track(
            state.track_look, seen, ref.pose[:, 2], pose[:, 2], look.looking | (look.gain > 0.0)
        )
        if track_look is not None:
            pose[:, 2] += track_look.offset
            vel[:, 2] += track_look.rate
        prev = state.inner
        inner = replace(
            inner,
            progress_s=prev.progress_s + (inner.progress_s - prev.progress_s) * factor,
            offset_m=prev.offset_m + (inner.offset_m - prev.offset_m) * factor,
        )
        goal_state, inner, leading = self._to_goal(state.goal, inner, pose, vel, seen, out, factor)
        mode = np.where(leading, RETURNING, out.mode).astype(out.mode.dtype)
        acc = (vel - state.ref_velocity) / self.dt
        o = self.o
        watch = stall.stall_step(
            state.watch, inner.progress_s, np.where(leading, TRACKING, out.mode), self.dt,
            o.stall_time_s, o.stall_progress_s, o.stall_recovery_s,
            self.detours.side(seen, inner), o.stall_sides == "alternate",
        )  # fmt: skip
        new = ActiveState(
            inner, record, phase, gain, factor, vel, watch, look, give_way, memory, goal_state,
            moving, path, track_look, ghost,
        )  # fmt: skip
        return new, replace(out, reference=Reference(pose, vel, acc), mode=mode)

    def _to_goal(
        self,
        s: goal.GoalState | None,
        inner: PriorityState,
        pose: np.ndarray,
        vel: np.ndarray,
        inp: PlannerInput,
        out: PlannerOutput,
        factor: np.ndarray,
    ) -> tuple[goal.GoalState | None, PriorityState, np.ndarray]:
        """The way to the goal after the path's end (:mod:`priority_active_goal`): writes the
        reference position and velocity (N, 3 each, x and y) of the worlds it leads into
        ``pose`` and ``vel``, and returns its state, the predictive planner's state with its
        offset following the point's sideways part (tracking again where it arrived), and
        (N,) bool: the worlds it led this tick (all False with ``goal_approach`` off)."""
        n = len(factor)
        if s is None:
            return s, inner, np.zeros(n, dtype=bool)
        leading = self.approach.starting(s, inner, out.mode, inp, out.path_dir)
        if not leading.any():
            return s, inner, leading
        u = out.path_dir
        s, point, v, arrived = self.approach.step(
            s, leading, pose[:, :2], vel[:, :2], inp, u, factor
        )
        pose[leading, :2], vel[leading, :2] = point[leading], v[leading]
        normal = np.column_stack([-u[:, 1], u[:, 0]])
        side = np.sum((point - self.approach.goal) * normal, axis=1)
        lateral = np.sum(v * normal, axis=1)
        inner = replace(
            inner,
            offset_m=np.where(leading & ~arrived, side, np.where(arrived, 0.0, inner.offset_m)),
            lateral_m_s=np.where(
                leading & ~arrived, lateral, np.where(arrived, 0.0, inner.lateral_m_s)
            ),
            rate=np.where(arrived, 1.0, inner.rate),
            mode=np.where(arrived, TRACKING, inner.mode).astype(inner.mode.dtype),
            hold_offset=inner.hold_offset & ~arrived,
        )
        return s, inner, leading & ~arrived

    def _decide(
        self, state: ActiveState, inp: PlannerInput, give_way: behind.GiveWayState
    ) -> tuple[PriorityState, PlannerOutput]:
        """The predictive planner's decision, in the worlds giving way from the state
        :func:`behind.impose` sets; for the worlds recovering from a stall, that of the
        recovery strategy (:mod:`detour`), their mode recorded as stalled."""
        w = state.watch
        recovering = w.recover_s > 0.0
        free = behind.free_to_impose(state.inner.mode, state.give_way.active)
        start = behind.impose(
            state.inner, give_way, give_way.active & free & ~recovering, self.inner.names
        )
        inner, out = self.inner.plan(start, inp)
        if not recovering.any():
            return inner, out
        n = len(state.scan_phase)
        backing = w.recover_s > self.o.stall_recovery_s - self.o.backoff_s
        for planner, idx in self.detours.groups(recovering, backing, w.side):
            if hasattr(planner, "at"):
                planner.at(
                    inp.t_s, stall.take(self.inner.run, idx, n),
                    stall.take(self.inner.standing, idx, n),
                    stall.take(self.inner.on_path, idx, n), inp.pose[idx],
                )  # fmt: skip
            part_state, part_out = planner.plan(
                stall.take(state.inner, idx, n), stall.take(inp, idx, n)
            )
            inner, out = stall.put(inner, idx, part_state, n), stall.put(out, idx, part_out, n)
        mode = out.mode.copy()
        mode[recovering] = STALLED
        return inner, replace(out, mode=mode)

    def _moving(self, prev: floor.MovingRun | None, inp: PlannerInput) -> floor.MovingRun | None:
        """Since when the tracks of ``inp`` have been surely moving (for the error floor's
        ``track_error_hold_s``; None when that is 0, the floor is off or there are no tracks)."""
        o, tracks = self.o, inp.tracks
        if o.track_error_hold_s <= 0.0 or not floor.wants_floor(o) or tracks is None:
            return None
        return floor.moving_run(
            prev, tracks, inp.t_s, o.static_speed_m_s, o.track_error_moving_k,
            o.track_error_max_speed_m_s,
        )  # fmt: skip

    def _path(
        self, prev: tpath.PathLog | None, inp: PlannerInput
    ) -> tuple[tpath.PathLog | None, np.ndarray | None]:
        """The tracks' last centres one tick later and (N, T) bool: the tracks of ``inp`` that
        move on their own path (:mod:`track_path`); None and None with ``track_path_fraction``
        0, the error floor off or no tracks."""
        o, tracks = self.o, inp.tracks
        if o.track_path_fraction <= 0.0 or not floor.wants_floor(o) or tracks is None:
            return None, None
        n, cap = np.asarray(tracks.track_id).shape
        if prev is None or prev.track_id.shape[:2] != (n, cap):
            prev = tpath.path_init(n, cap)
        log = tpath.path_step(prev, tracks, inp.t_s, o.track_path_s / tpath.SAMPLES)
        ok = tpath.on_path(
            log, tracks, inp.t_s, o.track_path_s, o.track_path_min_s, o.track_path_fraction
        )
        return log, ok

    def _standing(self, inp: PlannerInput, memory: mem.StandMemory | None) -> np.ndarray | None:
        """(N, T) bool: the tracks of ``inp`` at a standing disc's place, which the error floor
        leaves as they are (None: ``track_error_standing_m`` negative, no memory or tracks)."""
        near = self.o.track_error_standing_m
        if near < 0.0 or memory is None or inp.tracks is None:
            return None
        return mem.at_standing_place(inp.tracks, memory, inp.t_s, self.o.obstacle_radius_m, near)

    def _remember(
        self, memory: mem.StandMemory | None, inp: PlannerInput
    ) -> tuple[mem.StandMemory | None, PlannerInput]:
        """The memory of where standing tracks last stood (:mod:`stand_memory`) one tick later,
        and ``inp`` with its remembered discs among the tracks; unchanged with ``lost_hold_s``
        0 or without tracks."""
        tracks, o = inp.tracks, self.o
        if tracks is None or tracks.capacity == 0 or o.lost_hold_s <= 0.0:
            return memory, inp
        if memory is None:
            memory = mem.memory_init(tracks.n_worlds, tracks.capacity)
        half_fov = 0.5 * np.deg2rad(self.ctx.sonar_fov_deg)
        memory = mem.memory_step(
            memory, tracks, inp.t_s, inp.pose, inp.readings, inp.sensor_ok, half_fov,
            self._range_max_m(), o.obstacle_radius_m, o,
        )  # fmt: skip
        return memory, replace(inp, tracks=mem.with_remembered(tracks, memory, inp.t_s))

    def _ghosts(
        self,
        memory: ghosts.MoveMemory | None,
        inp: PlannerInput,
        seen: PlannerInput,
        stand: mem.StandMemory | None,
    ) -> tuple[ghosts.MoveMemory | None, PlannerInput]:
        """The memory of moving tracks that ended (:mod:`move_memory`) one tick later, from the
        tracker's tracks of ``inp`` (with ``ghost_standing_m`` >= 0 not those at a standing
        disc's place of the stand memory ``stand``), and ``seen`` with its ghosts among the
        tracks as moving ones; unchanged with ``ghost_hold_s`` 0 or without tracks."""
        tracks, o = inp.tracks, self.o
        if tracks is None or tracks.capacity == 0 or o.ghost_hold_s <= 0.0:
            return memory, seen
        if memory is None or memory.keep_id.shape != tracks.track_id.shape:
            memory = ghosts.ghost_init(tracks.n_worlds, tracks.capacity)
        geometry = (
            0.5 * np.deg2rad(self.ctx.sonar_fov_deg), self._range_max_m(), o.obstacle_radius_m,
            self.ctx.params.radius_m,
        )  # fmt: skip
        standing = None
        if o.ghost_standing_m >= 0.0 and stand is not None:
            standing = mem.at_standing_place(
                tracks, stand, inp.t_s, o.obstacle_radius_m, o.ghost_standing_m
            )
        memory = ghosts.ghost_step(
            memory, tracks, inp.t_s, inp.pose, inp.readings, inp.sensor_ok, geometry, o, standing
        )
        return memory, replace(seen, tracks=ghosts.with_ghosts(seen.tracks, memory, inp.t_s, o))

    def _not_standing(self, inp: PlannerInput, memory: mem.StandMemory | None) -> PlannerInput:
        """``inp`` without the tracks at a standing disc's place (:func:`mem.at_standing_place`:
        a track there is likely that disc's, with a false speed, and no overtaker); unchanged
        without a memory or with ``lost_near_m`` < 0."""
        tracks = inp.tracks
        if memory is None or tracks is None or self.o.lost_near_m < 0.0:
            return inp
        at = mem.at_standing_place(
            tracks, memory, inp.t_s, self.o.obstacle_radius_m, self.o.lost_near_m
        )
        return replace(inp, tracks=replace(tracks, track_id=np.where(at, -1, tracks.track_id)))

    def _reversed(self, inp: PlannerInput) -> PlannerInput:
        """``inp`` with the moving tracks that move away from the robot near it held where
        they are (:mod:`priority_active_reverse`); unchanged with ``reverse_range_m`` 0 or
        without tracks."""
        tracks, o = inp.tracks, self.o
        if tracks is None or tracks.capacity == 0 or o.reverse_range_m <= 0.0:
            return inp
        mask = rev.reversal_mask(
            tracks, inp.pose[:, :2], inp.velocity[:, :2] * (o.reverse_frame == "robot"),
            self.ctx.params.radius_m,
            o.reverse_range_m, o.reverse_opening_m_s, o.static_speed_m_s, o.min_track_readings,
            o.min_track_age_s,
        )  # fmt: skip
        held = rev.held(tracks, mask, o.reverse_lag_s, o.obstacle_radius_m)
        return replace(inp, tracks=held)

    def _give_way(
        self, state: ActiveState, inp: PlannerInput
    ) -> tuple[behind.GiveWayState, np.ndarray]:
        """Giving way one tick later (:mod:`behind`), and (N,) bool: a track behind closes
        in (what the rear look keeps watching)."""
        n = len(state.scan_phase)
        tracks = inp.tracks
        if tracks is None or tracks.capacity == 0:
            return state.give_way, np.zeros(n, dtype=bool)
        inner = state.inner
        base_xy, u, normal = behind.frame_at(self.ctx.reference, inner.progress_s)
        safe = self.inner.safe_m + self.inner.extra_radius(tracks)
        remaining = self.ctx.reference.duration_s - inner.progress_s
        blocking, lat, alongside, closing, pass_s = behind.threats(
            tracks, base_xy, u, normal, inp.pose, inp.velocity, inner.offset_m, safe, self.o,
            remaining,
        )  # fmt: skip
        may = behind.free_to_impose(inner.mode, np.zeros(n, dtype=bool)) & (
            state.watch.recover_s <= 0.0
        )
        gw = behind.give_way_step(
            state.give_way, blocking, lat, alongside, pass_s, safe, inner.offset_m, inp.t_s,
            self.o, may, remaining <= 0.0,
        )  # fmt: skip
        return gw, closing.any(axis=1) | gw.active

    def _look(
        self,
        state: ActiveState,
        record: sec.SectorRecord,
        travel: np.ndarray,
        inp: PlannerInput,
        closing: np.ndarray,
        give_way: behind.GiveWayState,
        mode: np.ndarray,
    ) -> tuple[behind.LookState, np.ndarray, np.ndarray]:
        """The rear look one tick later and its heading offset [rad] and rate [rad/s] (N,):
        it begins only while the world tracks its path or gives way, and turns back while it
        avoids something of its own; with ``rear_clear_m`` > 0 it neither begins nor goes on
        (unless the world gives way) while something lies that near ahead
        (:func:`behind.near_ahead`)."""
        n = len(state.scan_phase)
        if not self.sensing:
            z = np.zeros(n)
            return state.look, z, z.copy()
        o = self.o
        window = np.deg2rad(o.rear_window_deg)
        t_s = inp.t_s
        stale = behind.rear_stale(record, travel, window, o.rear_need_m, t_s, o.echo_known_s)
        own = (mode == AVOIDING) | (mode == STOPPED) | (mode == STALLED)
        if o.rear_clear_m > 0.0:
            rim = self.ctx.params.radius_m
            near = behind.near_ahead(
                inp.tracks, record, inp.pose, travel, rim, o.rear_clear_m, t_s, o.echo_known_s
            )
            own = own | (near & ~give_way.active)
        go_on = ~own | give_way.active
        may_start = go_on & ((state.inner.mode == TRACKING) | give_way.active)
        prefer = np.where(give_way.active, -give_way.side, 0.0)
        return behind.look_step(state.look, stale, may_start, go_on, closing, prefer, o, self.dt)

    def _look_at_track(
        self,
        s: tlook.TrackLook | None,
        inp: PlannerInput,
        path_heading: np.ndarray,
        base_heading: np.ndarray,
        rear: np.ndarray,
    ) -> tlook.TrackLook | None:
        """The look at a track (:mod:`track_look`) one tick later (None: ``look_track`` off);
        ``base_heading`` (N,) is the reference heading with this tick's other offsets; no
        look begins or goes on in the worlds ``rear`` (N,) with a rear look under way."""
        if s is None:
            return None
        tracks = inp.tracks
        pointing = self._pointing
        if tracks is None or tracks.capacity == 0:
            target = np.full(len(s.target_id), -1, dtype=np.int64)
            bearing = np.zeros(len(s.target_id))
        else:
            target, bearing = tlook.look_targets(
                s, tracks, inp.pose, inp.velocity, inp.t_s, pointing,
                0.5 * np.deg2rad(self.ctx.sonar_fov_deg), self.ctx.params.radius_m, self.o,
            )  # fmt: skip
        target = np.where(rear, -1, target)
        return tlook.track_look_step(
            s, target, bearing, inp.pose[:, 2], path_heading, base_heading, pointing, self.o,
            self.dt,
        )  # fmt: skip

    def _range_max_m(self) -> float:
        """The sonars' farthest range [m] (the sonar's default when the context has none)."""
        known = self.ctx.sonar_range_max_m
        return SonarConfig().range_max_m if known is None else float(known)

    def _see(self, record: sec.SectorRecord, inp: PlannerInput) -> sec.SectorRecord:
        """The record aged by one tick and updated with this tick's trusted readings."""
        record = sec.age(record, inp.velocity, self.dt, self.o.unseen_speed_m_s)
        rd = inp.readings
        if rd is None:
            return record
        ok = inp.sensor_ok
        return sec.observe(
            record, inp.t_s, inp.pose[:, 2], rd.ranges_m, np.asarray(rd.fired, dtype=bool),
            None if ok is None else np.asarray(ok, dtype=bool),
            np.asarray(rd.layout.pointing_angle_rad, dtype=float), rd.layout.mount_radius_m,
            0.5 * np.deg2rad(self.ctx.sonar_fov_deg), self._range_max_m(),
        )  # fmt: skip

    def _speed_factor(
        self,
        previous: np.ndarray,
        record: sec.SectorRecord,
        travel: np.ndarray,
        velocity: np.ndarray,
        t_s: float,
        failed: np.ndarray,
    ) -> np.ndarray:
        """(N,) fraction of the reference's speed this tick: what lets the robot stop within the
        distance verified ahead, reached through the deceleration (down) and the reference's
        acceleration limit (up). The limit applies to every world with ``speed_limit``, else
        (``failed_speed_limit``) to the worlds with a failed sensor (N,) only; the others return
        to full speed through the same acceleration limit."""
        limited = np.full(len(previous), self.o.speed_limit) | (self.o.failed_speed_limit & failed)
        if not (self.sensing and (limited.any() or (previous < 1.0).any())):
            return np.ones_like(previous)
        ahead = sec.verified_ahead(
            record, travel, self.half_width, self.o.lookahead_m, t_s, self.o.echo_known_s
        )
        room = np.maximum(ahead - self.half_width, 0.0)
        allowed = np.sqrt(2.0 * self.decel * room)
        speed = np.hypot(velocity[:, 0], velocity[:, 1])
        target = np.where(speed > 1e-6, allowed / np.maximum(speed, 1e-6), 1.0)
        target = np.where(limited, np.clip(target, self.o.min_speed_fraction, 1.0), 1.0)
        down = self.decel * self.dt / self.speed
        up = self.o.accel_m_s2 * self.dt / self.speed
        return previous + np.clip(target - previous, -down, up)

    def _scan(
        self,
        state: ActiveState,
        record: sec.SectorRecord,
        travel: np.ndarray,
        failed: np.ndarray,
        busy: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """New phase and gain (N,), the heading offset this tick [rad] and its rate [rad/s];
        with ``failed_scan``, the worlds with a failed sensor (N,) scan whatever the trigger;
        the worlds ``busy`` (N,) with a rear look fade their scan out."""
        n = len(state.scan_phase)
        if not self.sensing:
            want = np.zeros(n)
        elif self.o.scan_trigger == "always":
            want = np.ones(n)
        elif self.o.scan_trigger == "stale":
            window = np.deg2rad(self.o.scan_window_deg)
            want = sec.stale_within(record, travel, window, self.o.stale_distance_m) * 1.0
        else:
            want = np.zeros(n)
        if self.sensing and self.o.failed_scan:
            want = np.where(failed, 1.0, want)
        want = np.where(busy, 0.0, want)
        step = np.clip(want - state.scan_gain, -self.gain_step, self.gain_step)
        gain = state.scan_gain + step
        phase = np.mod(state.scan_phase + self.omega * self.dt, 2.0 * np.pi)
        offset = self.amplitude * gain * np.sin(phase)
        rate = self.amplitude * (gain * self.omega * np.cos(phase) + step / self.dt * np.sin(phase))
        return phase, gain, offset, rate


def _any_failed(sensor_ok: np.ndarray | None, n_worlds: int) -> np.ndarray:
    """(N,) bool: the health monitor holds some sensor of the world failed (None: none)."""
    if sensor_ok is None:
        return np.zeros(n_worlds, dtype=bool)
    return ~np.asarray(sensor_ok, dtype=bool).all(axis=1)


def _unit_or(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """(N, 2) unit vectors of v, or ``fallback`` where v is ~0."""
    norm = np.hypot(v[:, 0], v[:, 1])
    moving = norm > 1e-6
    return np.where(moving[:, None], v / np.where(moving, norm, 1.0)[:, None], fallback)


@register_planner("priority_active", ActiveOptions)
def _active(options: ActiveOptions, context: PlannerContext) -> ActivePlanner:
    return ActivePlanner(options, context)
