"""numba-compiled Kalman tracker ("cone" model): the update and the track table as kernels.

The numpy functions of :mod:`mecanav.perception.kalman` are the reference. The kernels repeat
their arithmetic one world and one echo at a time, in the same order, so the two paths agree
to the last bit but for ``exp``, ``pow``, ``erfc`` and ``erfcx``, whose numpy / scipy forms
differ from the C library's by a unit in the last place now and then (and for the order of
two-term sums in small matrix products); in a run they agree within 1e-12. Worlds are taken
one after another, so world i's state never depends on N.

The modules, one concept each:

- :mod:`~mecanav.perception.kalman.compiled.constants`: the options as one vector, the nodes;
- :mod:`~mecanav.perception.kalman.compiled.algebra`: geometry, corrections, truncations;
- :mod:`~mecanav.perception.kalman.compiled.echoes`: association, births, re-acquisition;
- :mod:`~mecanav.perception.kalman.compiled.locus`: the locus integration and the silences;
- :mod:`~mecanav.perception.kalman.compiled.steps`: what an echo does to its track;
- :mod:`~mecanav.perception.kalman.compiled.lifecycle`: prediction, silent cones, merging;
- :mod:`~mecanav.perception.kalman.compiled.update`: the rounds and the whole update;
- :mod:`~mecanav.perception.kalman.compiled.table`: the track table;
- :mod:`~mecanav.perception.kalman.compiled.extent`: the tracks' circle fits;
- :mod:`~mecanav.perception.kalman.compiled.motion`: the moving-circle fit of one slot.

Every kernel takes one array type per argument (the state's read-only C-contiguous arrays,
the inputs as writable C-contiguous copies where they are not), so that it compiles once;
the kernels are cached on disk (``cache=True``) and :func:`warm` compiles or loads them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from mecanav.numerics import is_scalar
from mecanav.perception.base import TrackerInput, check_time, tick_readings
from mecanav.perception.kalman.compiled.constants import kalman_constants, node_table
from mecanav.perception.kalman.compiled.extent import (
    extent_params,
    extent_update_into,
    extent_update_threads_into,
    fit_outputs,
)
from mecanav.perception.kalman.compiled.motion import motion_params
from mecanav.perception.kalman.compiled.outputs import FreeSets, view_of
from mecanav.perception.kalman.compiled.packed import tick
from mecanav.perception.kalman.compiled.rings import (
    RING_MIN_WORLDS,
    RingStore,
    copy_logged,
    log_array,
    records_view,
)
from mecanav.perception.kalman.compiled.table import (
    any_stale,
    directions,
    merge_table,
    predicted_table,
)
from mecanav.perception.kalman.compiled.update import kalman_update, kalman_update_threads
from mecanav.perception.kalman.extent import Extent, Fit
from mecanav.perception.kalman.motion import Motion, init_motion
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.packed import (
    PackedState,
    blocks_of,
    constant_blocks,
    offsets,
    pack,
)
from mecanav.perception.kalman.state import KalmanState
from mecanav.perception.kalman.tracker import _coast
from mecanav.perception.tracks import Tracks, readonly, track_table
from mecanav.sensing.compiled import kernel_array
from mecanav.sensing.layout import SonarLayout
from mecanav.threads import MIN_WORLDS, spans
from mecanav.two_sets import TwoSets


def supported(cfg: KalmanOptions) -> bool:
    """Whether the kernels implement these options (the "cone" measurement model)."""
    return cfg.measurement_model == "cone"


@dataclass
class KernelData:
    """What the kernels read besides the state: constants, nodes, sensor frames by layout."""

    constants: np.ndarray
    nodes: np.ndarray
    frames: dict[SonarLayout, np.ndarray]
    extent: np.ndarray
    """The circle fits' parameter vector (:func:`extent_params`)."""
    motion: np.ndarray
    """The moving fits' parameter vector (:func:`motion_params`)."""
    rings: RingStore = field(default_factory=RingStore)
    """The moving fits' ring buffers of large batches, written in place by turns."""
    fit_sets: FreeSets = field(default_factory=FreeSets)
    """The fits' kernel's output arrays, reused once no state holds them."""
    no_log: dict[tuple[int, int, int], np.ndarray] = field(default_factory=dict)
    """Scratch logs by (N, T, S), for the fits' kernel when the store is not used."""
    angles: dict[SonarLayout, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """(mount bearings (S,), pointing angles (S,)) [rad] by layout, as the fits' kernel reads
    them (which never writes them)."""
    packed: dict[tuple, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """The packed tick's constant blocks by (layout, state shape)."""
    last_packed: tuple | None = None
    """(layout, shape, blocks) of the latest packed tick, found again by identity."""
    ring: TwoSets[tuple] = field(default_factory=TwoSets)
    """(shape, writable blocks, their read-only views) the packed ticks write in turn
    (:class:`~mecanav.two_sets.TwoSets`)."""

    @classmethod
    def of(cls, cfg: KalmanOptions, min_speed_m_s: float) -> KernelData:
        """The constants and nodes of the options (frames are added per layout)."""
        return cls(
            kalman_constants(cfg, min_speed_m_s), node_table(cfg), {}, extent_params(cfg),
            motion_params(cfg, min_speed_m_s),
        )  # fmt: skip

    def layout_angles(self, layout: SonarLayout) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`angles` of ``layout``, made on first use."""
        out = self.angles.get(layout)
        if out is None:
            out = self.angles[layout] = (
                np.array(layout.mount_angle_rad, dtype=float),
                np.array(layout.pointing_angle_rad, dtype=float),
            )
        return out

    def packed_constants(
        self, layout: SonarLayout, shape: tuple[int, int, int], cfg: KalmanOptions
    ) -> tuple[np.ndarray, np.ndarray]:
        """The packed tick's constant blocks (:func:`constant_blocks`) for ``layout`` and
        states of ``shape``, made on first use (``cfg``: the options these data are of)."""
        last = self.last_packed
        if last is not None and last[0] is layout and last[1] == shape:
            return last[2]
        out = self.packed.get((layout, shape))
        if out is None:
            mount, pointing = self.layout_angles(layout)
            arrays = (self.constants, self.nodes, self.frame(layout), self.extent, self.motion,
                      mount, pointing)  # fmt: skip
            out = self.packed[(layout, shape)] = constant_blocks(
                shape, float(cfg.track_timeout_s), float(cfg.obstacle_radius_m),
                float(layout.mount_radius_m), arrays,
            )  # fmt: skip
        self.last_packed = (layout, shape, out)
        return out

    def frame(self, layout: SonarLayout) -> np.ndarray:
        """(5, S) mount offsets, pointing directions and angles, as the numpy rows form them."""
        out = self.frames.get(layout)
        if out is None:
            mount = np.asarray(layout.mount_angle_rad, dtype=float)
            point = np.asarray(layout.pointing_angle_rad, dtype=float)
            rad = layout.mount_radius_m
            rows = [rad * np.cos(mount), rad * np.sin(mount), np.cos(point), np.sin(point), point]
            out = self.frames[layout] = np.ascontiguousarray(np.stack(rows))
        return out


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only C-contiguous view (or copy) of a state array: the kernels' one input type."""
    if not a.flags.c_contiguous:
        a = np.ascontiguousarray(a)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def _q(dt_s: float, q: float, factor: float = 1.0) -> np.ndarray:
    """(q dt³/3, q dt²/2, q dt) and the same of f q (f the coasting tracks' ``factor``),
    formed as the numpy prediction forms them; made once per (dt, q, f) for the last few
    nonzero steps (the kernels only read it)."""
    key = (dt_s, q, factor)
    out = _Q.get(key) if dt_s else None  # (0.0 and -0.0 are one key: not kept)
    if out is None:
        fq = factor * q
        out = np.array([
            q * dt_s**3 / 3.0, q * dt_s**2 / 2.0, q * dt_s,
            fq * dt_s**3 / 3.0, fq * dt_s**2 / 2.0, fq * dt_s,
        ])  # fmt: skip
        if dt_s:
            if len(_Q) >= 64:
                _Q.clear()
            _Q[key] = out
    return out


_Q: dict[tuple[float, float, float], np.ndarray] = {}
"""The arrays of :func:`_q` by (dt [s], q, factor)."""


def update_state(
    state: KalmanState, inp: TrackerInput, cfg: KalmanOptions, data: KernelData,
    n_spans: int | None = None,
) -> KalmanState:  # fmt: skip
    """:func:`mecanav.perception.kalman.tracker.update_state` by the kernels ("cone" model),
    the worlds spread over ``n_spans`` threads' spans (None: :func:`mecanav.threads.spans`).

    Raises:
        ValueError: If the time is earlier than the state's time or ``fired`` has a bad shape.
    """
    t_s, r, fired = tick_readings(state.t_s, inp)
    path = readonly(np.array(inp.path_dir, dtype=float))
    tid, seen = _frozen(state.track_id), _frozen(state.last_seen_s)
    if not fired.any():
        if any_stale(tid, seen, t_s, cfg.track_timeout_s):
            return _coast(state, t_s, path, cfg)
        # What _coast returns when nothing expires: only the time and the path change.
        return KalmanState(
            t_s, state.t_pred_s, state.track_id, state.x, state.P, state.birth_s,
            state.last_seen_s, state.n_readings, state.next_id, path, state.compact,
        )  # fmt: skip
    dt_pred = 0.0 if math.isnan(state.t_pred_s) else t_s - state.t_pred_s
    n_spans = spans(tid.shape[0]) if n_spans is None else n_spans
    update = kalman_update if n_spans == 1 else partial(_with_spans, kalman_update_threads, n_spans)
    out = update(
        tid,
        _frozen(state.x),
        _frozen(state.P),
        _frozen(state.birth_s),
        seen,
        _frozen(state.n_readings),
        _frozen(state.next_id),
        kernel_array(r),
        kernel_array(fired, np.bool_),
        kernel_array(inp.pose_est),
        kernel_array(path),
        t_s,
        dt_pred,
        _q(dt_pred, cfg.process_noise_m2_s3, cfg.coast_noise_factor),
        data.constants,
        data.nodes,
        data.frame(inp.readings.layout),
    )
    tid, x, P, birth, seen, nread, next_id = (readonly(a) for a in out)
    return KalmanState(t_s, t_s, tid, x, P, birth, seen, nread, next_id, path)


def update_packed(
    state: KalmanState, inp: TrackerInput, cfg: KalmanOptions, data: KernelData,
    held: tuple | None = None,
) -> PackedState:  # fmt: skip
    """:func:`update_state` and :func:`update_fits` (where the tracker calls it) and the new
    state's table in one kernel call (:func:`mecanav.perception.kalman.compiled.packed.tick`),
    for a state :func:`~mecanav.perception.kalman.packed.packable` or packed by this
    tracker's ``data``.

    The kernel writes into blocks handed to it: new ones, or where the input says ``reuse``
    and the tick continues from the state the last one returned, the blocks of that state's
    predecessor (two block sets in turn). A state's arrays (and its table's) then hold until
    the update after the next one.

    ``held``: :func:`~mecanav.perception.kalman.packed.blocks_of` the state, if the caller
    has it (None: found here).

    Raises:
        ValueError: If the time is earlier than the state's time or ``fired`` has a bad shape.
    """
    if held is None:
        held = blocks_of(state, data)
    blocks, shape = pack(state) if held is None else held
    rd = inp.readings
    r, fired = rd.ranges_m, rd.fired
    if (
        type(r) is np.ndarray and type(fired) is np.ndarray and r.ndim == 2
        and fired.shape == r.shape
    ):  # fmt: skip
        t_s = check_time(inp.t_s, state.t_s)  # (tick_readings' checks; kernel_array converts)
    else:
        t_s, r, fired = tick_readings(state.t_s, inp)
    t_pred = state.t_pred_s
    dt = 0.0 if math.isnan(t_pred) else t_s - t_pred
    cf, ci = data.packed_constants(inp.readings.layout, shape, cfg)
    last = data.ring.written
    going_on = inp.reuse and last is not None and last[0] == shape and blocks is last[2]
    _, writable, views = data.ring.take(going_on, lambda: (shape, *_new_blocks(shape)))
    t_new = tick(
        *blocks, *writable, cf, ci, kernel_array(r), kernel_array(fired, np.bool_),
        kernel_array(inp.pose_est), kernel_array(inp.path_dir), t_s, dt,
        _q(dt, cfg.process_noise_m2_s3, cfg.coast_noise_factor),
    )  # fmt: skip
    return PackedState.of(views, shape, t_s, t_new, data)


def _new_blocks(shape: tuple[int, int, int]) -> tuple[tuple, tuple]:
    """Four blocks for packed states of ``shape``: (the writable blocks, read-only views of
    them)."""
    o = offsets(*shape)
    w = tuple(np.empty(o[b, -1], dtype=d) for b, d in enumerate(_BLOCK_TYPES))
    views = tuple(a.view() for a in w)
    for a in views:
        a.flags.writeable = False
    return w, views


_BLOCK_TYPES = (np.float64, np.int64, np.bool_, np.int8)
"""The packed state's blocks' dtypes, in order."""


def state_tracks(
    state: KalmanState, cfg: KalmanOptions, data: KernelData, radius_m: np.ndarray | None = None
) -> Tracks:
    """:func:`mecanav.perception.kalman.tracker.state_tracks` by the kernels (with the radius
    column ``radius_m``, if given)."""
    t = 0.0 if math.isnan(state.t_s) else state.t_s
    dt = 0.0 if math.isnan(state.t_pred_s) else t - state.t_pred_s
    tid, x, P, path = (
        _frozen(state.track_id),
        _frozen(state.x),
        _frozen(state.P),
        _frozen(state.path_dir),
    )
    if dt > 0.0:
        pos, cov, direction = predicted_table(
            tid, x, P, path, dt, _q(dt, cfg.process_noise_m2_s3), data.constants
        )
        position, covariance = readonly(pos), readonly(cov)
    else:
        position, covariance = state.x[..., :2], state.P
        direction = directions(tid, x, P, path, data.constants)
    return track_table(
        state.t_s,
        track_id=state.track_id,
        position_m=position,
        velocity_m_s=state.x[..., 2:],
        covariance=covariance,
        birth_s=state.birth_s,
        n_readings=state.n_readings,
        last_seen_s=state.last_seen_s,
        direction=readonly(direction),
        radius_m=radius_m,
    )


def update_fits(
    extent: Extent, track_id: np.ndarray, position_m: np.ndarray, inp: TrackerInput,
    cfg: KalmanOptions, data: KernelData, velocity_m_s: np.ndarray, n_spans: int | None = None,
) -> Extent:  # fmt: skip
    """:func:`mecanav.perception.kalman.extent.update_extent` by the kernel, the worlds spread
    over ``n_spans`` threads' spans (None: :func:`mecanav.threads.spans` of the batch)."""
    rd, n = inp.readings, track_id.shape[0]
    layout = rd.layout
    if is_scalar(inp.t_s):  # (the fresh arrays the broadcasts below were copied into)
        t = np.full(n, float(inp.t_s))
    else:
        t = np.array(np.broadcast_to(np.asarray(inp.t_s, dtype=float), (n,)), dtype=float)
    fired = np.asarray(rd.fired, dtype=bool)
    if fired.shape != rd.ranges_m.shape:
        fired = np.broadcast_to(fired, rd.ranges_m.shape)
    mount, pointing = data.layout_angles(layout)
    f, mo = extent.fit, extent.motion
    moving_on = mo is not None
    m = mo if moving_on else _no_motion(n, track_id.shape[1])
    m_in = tuple(_frozen(a) for a in (
        m.records, m.count, m.fits, m.holds, m.moving, m.t_ref_s, m.centre_m, m.velocity_m_s,
        m.radius_m, m.direction,
    ))  # fmt: skip
    ring, log = _ring(data, m_in[0], moving_on, len(mount))
    n_spans = spans(n) if n_spans is None else n_spans
    out, m_out = _fit_arrays(data, n, track_id.shape[1], extent.sums.shape[2])
    (
        extent_update_into
        if n_spans == 1
        else partial(_with_spans, extent_update_threads_into, n_spans)
    )(
        _frozen(extent.track_id), _frozen(extent.origin_m), _frozen(extent.sums),
        _frozen(extent.t_last_s), _frozen(extent.drift_m_s), _frozen(f.holds), _frozen(f.fits),
        _frozen(f.centre_m), _frozen(f.radius_m),
        _frozen(track_id), np.array(position_m, dtype=float), t,
        np.array(inp.pose_est, dtype=float), mount, pointing, float(layout.mount_radius_m),
        np.array(rd.ranges_m, dtype=float), np.array(fired, dtype=bool), data.extent,
        m_in, np.array(velocity_m_s, dtype=float), np.array(inp.path_dir, dtype=float),
        data.motion, moving_on, ring, log, out, m_out,
    )  # fmt: skip
    new_id, origin, sums, t_last, drift, holds, fits, centre, radius = (view_of(a) for a in out)
    if (
        not track_id.flags.writeable
        and new_id.shape == track_id.shape
        and (new_id == track_id).all()
    ):
        new_id = track_id  # the state's own ids: the next update's check is then one `is`
    motion = Motion(records_view(ring), *(view_of(a) for a in m_out)) if moving_on else None
    held = bool(holds.any() or (moving_on and motion.holds.any()))
    return Extent(
        new_id, origin, sums, t_last, drift, Fit(holds, fits, centre, radius), motion, held
    )


def _fit_arrays(data: KernelData, n: int, cap: int, n_sums: int) -> tuple[tuple, tuple]:
    """(fits, moving fits) arrays the fits' kernel writes into (:func:`fit_outputs`' shapes
    and types), kept by ``data`` and reused once no state holds them
    (:class:`~mecanav.perception.kalman.compiled.outputs.FreeSets`)."""
    arrays = data.fit_sets.take((n, cap, n_sums), lambda: _flat(fit_outputs(n, cap, n_sums)))
    return arrays[:9], arrays[9:]


def _flat(parts: tuple[tuple, tuple]) -> tuple[np.ndarray, ...]:
    """:func:`fit_outputs`' two tuples as one."""
    return (*parts[0], *parts[1])


def _with_spans(kernel: Callable[..., Any], n_spans: int, *args: Any) -> Any:
    """``kernel(*args, n_spans)``: a threaded kernel called with its spans last."""
    return kernel(*args, n_spans)


def _ring(data: KernelData, records: np.ndarray, moving_on: bool, n_sensors: int) -> tuple:
    """(buffer, log) the fits' kernel writes the ring buffers and its log of them into: the
    tracker's :class:`~mecanav.perception.kalman.compiled.rings.RingStore` for a batch of at
    least :data:`~mecanav.perception.kalman.compiled.rings.RING_MIN_WORLDS` worlds, else a copy
    and a log of no use."""
    if moving_on and records.shape[0] >= RING_MIN_WORLDS:
        return data.rings.prepare(records, n_sensors)
    key = (*records.shape[:2], n_sensors)
    log = data.no_log.get(key)
    if log is None:
        log = data.no_log[key] = log_array(records.shape[0], n_sensors, records.shape[1])
    return np.array(records), log


_EMPTY_MOTION: dict[tuple[int, int], Motion] = {}
"""Empty moving fits (buffers of one echo) by (worlds, slots), passed to the kernel when the
moving fit is off (it reads them but writes nothing the tracker keeps)."""


def _no_motion(n_worlds: int, capacity: int) -> Motion:
    """The empty moving fits of that shape (made once)."""
    key = (n_worlds, capacity)
    if key not in _EMPTY_MOTION:
        _EMPTY_MOTION[key] = init_motion(n_worlds, capacity, 1)
    return _EMPTY_MOTION[key]


_NO_MOTION = tuple(
    np.zeros((0, 0, *tail), dtype=dt) for tail, dt in (
        ((), np.bool_), ((), float), ((2,), float), ((2,), float), ((), float), ((), np.int8),
    )
)  # fmt: skip
"""The table kernel's moving fits where there are none."""


def table_with_fits(
    tracks: Tracks, extent: Extent | None, cfg: KalmanOptions, t_s: float | np.ndarray,
    data: KernelData,
) -> Tracks:  # fmt: skip
    """:func:`mecanav.perception.kalman.extent.with_extent` by the kernel, for a table that
    carries the assumed radius column already (as the tracker's own table does)."""
    if extent is None or not extent.any_held:
        return tracks
    f, mo, n = extent.fit, extent.motion, tracks.track_id.shape[0]
    m_in = _NO_MOTION if mo is None else tuple(_frozen(a) for a in (
        mo.holds, mo.t_ref_s, mo.centre_m, mo.velocity_m_s, mo.radius_m, mo.direction,
    ))  # fmt: skip
    out = merge_table(
        _frozen(tracks.track_id), _frozen(tracks.position_m), _frozen(tracks.velocity_m_s),
        _frozen(tracks.direction), _frozen(extent.track_id), _frozen(f.holds),
        _frozen(f.centre_m), _frozen(f.radius_m), float(cfg.obstacle_radius_m), m_in,
        np.full(n, float(t_s)) if np.ndim(t_s) == 0 else np.array(t_s, dtype=float),
        data.extent,
    )  # fmt: skip
    position, velocity, direction, radius = (readonly(a) for a in out)
    t = tracks  # (built directly: dataclasses.replace costs more per tick)
    return Tracks(
        t.track_id, position, velocity, t.covariance, t.age_s, t.n_readings, t.last_seen_s,
        direction, radius,
    )  # fmt: skip


def warm() -> float:
    """Compile (or load from the disk cache) the tracker's kernels; returns the seconds it took.

    Runs a few updates of a scripted scene (births, updates near and far, silences, merging)
    and reads their tables, then drives past a standing disc until its size fit holds, so that
    every kernel the tracker calls is compiled (the fit's update and table merge too, and the
    copy of the ring buffers' changed entries): once with the packed tick of small batches,
    once with the kernels stage by stage, as larger batches call them.
    """
    from mecanav.perception.checks import check_tracker  # (imports the tracker registry)
    from mecanav.perception.kalman.tracker import KalmanTracker

    t0 = time.perf_counter()
    packed = KalmanTracker.packed_max_worlds
    try:
        for max_worlds in (packed, 0):  # the packed tick, then the kernels stage by stage
            KalmanTracker.packed_max_worlds = max_worlds
            check_tracker("kalman")
            _warm_fits()
    finally:
        KalmanTracker.packed_max_worlds = packed
    copy_logged(np.zeros((1, 1, 1, 6)), np.zeros((1, 1, 1, 6)), log_array(1, 1, 1))
    return time.perf_counter() - t0


def _warm_fits() -> None:
    """The robot at 0.28 m/s past a standing disc of 0.3 m radius, read by the sonar array,
    until the kalman tracker's table reports the disc's fitted radius (a few hundred ticks)."""
    from mecanav.perception import PerceptionConfig, make_tracker
    from mecanav.perception.base import TrackerInput, with_kernels
    from mecanav.sensing.base import WorldSnapshot, make_sensor
    from mecanav.sensing.sonar import SonarConfig

    sensor = make_sensor("sonar", SonarConfig())
    tracker = with_kernels(make_tracker(PerceptionConfig(method="kalman"), sensor), True)
    state, dt = tracker.init(1), 0.02
    centre, still, radius = np.array([[[2.0, 0.65]]]), np.zeros((1, 1, 2)), np.array([[0.3]])
    for k in range(int(12.0 / dt)):
        t = k * dt
        pose = np.array([[0.28 * t, 0.0, 0.0]])
        world = WorldSnapshot(t, centre, still, radius, np.ones((1, 1), dtype=bool))
        readings = sensor.read(pose, world, np.array([5], np.uint64), k, t - dt, t)
        inp = TrackerInput(t, readings, world, pose, pose, np.array([[1.0, 0.0]]))
        new = tracker.update(state, inp)
        if np.nanmax(tracker.tracks(new).radius_m, initial=0.0) > 0.2:
            if spans(MIN_WORLDS) > 1:  # the threaded kernels too, when large batches use them
                data = tracker._kernel_data[2]
                x = update_state(state, inp, tracker.options, data, n_spans=2).x
                update_fits(state.extent, new.track_id, x[..., :2], inp, tracker.options, data,
                            x[..., 2:], n_spans=2)  # fmt: skip
            return
        state = new
