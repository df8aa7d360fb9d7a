"""The Kalman tracker itself: one update of all worlds, the track table, the wrapper class.

:func:`update_state` predicts the valid tracks, builds the reading rows, assimilates the
echoes in rounds (association, update or birth), takes in the silences, merges and expires
tracks; :func:`state_tracks` reads the table out of a state without copying it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mecanav.numerics import is_scalar
from mecanav.perception.base import TrackerBase, TrackerContext, TrackerInput, tick_readings
from mecanav.perception.config import register_tracker
from mecanav.perception.kalman.association import associate, gate_check
from mecanav.perception.kalman.extent import (
    init_extent,
    unchanged,
    update_extent,
    with_extent,
)
from mecanav.perception.kalman.lifecycle import birth_slots, expire_tracks, merge_tracks, reacquire
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.packed import PACKED_MAX_WORLDS, blocks_of, packable, packed_table
from mecanav.perception.kalman.prediction import predict_cov_rows, predict_valid
from mecanav.perception.kalman.readings import ReadingRows, reading_rows
from mecanav.perception.kalman.silence import clear_cones
from mecanav.perception.kalman.state import Compact, KalmanState, Work, clear_slots, init_state
from mecanav.perception.kalman.update import centre_step, cone_step
from mecanav.perception.tracks import (
    Tracks,
    assumed_radius,
    readonly,
    track_table,
    world_column,
)


def _assimilate(w: Work, rd: ReadingRows, cfg: KalmanOptions) -> np.ndarray:
    """Associate, update or start tracks from all echoes of an update (in place).

    In rounds, each vectorized over all pending echoes of all sensors and worlds: every
    pending echo is associated with the tracks as they stand; of the echoes that chose the
    same track only the one of the lowest sensor updates it, and of the unassociated echoes of
    a world only the one of the lowest sensor may start a track or re-acquire a coasting one
    (:func:`birth_slots`); the others wait for the next round. There an echo
    that lost its track to a lower sensor is checked against that track as it now stands (and
    associated anew only if it no longer passes the gate); a waiting unassociated echo is
    associated anew, with the new tracks too. A track seen by several sensors in one update is
    thus corrected by each in turn, lowest sensor first, as sensor-by-sensor processing would,
    with one set of array operations per round instead of per sensor.

    Returns:
        (S_f, N, T) bool, per fired sensor the tracks its echo updated or started.
    """
    touched = np.zeros((rd.n_fired, *w.track_id.shape), dtype=bool)
    touched_f, n_worlds = touched.reshape(-1), w.track_id.shape[0]
    step = cone_step if cfg.measurement_model == "cone" else centre_step
    fresh = np.arange(rd.world.size)
    kept, kept_slot = fresh[:0], fresh[:0]
    while fresh.size or kept.size:
        if kept.size:
            # Losers of the previous round, on the track they chose; anew if it fails the gate.
            ok = gate_check(w, rd, kept, kept_slot, cfg)
            if not np.all(ok):
                fresh = np.sort(np.concatenate([fresh, kept[~ok]]))
                kept, kept_slot = kept[ok], kept_slot[ok]
        slot, assoc = associate(w, rd, fresh, cfg)
        if kept.size:
            pending = np.concatenate([fresh, kept])
            slot = np.concatenate([slot, kept_slot])
            assoc = np.concatenate([assoc, np.ones(kept.size, dtype=bool)])
            order = np.argsort(pending, kind="stable")
            pending, slot, assoc = pending[order], slot[order], assoc[order]
        else:
            pending = fresh
        a = np.flatnonzero(assoc)
        _, first = np.unique(rd.world[pending[a]] * w.capacity + slot[a], return_index=True)
        wins = np.zeros(a.size, dtype=bool)
        wins[first] = True
        u = np.flatnonzero(~assoc)
        _, first_u = np.unique(rd.world[pending[u]], return_index=True)
        tries = np.zeros(u.size, dtype=bool)
        tries[first_u] = True
        upd, upd_slots = pending[a[wins]], slot[a[wins]]
        born, born_slots, again, again_slots = birth_slots(w, rd, pending[u[tries]], cfg)
        if again.size:
            # A coasting track another echo updates this round waits for the next one.
            updated = np.zeros(w.track_id.size, dtype=bool)
            updated[rd.world[upd] * w.capacity + upd_slots] = True
            taken = updated[rd.world[again] * w.capacity + again_slots]
            fresh_later = again[taken]
            again, again_slots = again[~taken], again_slots[~taken]
            reacquire(w, rd, again, again_slots, cfg)
            upd = np.concatenate([upd, again])
            upd_slots = np.concatenate([upd_slots, again_slots])
        else:
            fresh_later = again
        if upd.size or born.size:
            step(w, rd, upd, upd_slots, born, born_slots, cfg)
            for e, e_slots in ((upd, upd_slots), (born, born_slots)):
                touched_f[(rd.sensor[e] * n_worlds + rd.world[e]) * w.capacity + e_slots] = True
        kept, kept_slot = pending[a[~wins]], slot[a[~wins]]
        fresh = np.sort(np.concatenate([pending[u[~tries]], fresh_later]))
    return touched


def update_state(state: KalmanState, inp: TrackerInput, cfg: KalmanOptions) -> KalmanState:
    """Pure Kalman tracker update (the input state is not modified).

    Args:
        state: Previous state.
        inp: The tick's input: readings (ranges read only where fired, placed with the layout
            they carry and ``inp.pose_est``), time not earlier than ``state.t_s``, path
            directions for the crossing direction. The world snapshot is not read.
        cfg: Settings.

    Returns:
        The new state.

    Raises:
        ValueError: If the time is earlier than the state's time or ``fired`` has a bad shape.
    """
    t_s, r, fired_ns = tick_readings(state.t_s, inp)
    path = readonly(np.array(inp.path_dir, dtype=float))
    if not np.any(fired_ns):
        return _coast(state, t_s, path, cfg)
    w = Work(state, path)
    if np.ndim(t_s) > 0:  # per-world clocks: a world predicts when it has readings
        has = np.any(fired_ns, axis=1)
        dt_pred = np.where(has & ~np.isnan(state.t_pred_s), t_s - state.t_pred_s, 0.0)
        t_pred = readonly(np.where(has, t_s, state.t_pred_s))
    else:
        dt_pred = 0.0 if np.isnan(state.t_pred_s) else t_s - state.t_pred_s
        t_pred = t_s
    coast = (t_s, cfg.coast_after_s, cfg.coast_noise_factor)
    predict_valid(w, state.compact, dt_pred, cfg.process_noise_m2_s3, coast)
    r = np.where(fired_ns, r, np.nan)
    pose = np.asarray(inp.pose_est, dtype=float)
    rd = reading_rows(r, fired_ns, pose, t_s, cfg, inp.readings.layout)
    touched = _assimilate(w, rd, cfg)
    if cfg.measurement_model == "cone":
        clear_cones(w, rd, touched, cfg)
    merge_tracks(w, np.any(touched, axis=0), cfg)
    expire_tracks(w, t_s, cfg)
    return w.freeze(t_s, t_pred)


def _coast(
    state: KalmanState, t_s: float | np.ndarray, path: np.ndarray, cfg: KalmanOptions
) -> KalmanState:
    """An update without readings: only time passes (prediction is lazy), stale tracks expire.

    The arrays nothing changed are shared with ``state``.
    """
    stale = (state.track_id >= 0) & (world_column(t_s) - state.last_seen_s > cfg.track_timeout_s)
    if not np.any(stale):
        return replace(state, t_s=t_s, path_dir=path)
    arrays = [
        a.copy()
        for a in (
            state.track_id, state.x, state.P, state.birth_s, state.last_seen_s, state.n_readings,
        )
    ]  # fmt: skip
    clear_slots(*arrays, stale)
    names = ("track_id", "x", "P", "birth_s", "last_seen_s", "n_readings")
    fresh = {k: readonly(a) for k, a in zip(names, arrays, strict=True)}
    return replace(state, t_s=t_s, path_dir=path, compact=None, **fresh)


def state_tracks(state: KalmanState, cfg: KalmanOptions, min_speed_m_s: float) -> Tracks:
    """Track table of a Kalman state, predicted to its time ``t_s``.

    Built without copying the state: where the state's prediction is current the table holds
    read-only views of its arrays; where it is lazy (``t_pred_s`` < ``t_s``) the positions are
    extrapolated and only the valid tracks' covariances are predicted, gathered by the update
    (:class:`mecanav.perception.kalman.state.Compact`). Empty slots hold NaN (0 for counts and
    direction), as the state keeps them.

    Args:
        state: Tracker state.
        cfg: Settings (process noise, direction significance).
        min_speed_m_s: Tracks slower than this report direction 0 [m/s].

    Returns:
        The tracks.
    """
    n, cap = state.track_id.shape
    if np.ndim(state.t_s) > 0:  # per-world clocks: each world's slots over its own interval
        t = np.where(np.isnan(state.t_s), 0.0, state.t_s)
        dt_w = np.where(np.isnan(state.t_pred_s), 0.0, t - state.t_pred_s)
        dt, dt_slots = bool(np.any(dt_w > 0.0)), np.repeat(dt_w, cap)
    else:
        t = 0.0 if math.isnan(state.t_s) else state.t_s
        dt = dt_slots = dt_w = 0.0 if math.isnan(state.t_pred_s) else t - state.t_pred_s
    c = state.compact
    if c is None:
        c = Compact.of(state.track_id, state.x, state.P)
    velocity = state.x[..., 2:]
    if dt > 0.0:
        # Into fresh arrays with out=: the extrapolation of every slot, NaN staying NaN.
        xf = state.x.reshape(-1, 4)
        position = np.empty((xf.shape[0], 2))
        np.add(xf[:, 0], dt_slots * xf[:, 2], out=position[:, 0])
        np.add(xf[:, 1], dt_slots * xf[:, 3], out=position[:, 1])
        position = readonly(position.reshape(velocity.shape))
        cov_c = _predicted_cov(c, dt_w, cfg.process_noise_m2_s3)
        covariance = state.P.copy()  # NaN in the empty slots
        covariance.reshape(-1, 16)[c.flat] = cov_c.T
        covariance = readonly(covariance)
    else:
        position, covariance, cov_c = state.x[..., :2], state.P, c.P_rows
    direction = np.zeros(n * cap, dtype=np.int8)
    direction[c.flat] = track_direction(
        c.x_rows[2],
        c.x_rows[3],
        cov_c,
        np.take(state.path_dir, c.rows, axis=0),
        min_speed_m_s,
        cfg.direction_sigma,
    )
    return track_table(
        state.t_s,
        track_id=state.track_id,
        position_m=position,
        velocity_m_s=velocity,
        covariance=covariance,
        birth_s=state.birth_s,
        n_readings=state.n_readings,
        last_seen_s=state.last_seen_s,
        direction=readonly(direction.reshape(n, cap)),
    )


def _predicted_cov(c: Compact, dt_s: float | np.ndarray, q: float) -> np.ndarray:
    """(16, k) covariances of the valid tracks ``c`` predicted over ``dt_s`` [s]; with (N,)
    steps (per-world clocks) only those of worlds whose step is > 0, the others as they are."""
    if np.ndim(dt_s) == 0:
        return predict_cov_rows(c.P_rows, dt_s, q)
    dt_rows = dt_s[c.rows]
    moved = dt_rows > 0.0
    out = c.P_rows.copy()
    out[:, moved] = predict_cov_rows(c.P_rows[:, moved], dt_rows[moved], q)
    return out


def track_direction(
    vx: np.ndarray,
    vy: np.ndarray,
    cov_rows: np.ndarray,
    path_dir: np.ndarray,
    min_speed_m_s: float,
    direction_sigma: float,
) -> np.ndarray:
    """(k,) int8 crossing direction, the rule of
    :func:`mecanav.perception.tracks.crossing_direction`.

    For k tracks with velocities (vx, vy) (k,) each, covariances cov_rows (16, k) (row 4 i + j
    holding entry (i, j)) and unit path directions (k, 2), n the path's left normal: +1 or -1
    by the sign of n·v where |v| >= ``min_speed_m_s`` and |n·v| > ``direction_sigma`` standard
    deviations of n·v, else 0.
    """
    nx, ny = -path_dir[:, 1], path_dir[:, 0]
    cross = nx * vx + ny * vy
    decided = vx * vx + vy * vy >= min_speed_m_s**2
    if direction_sigma > 0.0:
        var = nx * nx * cov_rows[10] + 2.0 * nx * ny * cov_rows[11] + ny * ny * cov_rows[15]
        decided &= cross * cross > direction_sigma**2 * np.maximum(var, 0.0)
    return np.where(decided, np.sign(cross), 0.0).astype(np.int8)


class KalmanTracker(TrackerBase):
    """Constant-velocity Kalman tracker over sonar detections (see :mod:`mecanav.perception.kalman`)."""

    name = "kalman"
    options: KalmanOptions
    packed_max_worlds: int = PACKED_MAX_WORLDS
    """Batches of fewer worlds take the packed tick (:mod:`mecanav.perception.kalman.packed`)
    with the compiled kernels; 0 runs the kernels stage by stage."""

    def __init__(
        self, options: KalmanOptions, context: TrackerContext, compiled: bool = True
    ) -> None:
        """Store the options and the context.

        Args:
            options: The tracker's settings.
            context: The shared settings and the sensor.
            compiled: Update and read tables with the numba kernels of
                :mod:`mecanav.perception.kalman.compiled` where they implement the options
                (the "cone" model); else, and always for "centre", with the numpy functions
                of this package, the reference the kernels are tested against.
        """
        super().__init__(options, context)
        self.compiled = compiled
        self._kernel_data: tuple[KalmanOptions, float, object] | None = None
        self._ready: tuple[KalmanOptions, object, object] | None = None
        """(options, context, kernel module) of the last compiled answer of :meth:`_kernels`
        (both frozen: while they are the same objects, so is the answer)."""
        self._radius_column: tuple[np.ndarray, np.ndarray] | None = None

    def with_kernels(self, compiled: bool) -> KalmanTracker:
        """The same tracker on the compiled kernels or on the numpy reference."""
        return KalmanTracker(self.options, self.context, compiled)

    def _kernels(self, t_s: float | np.ndarray = 0.0) -> object | None:
        """The kernel module and its data for the current options, or None for numpy (also
        for per-world clocks, a time ``t_s`` of shape (N,), which only numpy implements)."""
        ready = self._ready  # (the same options and context: the same answer)
        if (
            ready is not None and type(t_s) is float and ready[0] is self.options
            and ready[1] is self.context
        ):  # fmt: skip
            return ready[2]
        if not self.compiled or self.options.measurement_model != "cone" or not is_scalar(t_s):
            return None
        compiled = _compiled_module()
        data, speed = self._kernel_data, self.config.min_speed_m_s
        if data is None or data[0] is not self.options or data[1] != speed:
            self._kernel_data = (self.options, speed, compiled.KernelData.of(self.options, speed))
        self._ready = (self.options, self.context, compiled)
        return compiled

    def init_state(self, n_worlds: int) -> KalmanState:
        """Empty state for ``n_worlds`` worlds (with empty size fits for "estimated")."""
        state = init_state(n_worlds, self.config.max_tracks)
        if self.options.extent != "estimated":
            return state
        return replace(state, extent=init_extent(n_worlds, self.config.max_tracks, self.options))

    def update_state(self, state: KalmanState, inp: TrackerInput) -> KalmanState:
        """New state after the input of time ``inp.t_s`` (see :func:`update_state`), with the
        tracks' size fit updated (``extent = "estimated"``)."""
        kernels = self._kernels(inp.t_s)
        if kernels is not None:
            data = self._kernel_data[2]
            held = blocks_of(state, data)
            if held is not None or self._packs(state):
                return kernels.update_packed(state, inp, self.options, data, held)
        if kernels is not None:
            new = kernels.update_state(state, inp, self.options, self._kernel_data[2])
        else:
            new = update_state(state, inp, self.options)
        if self.options.extent != "estimated":
            return new
        if _quiet(state.extent, new.track_id, inp) or unchanged(state.extent, new.track_id, inp):
            fit = state.extent
        elif kernels is not None and state.extent is not None:
            fit = kernels.update_fits(
                state.extent, new.track_id, new.x[..., :2], inp, self.options,
                self._kernel_data[2], new.x[..., 2:],
            )  # fmt: skip
        else:
            fit = update_extent(
                state.extent, new.track_id, new.x[..., :2], inp, self.options, new.x[..., 2:],
                self.config.min_speed_m_s,
            )  # fmt: skip
        return KalmanState(  # (built directly: dataclasses.replace costs more per tick)
            new.t_s, new.t_pred_s, new.track_id, new.x, new.P, new.birth_s, new.last_seen_s,
            new.n_readings, new.next_id, new.path_dir, new.compact, fit,
        )  # fmt: skip

    def _packs(self, state: KalmanState) -> bool:
        """Whether the update of ``state`` takes the packed tick: a state this tracker
        packed, or one :func:`packable`, with size fits of moving circles."""
        if blocks_of(state, self._kernel_data[2]) is not None:
            return True
        cfg = self.options
        return (
            cfg.extent == "estimated"
            and cfg.extent_moving
            and packable(state, self.packed_max_worlds)
        )

    def _assumed_radius(self, track_id: np.ndarray) -> np.ndarray:
        """:func:`assumed_radius` of a state's ids, kept while the next states share the same
        (read-only) id array, as they do until a track is born or ends."""
        kept = self._radius_column
        if kept is not None and kept[0] is track_id and not track_id.flags.writeable:
            return kept[1]
        kept = (track_id, assumed_radius(track_id, self.options.obstacle_radius_m))
        self._radius_column = kept
        return kept[1]

    def table(self, state: KalmanState) -> Tracks:
        """The track table of ``state`` (see :func:`state_tracks`); with ``extent =
        "estimated"`` the fitted centres, velocities and radii where the fit holds."""
        kernels = self._kernels(state.t_s)
        if kernels is not None and blocks_of(state, self._kernel_data[2]) is not None:
            return packed_table(state)  # made by the tick that made the state
        cfg = self.options
        radius = self._assumed_radius(state.track_id)
        if kernels is not None:
            tracks = kernels.state_tracks(state, cfg, self._kernel_data[2], radius)
        else:
            tracks = replace(state_tracks(state, cfg, self.config.min_speed_m_s), radius_m=radius)
        if cfg.extent != "estimated":
            return tracks
        if kernels is not None:
            return kernels.table_with_fits(
                tracks, state.extent, cfg, state.t_s, self._kernel_data[2]
            )
        return with_extent(tracks, state.extent, cfg, state.t_s)


def _quiet(extent: object, track_id: np.ndarray, inp: TrackerInput) -> bool:
    """A cheap case of :func:`unchanged`: no sensor fired and the fits hold the state's own
    (read-only) ids. (False says nothing: :func:`unchanged` then decides.)"""
    return (
        extent is not None
        and extent.track_id is track_id
        and not track_id.flags.writeable
        and not np.asarray(inp.readings.fired).any()
    )


_COMPILED: list = []
"""The kernel module, once imported (numba loads only when the kernels are first used)."""


def _compiled_module() -> object:
    if not _COMPILED:
        from mecanav.perception.kalman import compiled

        _COMPILED.append(compiled)
    return _COMPILED[0]


@register_tracker("kalman", KalmanOptions)
def _kalman(options: KalmanOptions, context: TrackerContext) -> KalmanTracker:
    return KalmanTracker(options, context)
