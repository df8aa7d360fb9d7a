"""The priority planner's tick through the compiled kernel (priority_kernels.py).

:class:`CompiledTick` turns a planner's options and context into the kernel's constant arrays
once, and each tick hands the kernel its state and input as contiguous arrays of fixed types
(so that one compiled version serves every call): the track table read-only, as the tracker
hands it over (no copy), everything else writable; then it wraps the results.
"""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np

from mecanav.planning.avoidance import priority_kernels as k
from mecanav.planning.avoidance import priority_packed as kp
from mecanav.planning.avoidance.base import PlannerInput, PlannerOutput
from mecanav.threads import MIN_WORLDS, spans
from mecanav.two_sets import TwoSets
from mecanav.types import Reference, built

PACKED_MAX_WORLDS = 64
"""Batches this large take ``plan_batch`` even on one span: the packed tick saves Python per
call (a few µs, which matter for one world), and its column copies and strided views are
not worth it where the kernel's arithmetic is milliseconds."""

T = TypeVar("T")

F8, I8, I1 = np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.int8)
"""The kernel's dtypes, as the dtype objects arrays carry (compared by identity first)."""


def _c(x: np.ndarray, dtype: Any) -> np.ndarray:
    """x as a C-contiguous writable array of ``dtype`` (x itself when it is one already)."""
    if x.dtype is dtype or x.dtype == dtype:  # built-in dtypes are singletons: `is` is cheap
        flags = x.flags
        if flags.c_contiguous and flags.writeable:
            return x
    return np.array(x, dtype=dtype, order="C")


def _r(x: np.ndarray, dtype: Any) -> np.ndarray:
    """x as a read-only C-contiguous array of ``dtype``: a view of x when its layout fits (the
    tracker's tables are read-only views of its state, which need no copy), else a copy."""
    flags = x.flags
    if flags.c_contiguous and not flags.writeable and (x.dtype is dtype or x.dtype == dtype):
        return x  # (the tracker's tables, as they come)
    if not (x.dtype == dtype and x.flags.c_contiguous):
        x = np.array(x, dtype=dtype, order="C")
    if x.flags.writeable:
        x = x.view()
        x.flags.writeable = False
    return x


class CompiledTick:
    """The kernel's constants for one planner, and its call."""

    packed = True
    """Run a one-span tick of fewer than :data:`PACKED_MAX_WORLDS` worlds through
    :func:`priority_packed.plan_packed` (False: always ``plan_batch``)."""

    def __init__(self, planner: Any) -> None:
        o, ctx = planner.o, planner.ctx
        ref = ctx.reference
        prm = np.zeros(k.N_PARAMS)
        prm[k.P_SPEED], prm[k.P_SAFE], prm[k.P_ECHO_SAFE] = (
            planner.speed, planner.safe_m, planner.echo_safe_m
        )  # fmt: skip
        prm[k.P_RETURN_SPEED], prm[k.P_HORIZON] = planner.return_speed, o.horizon_s
        prm[k.P_TRIGGER], prm[k.P_TRIGGER_SAFE] = o.trigger_distance_m, planner.trigger_safe_m
        prm[k.P_MIN_AGE], prm[k.P_STATIC_SPEED] = o.min_track_age_s, o.static_speed_m_s
        prm[k.P_ECHO_MARGIN], prm[k.P_ECHO_CONE] = o.echo_margin_m, np.deg2rad(o.echo_cone_deg)
        prm[k.P_ECHO_RANGE], prm[k.P_SWITCH] = o.echo_points_range_m, o.switch_margin_m
        prm[k.P_MIN_HOLD], prm[k.P_MAX_OFFSET] = o.min_hold_s, o.max_offset_m
        dt = ctx.control_period_s
        dv = o.accel_m_s2 * dt
        prm[k.P_DV], prm[k.P_DV_RATE], prm[k.P_DT] = dv, dv / planner.speed, dt
        prm[k.P_RADIUS], prm[k.P_OBSTACLE_RADIUS] = ctx.params.radius_m, o.obstacle_radius_m
        prm[k.P_ESCAPE_GAP], prm[k.P_ESCAPE_AGE] = o.escape_distance_m, o.escape_age_s
        prm[k.P_DURATION] = ref.duration_s
        prm[k.P_SIDE_HOLD] = planner.side_hold_m
        prm[k.P_CROSS_SPEED] = planner.cross_speed_m_s
        layout = ctx.sonar_layout
        prm[k.P_MOUNT_RADIUS] = 0.0 if layout is None else layout.mount_radius_m
        flg = np.zeros(k.N_FLAGS, dtype=np.int64)
        flg[k.F_STOP], flg[k.F_STRAIGHT] = planner.stop_index, planner.straight_index
        flg[k.F_MIN_READINGS] = o.min_track_readings
        flg[k.F_PREDICTED] = o.trigger == "predicted"
        flg[k.F_PATH] = o.prediction == "path"
        flg[k.F_BEST] = o.fallback == "best"
        flg[k.F_ECHO_POINTS] = o.echo_points
        flg[k.F_ESCAPE] = o.escape
        flg[k.F_TANGENT] = ref.heading == "tangent"
        flg[k.F_DEFER] = 1
        self.prm, self.flg = prm, flg
        self.extra_radius = planner.extra_radius
        self.reported = planner.track_radius
        """Whether the planner widens a track by its reported radius (else it never does:
        :meth:`PriorityPlanner.extra_radius` is then zeros)."""
        self.dynamic = getattr(planner, "extra_dynamic", False)
        """Whether the extra radius depends on more than the radius column (never cached)."""
        self._zero_extra: np.ndarray | None = None
        """The zeros :meth:`_extra_radius` hands over when the planner takes no radii."""
        self.flg_blind = flg.copy()  # a tick without sonar ranges
        self.flg[k.F_SONAR] = layout is not None
        self._sonar = layout is not None
        """Whether the planner reads sonar ranges (the flag above, as a bool read each tick)."""
        self.ref, self.points = ref.packed(), _c(ref.points_m, np.float64)
        self.ts = _c(planner.ts, np.float64)
        self.cand_rate, self.cand_lat = planner.cand_rate.copy(), planner.cand_lat.copy()
        self.orders = _c(planner.orders, np.int64)
        empty = np.zeros(0)
        self.mount = empty if layout is None else np.asarray(layout.mount_angle_rad, float)
        self.pointing = empty if layout is None else np.asarray(layout.pointing_angle_rad, float)
        consts = (self.ref, self.points, self.ts, self.mount, self.pointing, self.cand_rate,
                  self.cand_lat, self.orders, self.prm)  # fmt: skip
        cf, ci = kp.constant_blocks(*consts, self.flg)
        self._packed_consts = (cf, ci, kp.constant_blocks(*consts, self.flg_blind)[1])
        """The packed tick's constant blocks: floats, ints with sonar, ints without."""
        self._empty: dict[int, tuple[np.ndarray, ...]] = {}
        self._last: tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]] | None = None
        """(float block, int block, their field views) of the last packed tick."""
        self._sets: TwoSets[tuple] = TwoSets()
        """(float block, int block, mode, hold flag, views) the packed ticks write in turn
        (:class:`~mecanav.two_sets.TwoSets`)."""
        self._extra: tuple[np.ndarray, np.ndarray] | None = None
        """(a table's read-only radius column, its extra radius), kept while tables share it."""
        self._made: tuple | None = None
        """(the new state's fields, the memo of their set) of the last packed tick."""

    def _no_tracks(self, n: int) -> tuple[np.ndarray, ...]:
        """Track arrays of capacity 0 for N worlds (no perception)."""
        if n not in self._empty:
            tables = (
                np.zeros((n, 0), np.int64), np.zeros((n, 0), np.int64), np.zeros((n, 0, 2)),
                np.zeros((n, 0, 2)), np.zeros((n, 0, 4, 4)), np.zeros((n, 0)), np.zeros((n, 0)),
            )  # fmt: skip
            self._empty[n] = (*(_r(a, a.dtype) for a in tables), np.zeros((n, 0)))
        return self._empty[n]

    def _extra_radius(self, tr: Any) -> np.ndarray:
        """The planner's extra radius of table ``tr`` (N, T) [m], read-only; the last one again
        while the tables hand over the same read-only radius column (the tracker keeps it until
        a track is born, ends or its size fit changes)."""
        if self.dynamic:
            return _r(self.extra_radius(tr), F8)
        if not self.reported:  # zeros of the table's shape, whatever it holds
            zeros = self._zero_extra
            if zeros is None or zeros.shape != tr.track_id.shape:
                zeros = self._zero_extra = _r(self.extra_radius(tr), F8)
            return zeros
        radius, kept = getattr(tr, "radius_m", None), self._extra
        if kept is not None and kept[0] is radius and not radius.flags.writeable:
            return kept[1]
        extra = _r(self.extra_radius(tr), F8)
        if isinstance(radius, np.ndarray) and not radius.flags.writeable:
            self._extra = (radius, extra)
        return extra

    def args(self, s: Any, inp: PlannerInput) -> tuple[Any, ...]:
        """The kernel's arguments for state s and input inp."""
        return (
            _c(s.progress_s, F8), _c(s.rate, F8), _c(s.offset_m, F8),
            _c(s.lateral_m_s, F8), _c(s.ref_velocity, F8), _c(s.mode, I1),
            _c(s.choice, I8), _c(s.order, I8), _c(s.held_s, F8),
            *self._inputs(inp, len(s.progress_s)),
        )  # fmt: skip

    def _inputs(self, inp: PlannerInput, n: int) -> tuple[Any, ...]:
        """The kernel's arguments after the state's: the constants and this tick's input."""
        sonar, pose, tid, nread, pos, vel, cov, age, extra, ranges = self._tick_inputs(inp, n)
        return (
            self.ref, self.points, self.ts, pose, tid, nread, pos, vel, cov, age, extra,
            ranges, self.mount, self.pointing, self.cand_rate, self.cand_lat, self.orders,
            self.prm, self.flg if sonar else self.flg_blind,
        )  # fmt: skip

    def _tick_inputs(self, inp: PlannerInput, n: int) -> tuple[Any, ...]:
        """(whether the tick reads sonar ranges, then the kernel's arrays of this tick's
        input: pose, the track table's columns, the extra radius, the ranges)."""
        tr = inp.tracks
        if tr is None:
            tid, nread, pos, vel, cov, age, extra, _ = self._no_tracks(n)
        else:
            tid, nread = _r(tr.track_id, I8), _r(tr.n_readings, I8)
            pos, vel = _r(tr.position_m, F8), _r(tr.velocity_m_s, F8)
            cov, age = _r(tr.covariance, F8), _r(tr.age_s, F8)
            extra = self._extra_radius(tr)
        sonar = inp.ranges is not None and self._sonar
        ranges = _c(inp.ranges, F8) if sonar else self._no_tracks(n)[-1]
        return sonar, _c(inp.pose, F8), tid, nread, pos, vel, cov, age, extra, ranges

    def __call__(self, s: Any, inp: PlannerInput) -> tuple[tuple[np.ndarray, ...], PlannerOutput]:
        """The new state's fields, in the order of the planner state's fields (progress, rate,
        offset, lateral speed, reference velocity, mode, choice, order, hold time, held
        offset), and this tick's output (the worlds spread over :func:`mecanav.threads.spans`
        spans, the serial loop for one)."""
        n = len(s.progress_s)
        n_spans = spans(n)
        if n_spans == 1 and self.packed and n < PACKED_MAX_WORLDS:
            return self._packed_call(s, inp)
        args = self.args(s, inp)
        result = k.plan_batch(*args) if n_spans == 1 else k.plan_batch_threads(*args, n_spans)
        f, mode, choice, order, held, hold, pose, velocity, acc, u = result
        fields = (f[0], f[1], f[2], f[3], velocity, mode, choice, order, held, hold)
        out = PlannerOutput(Reference(pose, velocity, acc), u, mode.copy(), s.progress_s)
        return fields, out

    def _blocks(self, s: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        """State s as the packed kernel's (float block, int64 block, whether they are the
        blocks the last tick wrote): the blocks themselves when every packed field of s is
        still the view of them the last tick returned."""
        last = self._last
        if last is not None:
            fb, ib, (p, r, o, lat, held, vel, choice, order) = last
            if (
                s.progress_s is p and s.rate is r and s.offset_m is o and s.lateral_m_s is lat
                and s.held_s is held and s.ref_velocity is vel and s.choice is choice
                and s.order is order
            ):  # fmt: skip
                return fb, ib, True
        n = len(s.progress_s)
        fb, ib = np.zeros((n, kp.NF)), np.zeros((n, 2), dtype=np.int64)
        fb[:, kp.PROGRESS], fb[:, kp.RATE], fb[:, kp.OFFSET] = s.progress_s, s.rate, s.offset_m
        fb[:, kp.LATERAL], fb[:, kp.HELD] = s.lateral_m_s, s.held_s
        fb[:, kp.VEL : kp.VEL + 3] = s.ref_velocity
        ib[:, kp.CHOICE], ib[:, kp.ORDER] = s.choice, s.order
        return fb, ib, False

    def _packed_call(
        self, s: Any, inp: PlannerInput
    ) -> tuple[tuple[np.ndarray, ...], PlannerOutput]:
        """:meth:`__call__` through the packed kernel (one span), written into the arrays of
        the state before s when the input says ``reuse`` and s is the state the last tick
        returned (a state's arrays then hold until the next-but-one tick), else into new
        ones. With ``reuse`` the output's mode is the new state's own array, and a set hands
        out the output it made before again while s is the same (:meth:`state_of` the
        state); without, the output's mode is a copy."""
        n = len(s.progress_s)
        fprev, iprev, going_on = self._blocks(s)
        going_on = going_on and inp.reuse
        mode_in = _c(s.mode, I1)
        out = self._sets.take(
            going_on, lambda: _new_outputs(n),
            lambda spare: spare[2] is not mode_in and spare[3] is not s.hold_offset,
        )  # fmt: skip
        fb, ib, mode, hold, views, fields, ref, u, memo = out
        sonar, *arrays = self._tick_inputs(inp, n)
        cf, ci, ci_blind = self._packed_consts
        kp.plan_packed(
            fprev, iprev, mode_in, cf, ci if sonar else ci_blind, *arrays, fb, ib, mode, hold
        )  # fmt: skip
        self._last = (fb, ib, views)
        self._made = (fields, memo)
        if not inp.reuse:  # (the output's mode its own)
            return fields, built(PlannerOutput, reference=ref, path_dir=u, mode=mode.copy(),
                                 progress_s=s.progress_s)  # fmt: skip
        made = memo[1]  # the set's arrays, the mode too: they hold until the next-but-one tick
        if made is None or made.progress_s is not s.progress_s:
            made = memo[1] = built(PlannerOutput, reference=ref, path_dir=u, mode=mode,
                                   progress_s=s.progress_s)  # fmt: skip
        return fields, made

    def state_of(self, fields: tuple[np.ndarray, ...], cls: type[T]) -> T:
        """The planner state ``cls`` of the fields a tick returned: for the fields of a packed
        set, the one made for that set (its fields are the set's arrays, the same at each of
        its ticks), else a new one."""
        made = self._made
        if made is None or made[0] is not fields:
            return cls(*fields)
        state = made[1][0]
        if state is None or type(state) is not cls:
            state = made[1][0] = cls(*fields)
        return state


def _new_outputs(n: int) -> tuple:
    """What the packed tick of N worlds writes — float block, int64 block, mode, hold flag —
    and, made once, the views of the blocks: the state's (progress, rate, offset, lateral
    speed, hold time, reference velocity, choice, order), the new state's fields in the order
    of :meth:`CompiledTick.__call__`, the reference (pose, velocity, acceleration) and the
    path direction."""
    fb, ib = np.empty((n, kp.NF)), np.empty((n, 2), dtype=np.int64)
    mode, hold = np.empty(n, dtype=np.int8), np.empty(n, dtype=np.bool_)
    views = (fb[:, kp.PROGRESS], fb[:, kp.RATE], fb[:, kp.OFFSET], fb[:, kp.LATERAL],
             fb[:, kp.HELD], fb[:, kp.VEL : kp.VEL + 3], ib[:, kp.CHOICE], ib[:, kp.ORDER])  # fmt: skip
    p, r, o, lat, held, velocity, choice, order = views
    fields = (p, r, o, lat, velocity, mode, choice, order, held, hold)
    ref = built(Reference, pose=fb[:, kp.POSE : kp.POSE + 3], velocity=velocity,
                acceleration=fb[:, kp.ACC : kp.ACC + 3])  # fmt: skip
    return fb, ib, mode, hold, views, fields, ref, fb[:, kp.U : kp.U + 2], [None, None]


def warm() -> float:
    """Compile (or load from the disk cache) the planner's kernel; returns the seconds it took."""
    import time

    from mecanav.planning.avoidance.base import make_planner
    from mecanav.planning.avoidance.checks import check_problem

    t0 = time.perf_counter()
    problem = check_problem(n_worlds=2, n_ticks=2)
    planner = make_planner("priority_predictive", {"kernel": "numba"}, problem.context)
    state = planner.init(2)
    for inp in problem.inputs:
        state, _ = planner.plan(state, inp)
    args = planner._compiled.args(planner.init(2), problem.inputs[0])
    k.plan_batch(*args)  # the unpacked kernel, which the benchmarks and tests call
    if spans(MIN_WORLDS) > 1:  # the threaded kernel too, when large batches will use it
        k.plan_batch_threads(*args, 2)
    return time.perf_counter() - t0
