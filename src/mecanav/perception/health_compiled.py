"""numba kernels of the sensor health monitor's counters and verdicts (loops over worlds × sensors).

:func:`mecanav.perception.health.health_step` is the reference: the kernel repeats its rules
for one world and sensor at a time, in the same order, so the two agree exactly (the travel
is a ``hypot`` in both). The per-sensor functions and the loops over worlds allocate
nothing and are compiled without reference counting (``_nrt=False``); the per-sensor
functions are inlined into the loops (``inline="always"``: called, with their dozen array
arguments, the fused step took about twice its time). :func:`step_kernel_threads`
spreads the fused step's worlds over numba's threads in contiguous spans
(:mod:`mecanav.threads`), with the serial loop's results bit for bit. The module is
imported on the first step of a monitor, so importing the package does not load numba; the
kernels are cached on disk (``cache=True``) and :func:`warm` compiles or loads them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mecanav.threads import MIN_WORLDS, spans

_OK, _INVALID, _STUCK, _DISAGREES = 0, 1, 2, 3


@njit(cache=True, _nrt=False, inline="always")
def _verdict(old: int, evidence: int, fired: bool, echo: bool, restart: bool, good: int,
             recover: int) -> tuple[int, int]:  # fmt: skip
    """(new reason, new good-run counter) of one sensor."""
    contradicts = False
    if old == _INVALID:
        contradicts = fired
    elif old == _STUCK:
        contradicts = restart
    elif old == _DISAGREES:
        contradicts = echo
    failed = old != _OK
    good = good + 1 if failed and contradicts else 0
    recovered = failed and good >= recover and evidence == _OK
    new = evidence if evidence != _OK else (_OK if recovered else old)
    return new, (0 if new == _OK else good)


@njit(cache=True, _nrt=False)
def health_kernel(
    ranges: np.ndarray,
    fired: np.ndarray,
    invalid: np.ndarray,
    expected: np.ndarray,
    pose: np.ndarray,
    counts: np.ndarray,
    same_range: np.ndarray,
    same_from: np.ndarray,
    reason: np.ndarray,
    limits: np.ndarray,
    stuck_motion_m: float,
) -> None:
    """Update the monitor's arrays in place for one tick's readings (allocation-free, compiled
    without reference counting).

    Args:
        ranges, fired, invalid, expected: (N, S) readings [m] and masks.
        pose: (N, 3) believed robot poses.
        counts: (4, N, S) int64 runs: invalid, same, silent, good.
        same_range: (N, S) repeated range [m]; same_from: (N, S, 2) where it began [m].
        reason: (N, S) int8 verdicts.
        limits: int64 (invalid_count, stuck_count, silent_count, recover_count).
        stuck_motion_m: Robot travel (any direction) that makes repeated ranges implausible [m].
    """
    for i in range(ranges.shape[0]):
        for j in range(ranges.shape[1]):
            _health_one(i, j, ranges, fired, invalid, True, expected[i, j], pose, counts,
                        same_range, same_from, reason, limits, stuck_motion_m)  # fmt: skip


@njit(cache=True, _nrt=False, inline="always")
def _health_one(i, j, ranges, fired, invalid, has_invalid, expected, pose, counts, same_range,
                same_from, reason, limits, stuck_motion_m):  # fmt: skip
    """World i's sensor j of :func:`health_kernel` (its arguments; ``invalid`` read only with
    ``has_invalid``, else no reading is invalid; ``expected`` this sensor's flag)."""
    f = fired[i, j]
    r = ranges[i, j]
    echo = f and r == r
    inv = has_invalid and invalid[i, j]
    ir = counts[0, i, j] + 1 if inv else (0 if f else counts[0, i, j])
    same = echo and r == same_range[i, j]
    restart = echo and not same
    sr = counts[1, i, j] + 1 if same else (1 if restart else counts[1, i, j])
    if restart:
        same_range[i, j] = r
        same_from[i, j, 0] = pose[i, 0]
        same_from[i, j, 1] = pose[i, 1]
    moved = math.hypot(pose[i, 0] - same_from[i, j, 0], pose[i, 1] - same_from[i, j, 1])
    against = f and not echo and expected
    sl = counts[2, i, j] + 1 if against else (0 if echo else counts[2, i, j])
    evidence = _OK
    if ir >= limits[0]:
        evidence = _INVALID
    elif sr >= limits[1] and moved >= stuck_motion_m:
        evidence = _STUCK
    elif sl >= limits[2]:
        evidence = _DISAGREES
    new, good = _verdict(int(reason[i, j]), evidence, f, echo, restart, counts[3, i, j], limits[3])
    counts[0, i, j], counts[1, i, j], counts[2, i, j], counts[3, i, j] = ir, sr, sl, good
    reason[i, j] = new


@njit(cache=True)
def expected_kernel(
    valid: np.ndarray, n_readings: np.ndarray, last_seen: np.ndarray, position: np.ndarray,
    pose: np.ndarray, mount: np.ndarray, pointing: np.ndarray, mount_radius: float,
    min_readings: int, max_age: float, t_s: float, half_cone: float, reach: float,
) -> np.ndarray:  # fmt: skip
    """(N, S) bool: :func:`mecanav.perception.health.expected_echoes`, world by world, only for
    the established and recent track slots (``half_cone`` = cone_fraction * fov / 2 [rad],
    ``reach`` = range_fraction * range_max [m])."""
    n, s = valid.shape[0], len(mount)
    out = np.zeros((n, s), dtype=np.bool_)
    for i in range(n):
        _expected_row(i, valid, n_readings, last_seen, position, pose, mount, pointing,
                      mount_radius, min_readings, max_age, t_s, half_cone, reach, out[i])  # fmt: skip
    return out


@njit(cache=True, _nrt=False, inline="always")
def _expected_row(i, valid, n_readings, last_seen, position, pose, mount, pointing,
                  mount_radius, min_readings, max_age, t_s, half_cone, reach, row):  # fmt: skip
    """World i of :func:`expected_kernel` (its arguments) into ``row`` (S,), which holds
    False: True where an established and recent track slot lies in the sensor's cone core."""
    for t in range(valid.shape[1]):
        if not (valid[i, t] and n_readings[i, t] >= min_readings):
            continue
        if not (t_s - last_seen[i, t]) <= max_age:
            continue
        for j in range(len(mount)):
            m = pose[i, 2] + mount[j]
            x = pose[i, 0] + mount_radius * math.cos(m)
            y = pose[i, 1] + mount_radius * math.sin(m)
            a = pose[i, 2] + pointing[j]
            heading = math.pi - (math.pi - a) % (2 * math.pi)
            dx, dy = position[i, t, 0] - x, position[i, t, 1] - y
            bearing = math.atan2(dy, dx) - heading
            bearing = abs((bearing + math.pi) % (2 * math.pi) - math.pi)
            if bearing <= half_cone and math.hypot(dx, dy) <= reach:
                row[j] = True


K_MOUNT_RADIUS, K_MAX_AGE, K_HALF_CONE, K_REACH, K_STUCK_MOTION = range(5)
N_HEAD = 5
"""Entries of the head of :func:`step_kernel`'s float constants (then the sensors' mount
bearings and axis headings, S each); its int64 constants are the four limits of
:func:`health_kernel` and the track readings that count as evidence."""


def step_constants(
    mount_radius: float, max_age: float, half_cone: float, reach: float, stuck_motion_m: float,
    mount: np.ndarray, pointing: np.ndarray, limits: np.ndarray, min_readings: int,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(float64, int64) constant arrays of :func:`step_kernel` (made once per monitor: each
    argument of a kernel costs its dispatch every call)."""
    head = [mount_radius, max_age, half_cone, reach, stuck_motion_m]
    floats = np.concatenate([np.asarray(head, dtype=np.float64), mount, pointing])
    ints = np.concatenate([np.asarray(limits, dtype=np.int64), [min_readings]]).astype(np.int64)
    return np.ascontiguousarray(floats), np.ascontiguousarray(ints)


@njit(cache=True)
def step_kernel(
    ranges: np.ndarray, fired: np.ndarray, invalid: np.ndarray, has_invalid: bool,
    valid: np.ndarray, n_readings: np.ndarray, last_seen: np.ndarray, position: np.ndarray,
    pose: np.ndarray, t_s: float, counts: np.ndarray, same_range: np.ndarray,
    same_from: np.ndarray, reason: np.ndarray, kf: np.ndarray, ki: np.ndarray,
    new_counts: np.ndarray, new_range: np.ndarray, new_from: np.ndarray,
    new_reason: np.ndarray,
) -> None:  # fmt: skip
    """One tick of the monitor with a track table, in one call: :func:`expected_kernel` of the
    table and :func:`health_kernel` on copies of the state's arrays, world by world (``invalid``
    is read only with ``has_invalid``; else no reading is invalid), with the constants ``kf``,
    ``ki`` of :func:`step_constants`. The new (counts, same_range, same_from, reason) are
    written into the last four arrays, of the shapes of the state's four (none of them an
    input); the arrays passed in are left as they were. Nothing is returned (a returned array
    is boxed for Python, about a microsecond apiece). It allocates one scratch row and hands
    everything to the loop over worlds, which allocates nothing and is compiled without
    reference counting (``_nrt=False``)."""
    _step_span(
        0, ranges.shape[0], ranges, fired, invalid, has_invalid, valid, n_readings, last_seen,
        position, pose, t_s, counts, same_range, same_from, reason, kf, ki, new_counts,
        new_range, new_from, new_reason, np.empty(ranges.shape[1], dtype=np.bool_),
    )  # fmt: skip


@njit(cache=True, parallel=True)
def step_kernel_threads(
    ranges: np.ndarray, fired: np.ndarray, invalid: np.ndarray, has_invalid: bool,
    valid: np.ndarray, n_readings: np.ndarray, last_seen: np.ndarray, position: np.ndarray,
    pose: np.ndarray, t_s: float, counts: np.ndarray, same_range: np.ndarray,
    same_from: np.ndarray, reason: np.ndarray, kf: np.ndarray, ki: np.ndarray,
    new_counts: np.ndarray, new_range: np.ndarray, new_from: np.ndarray,
    new_reason: np.ndarray, n_spans: int,
) -> None:  # fmt: skip
    """:func:`step_kernel` with the worlds cut into ``n_spans`` contiguous spans run on
    numba's threads: each world runs the same code on the same inputs as in the serial loop
    and writes only its own rows, so the results are the serial ones bit for bit."""
    n = ranges.shape[0]
    for b in prange(n_spans):
        _step_span(
            b * n // n_spans, (b + 1) * n // n_spans, ranges, fired, invalid, has_invalid,
            valid, n_readings, last_seen, position, pose, t_s, counts, same_range, same_from,
            reason, kf, ki, new_counts, new_range, new_from, new_reason,
            np.empty(ranges.shape[1], dtype=np.bool_),
        )  # fmt: skip


@njit(cache=True, _nrt=False)
def _step_span(lo, hi, ranges, fired, invalid, has_invalid, valid, n_readings, last_seen,
               position, pose, t_s, counts, same_range, same_from, reason, kf, ki, new_counts,
               new_range, new_from, new_reason, expected):  # fmt: skip
    """Worlds lo..hi-1 of :func:`step_kernel` (then its arguments and an (S,) bool scratch
    row): each world's state rows copied into the new arrays, its expected echoes (those of
    :func:`expected_kernel`), then each sensor's verdict."""
    s = ranges.shape[1]
    mount, pointing = kf[N_HEAD : N_HEAD + s], kf[N_HEAD + s : N_HEAD + 2 * s]
    for i in range(lo, hi):
        for q in range(4):
            for j in range(s):
                new_counts[q, i, j] = counts[q, i, j]
        for j in range(s):
            new_range[i, j] = same_range[i, j]
            new_from[i, j, 0], new_from[i, j, 1] = same_from[i, j, 0], same_from[i, j, 1]
            new_reason[i, j] = reason[i, j]
        for j in range(s):
            expected[j] = False
        _expected_row(
            i, valid, n_readings, last_seen, position, pose, mount, pointing,
            kf[K_MOUNT_RADIUS], ki[4], kf[K_MAX_AGE], t_s, kf[K_HALF_CONE], kf[K_REACH],
            expected,
        )  # fmt: skip
        for j in range(s):
            _health_one(i, j, ranges, fired, invalid, has_invalid, expected[j], pose,
                        new_counts, new_range, new_from, new_reason, ki,
                        kf[K_STUCK_MOTION])  # fmt: skip


def warm() -> None:
    """Compile (or load from the disk cache) the kernel with the argument types a run uses."""
    z = np.zeros((1, 1))
    b = np.zeros((1, 1), dtype=np.bool_)
    health_kernel(
        z, b, b, b, np.zeros((1, 3)), np.zeros((4, 1, 1), dtype=np.int64),
        np.full((1, 1), np.nan), np.zeros((1, 1, 2)), np.zeros((1, 1), dtype=np.int8),
        np.array([3, 6, 10, 3], dtype=np.int64), 0.1,
    )  # fmt: skip
    expected_kernel(
        np.zeros((1, 1), dtype=np.bool_), np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1)),
        np.zeros((1, 1, 2)), np.zeros((1, 3)), np.zeros(1), np.zeros(1), 0.25, 5, 0.3, 0.0,
        0.1, 2.0,
    )  # fmt: skip
    ro = _read_only
    kf, ki = step_constants(
        0.25, 0.3, 0.1, 2.0, 0.1, np.zeros(1), np.zeros(1), np.array([3, 6, 10, 3]), 5
    )
    for fired in (ro(b), b):  # (a broadcast mask, and one world's own, as the sonar gives them)
        state = (np.zeros((4, 1, 1), dtype=np.int64), np.full((1, 1), np.nan),
                 np.zeros((1, 1, 2)), np.zeros((1, 1), dtype=np.int8))  # fmt: skip
        args = (
            z, fired, np.zeros((0, 0), dtype=np.bool_), False, b,
            ro(np.zeros((1, 1), np.int64)), ro(z), ro(np.zeros((1, 1, 2))), np.zeros((1, 3)),
            0.0, *state, kf, ki, *(np.empty_like(a) for a in state),
        )  # fmt: skip
        step_kernel(*args)
        if spans(MIN_WORLDS) > 1:  # the threaded kernel too, when large batches will use it
            step_kernel_threads(*args, 2)


def _read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of a (the type the tracker's tables and the fired mask arrive as)."""
    v = a.view()
    v.flags.writeable = False
    return v
