"""Sensor health monitor: which range sensors of each world can still be trusted.

A sensor is marked failed, per world, on any of three kinds of evidence:

* **invalid** — ``invalid_count`` invalid readings in a row (a sensor whose echo line is
  broken times out on every firing: it is due, but reports neither an echo nor a silence);
* **stuck** — ``stuck_count`` echoes in a row with exactly the same range while the robot
  moved at least ``stuck_motion_m`` (in any direction) since the first of them: an echo off
  anything that is not moving with the robot changes with the robot's motion, and the range
  noise makes equal ranges of a live sensor rare once the robot moves at all;
* **disagrees** — ``silent_count`` silences in a row while a track that other sensors keep
  alive lies well inside the sensor's cone and range (the sensor should have heard it).

A failed sensor is trusted again after ``recover_count`` readings in a row that contradict the
evidence (valid readings; a changing range; an echo). The simulator gives the tracker only the
readings of trusted sensors, and hands the planner the (N, S) ``sensor_ok`` mask, so that a
failed sensor's sector counts as unseen, never as free. Everything is per world and
vectorized over worlds × sensors (and, for the disagreement check, the occupied track slots
only); world i's verdict depends on world i only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.bounds import bounded
from mecanav.perception.tracks import Tracks
from mecanav.sensing.base import Readings
from mecanav.sensing.layout import SonarLayout, sensor_poses
from mecanav.threads import SHORT_MIN_WORLDS, spans
from mecanav.two_sets import TwoSets

REASONS = ("ok", "invalid", "stuck", "disagrees")
"""Names of the codes of :attr:`HealthState.reason`."""
_OK, _INVALID, _STUCK, _DISAGREES = range(4)


@dataclass(frozen=True)
class HealthOptions:
    """``[health]``: the sensor health monitor's thresholds."""

    enabled: bool = True
    """Run the monitor (False: every sensor is trusted, as without it)."""
    invalid_count: int = bounded(3, "[1, 1000]")
    """Invalid readings in a row that mark a sensor failed."""
    stuck_count: int = bounded(6, "[2, 1000]")
    """Identical echo ranges in a row that mark a sensor stuck (with the motion below)."""
    stuck_motion_m: float = bounded(0.1, "[0, 100]", "m")
    """Robot travel (straight-line distance, any direction) over the identical echoes that
    makes them implausible [m]. Counting only the travel along the sensor's axis left a
    sensor stuck on an echo undetected for seconds while the robot drove across its axis
    (heading scan, rear look)."""
    silent_count: int = bounded(10, "[1, 1000]")
    """Silences in a row with a track inside the cone that mark a sensor failed."""
    track_min_readings: int = bounded(5, "[1, 100000]")
    """Readings a track needs before it counts as evidence against a silent sensor."""
    track_max_age_s: float = bounded(0.3, "(0, 100]", "s")
    """A track counts as evidence only if it was seen within this time [s]."""
    cone_fraction: float = bounded(0.35, "(0, 1]")
    """Part of the cone's half-angle the track's centre must lie within."""
    range_fraction: float = bounded(0.7, "(0, 1]")
    """Part of the maximum range the track's near edge must lie within."""
    recover_count: int = bounded(3, "[1, 1000]")
    """Contradicting readings in a row after which a failed sensor is trusted again."""


@dataclass(frozen=True)
class HealthState:
    """Per world and sensor (N, S): the monitor's counters and verdict."""

    counts: np.ndarray
    """(4, N, S) int64 runs in a row: invalid readings, equal echoes, silences against a
    track, contradicting readings while failed."""
    same_range_m: np.ndarray
    """The repeated range [m] (NaN: none)."""
    same_from_m: np.ndarray
    """(N, S, 2) robot position at the first of the repeated echoes [m]."""
    reason: np.ndarray
    """int8 code into REASONS: why the sensor is failed (0: trusted)."""

    @property
    def invalid_run(self) -> np.ndarray:
        """Invalid readings in a row."""
        return self.counts[0]

    @property
    def same_run(self) -> np.ndarray:
        """Echoes in a row with the same range as the first of them."""
        return self.counts[1]

    @property
    def silent_run(self) -> np.ndarray:
        """Silences in a row against a track inside the cone."""
        return self.counts[2]

    @property
    def good_run(self) -> np.ndarray:
        """Contradicting readings in a row (while failed)."""
        return self.counts[3]

    @property
    def ok(self) -> np.ndarray:
        """(N, S) bool, the trusted sensors."""
        return self.reason == _OK


class SensorHealthMonitor:
    """Thin holder of the options and the sensors' geometry around :func:`health_step`."""

    def __init__(
        self,
        options: HealthOptions,
        layout: SonarLayout,
        fov_rad: float,
        range_max_m: float,
        compiled: bool = True,
    ) -> None:
        """Store the thresholds and the geometry the disagreement check needs.

        Args:
            options: Thresholds.
            layout: Where the sensors sit and point.
            fov_rad: Full cone angle of a sensor [rad].
            range_max_m: Longest range a sensor reports [m].
            compiled: Update with the numba kernel (False: the numpy reference).
        """
        self.options, self.layout = options, layout
        self.fov_rad, self.range_max_m = fov_rad, range_max_m
        self.compiled = compiled
        self.limits = np.array(
            [options.invalid_count, options.stuck_count, options.silent_count,
             options.recover_count], dtype=np.int64,
        )  # fmt: skip
        self.pointing = np.asarray(layout.pointing_angle_rad, dtype=float)
        self.mount = np.asarray(layout.mount_angle_rad, dtype=float)
        self._no_invalid = np.zeros((0, 0), dtype=np.bool_)
        """The invalid mask the fused kernel is handed when no reading is invalid (unread)."""
        self._step_constants: tuple[np.ndarray, np.ndarray] | None = None
        """The fused kernel's constant arrays (made on its first step)."""
        self._sets: TwoSets[HealthState] = TwoSets()
        """The states the fused steps write in turn with ``reuse``
        (:class:`~mecanav.two_sets.TwoSets`)."""

    def init(self, n_worlds: int) -> HealthState:
        """Every sensor trusted, no evidence gathered."""
        shape = (n_worlds, self.layout.n_sensors)
        return HealthState(
            np.zeros((4, *shape), dtype=np.int64),
            np.full(shape, np.nan),
            np.zeros((*shape, 2)),
            np.zeros(shape, dtype=np.int8),
        )

    def step(
        self,
        state: HealthState,
        readings: Readings,
        pose: np.ndarray,
        tracks: Tracks | None,
        t_s: float,
        reuse: bool = False,
    ) -> HealthState:
        """Absorb one tick's readings; see :func:`health_step`.

        With ``reuse`` (and a track table, on the kernels) a step from the state the last one
        returned writes into the arrays of that state's predecessor (two sets in turn), so a
        state's arrays hold only until the next-but-one step (False: new arrays each step).
        """
        if not self.compiled:
            expected = None
            if tracks is not None:
                expected = expected_echoes(
                    tracks, pose, self.layout, self.fov_rad, self.range_max_m, t_s, self.options
                )
            return health_step(state, readings, pose, expected, self.layout, self.options)
        if tracks is not None:
            return self._fused_step(state, readings, pose, tracks, t_s, reuse)
        return self._kernel_step(state, readings, pose, None)

    def _new_state(self, state: HealthState, reuse: bool) -> HealthState:
        """The state the fused step writes: the spare of two sets where ``reuse`` and
        ``state`` is the one the last step wrote (and the shapes agree), else new arrays."""
        written = self._sets.written
        return self._sets.take(
            reuse and written is state,
            lambda: HealthState(*(np.empty(a.shape, a.dtype) for a in (
                state.counts, state.same_range_m, state.same_from_m, state.reason))),
            lambda spare: spare.counts.shape == state.counts.shape,
        )  # fmt: skip

    def _fused_step(
        self, state: HealthState, readings: Readings, pose: np.ndarray, tracks: Tracks,
        t_s: float, reuse: bool = False,
    ) -> HealthState:  # fmt: skip
        """:meth:`_kernel_step` with :meth:`_expected`, in one kernel call (the same
        arithmetic on the same arrays), into the arrays of :meth:`_new_state`."""
        shape = readings.ranges_m.shape
        fired = readings.fired
        if fired.shape != shape:
            fired = np.broadcast_to(fired, shape)
        invalid = readings.invalid
        has_invalid = invalid is not None
        o, lay = self.options, self.layout
        c = _contiguous
        new = self._new_state(state, reuse)
        kernels = _kernels()
        if self._step_constants is None:
            self._step_constants = kernels.step_constants(
                float(lay.mount_radius_m), float(o.track_max_age_s),
                float(o.cone_fraction * self.fov_rad / 2),
                float(o.range_fraction * self.range_max_m), float(o.stuck_motion_m),
                self.mount, self.pointing, self.limits, int(o.track_min_readings),
            )  # fmt: skip
        args = (
            c(readings.ranges_m, dtype=float), c(fired),
            c(invalid) if has_invalid else self._no_invalid, has_invalid, c(tracks.valid),
            c(tracks.n_readings), c(tracks.last_seen_s, dtype=float),
            c(tracks.position_m, dtype=float), c(pose, dtype=float), float(t_s), state.counts,
            state.same_range_m, state.same_from_m, state.reason, *self._step_constants,
            new.counts, new.same_range_m, new.same_from_m, new.reason,
        )  # fmt: skip
        n_spans = spans(shape[0], SHORT_MIN_WORLDS)  # (over threads: the serial loop's bits)
        if n_spans == 1:
            kernels.step_kernel(*args)
        else:
            kernels.step_kernel_threads(*args, n_spans)
        return new

    def _expected(self, tracks: Tracks | None, pose: np.ndarray, t_s: float) -> np.ndarray | None:
        """:func:`expected_echoes` by the numba kernel (None without tracks)."""
        if tracks is None:
            return None
        o, lay = self.options, self.layout
        return _kernels().expected_kernel(
            np.ascontiguousarray(tracks.valid), np.ascontiguousarray(tracks.n_readings),
            np.ascontiguousarray(tracks.last_seen_s, dtype=float),
            np.ascontiguousarray(tracks.position_m, dtype=float),
            np.ascontiguousarray(pose, dtype=float), self.mount, self.pointing,
            float(lay.mount_radius_m), int(o.track_min_readings), float(o.track_max_age_s),
            float(t_s), float(o.cone_fraction * self.fov_rad / 2),
            float(o.range_fraction * self.range_max_m),
        )  # fmt: skip

    def _kernel_step(
        self,
        state: HealthState,
        readings: Readings,
        pose: np.ndarray,
        expected: np.ndarray | None,
    ) -> HealthState:
        """:func:`health_step` by the numba kernel, on copies of the state's arrays."""
        shape = readings.ranges_m.shape
        fired = np.ascontiguousarray(np.broadcast_to(readings.fired, shape))
        none = np.zeros(shape, dtype=np.bool_)
        invalid = none if readings.invalid is None else np.ascontiguousarray(readings.invalid)
        expected = none if expected is None else expected
        new = HealthState(
            state.counts.copy(), state.same_range_m.copy(), state.same_from_m.copy(),
            state.reason.copy(),
        )  # fmt: skip
        _kernels().health_kernel(
            np.ascontiguousarray(readings.ranges_m, dtype=float), fired, invalid, expected,
            np.ascontiguousarray(pose, dtype=float), new.counts,
            new.same_range_m, new.same_from_m, new.reason, self.limits,
            float(self.options.stuck_motion_m),
        )  # fmt: skip
        return new


_F8 = np.dtype(np.float64)


def _contiguous(a: np.ndarray, dtype: type | None = None) -> np.ndarray:
    """``np.ascontiguousarray(a, dtype)``: ``a`` itself when it is a C-contiguous array of that
    dtype (as the kernels' arrays mostly come), answered without the call."""
    if type(a) is np.ndarray and a.flags.c_contiguous and a.ndim:
        d = a.dtype
        if dtype is None or (d is _F8 and dtype is float) or d == dtype:
            return a
    return np.ascontiguousarray(a, dtype=dtype)


_KERNELS: list = []
"""The kernel module, once imported (numba loads only when a compiled monitor first steps)."""


def _kernels() -> object:
    if not _KERNELS:
        from mecanav.perception import health_compiled

        _KERNELS.append(health_compiled)
    return _KERNELS[0]


def expected_echoes(
    tracks: Tracks,
    pose: np.ndarray,
    layout: SonarLayout,
    fov_rad: float,
    range_max_m: float,
    t_s: float,
    options: HealthOptions,
) -> np.ndarray:
    """(N, S) bool: a well-established, recently seen track lies inside the sensor's cone core.

    Only the occupied, established track slots are examined (compacted first).
    """
    n, s = pose.shape[0], layout.n_sensors
    out = np.zeros((n, s), dtype=bool)
    recent = (t_s - tracks.last_seen_s) <= options.track_max_age_s
    w, k = np.nonzero(tracks.valid & (tracks.n_readings >= options.track_min_readings) & recent)
    if w.size == 0:
        return out
    sensors = sensor_poses(layout, pose[w])  # (P, S, 3)
    d = tracks.position_m[w, k][:, None, :] - sensors[..., :2]
    dist = np.hypot(d[..., 0], d[..., 1])
    bearing = np.arctan2(d[..., 1], d[..., 0]) - sensors[..., 2]
    bearing = np.abs((bearing + np.pi) % (2 * np.pi) - np.pi)
    inside = (bearing <= options.cone_fraction * fov_rad / 2) & (
        dist <= options.range_fraction * range_max_m
    )
    np.logical_or.at(out, w, inside)
    return out


def health_step(
    state: HealthState,
    readings: Readings,
    pose: np.ndarray,
    expected: np.ndarray | None,
    layout: SonarLayout,
    options: HealthOptions,
) -> HealthState:
    """One tick of the monitor: update the counters from the readings, then the verdicts.

    Args:
        state: Previous state.
        readings: This tick's readings (``fired`` valid readings, ``invalid`` the timeouts).
        pose: (N, 3) robot pose the system believes [m, m, rad].
        expected: (N, S) bool, sensors a confirmed track should echo in (None: no evidence).
        layout: Where the sensors sit and point (the counters do not depend on it since the
            stuck check counts travel in any direction; kept for the callers).
        options: Thresholds.

    Returns:
        The new state (the inputs are not modified).
    """
    fired = np.broadcast_to(readings.fired, readings.ranges_m.shape)
    invalid = readings.invalid if readings.invalid is not None else np.zeros_like(fired)
    echo = fired & np.isfinite(readings.ranges_m)
    silence = fired & ~echo
    invalid_run = np.where(invalid, state.invalid_run + 1, np.where(fired, 0, state.invalid_run))
    same = echo & (readings.ranges_m == state.same_range_m)
    restart = echo & ~same
    here = np.broadcast_to(pose[:, None, :2], state.same_from_m.shape)
    same_run = np.where(same, state.same_run + 1, np.where(restart, 1, state.same_run))
    same_range = np.where(restart, readings.ranges_m, state.same_range_m)
    same_from = np.where(restart[..., None], here, state.same_from_m)
    moved = np.hypot(here[..., 0] - same_from[..., 0], here[..., 1] - same_from[..., 1])
    against = silence & (expected if expected is not None else False)
    silent_run = np.where(against, state.silent_run + 1, np.where(echo, 0, state.silent_run))
    evidence = np.select(
        [
            invalid_run >= options.invalid_count,
            (same_run >= options.stuck_count) & (moved >= options.stuck_motion_m),
            silent_run >= options.silent_count,
        ],
        [_INVALID, _STUCK, _DISAGREES],
        _OK,
    ).astype(np.int8)
    reason, good_run = _verdict(state, evidence, fired, echo, restart, options)
    counts = np.stack([invalid_run, same_run, silent_run, good_run])
    return HealthState(counts, same_range, same_from, reason)


def _verdict(
    state: HealthState,
    evidence: np.ndarray,
    fired: np.ndarray,
    echo: np.ndarray,
    restart: np.ndarray,
    options: HealthOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """New failure codes and recovery counters: fail on evidence, recover on contradiction."""
    contradicts = np.select(
        [state.reason == _INVALID, state.reason == _STUCK, state.reason == _DISAGREES],
        [fired, restart, echo],
        False,
    )
    failed = state.reason != _OK
    good_run = np.where(failed & contradicts, state.good_run + 1, 0)
    recovered = failed & (good_run >= options.recover_count) & (evidence == _OK)
    reason = np.where(evidence != _OK, evidence, np.where(recovered, _OK, state.reason))
    good_run = np.where(reason == _OK, 0, good_run)
    return reason.astype(np.int8), good_run


def trusted_readings(readings: Readings, ok: np.ndarray) -> Readings:
    """The readings of the trusted sensors only (a failed sensor reads as not fired)."""
    fired = np.broadcast_to(readings.fired, readings.ranges_m.shape) & ok
    return Readings(np.where(fired, readings.ranges_m, np.nan), fired, readings.layout)
