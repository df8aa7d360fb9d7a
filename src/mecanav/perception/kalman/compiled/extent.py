"""The circle fits of :mod:`mecanav.perception.kalman.extent` as one compiled kernel.

:func:`extent_update` repeats :func:`mecanav.perception.kalman.extent.update_extent` and its
:func:`~mecanav.perception.kalman.extent.solve` one world, one sensor and one slot at a time,
in the same order (the echoes of a world are added to their slots in sensor order, as
``np.add.at`` adds them), so the two agree but for the last bits of ``exp``, ``atan2`` and the
trigonometry; worlds are taken one after another, so world i's fit never depends on N. The
moving circles of the slots that took echoes are queued and solved up to 64 at a time, side
by side (:func:`~mecanav.perception.kalman.compiled.motion.solve_queued`: each slot's numbers
are those of its own solve), or one by one in a span of a few worlds. The per-world functions
allocate nothing and are compiled without reference counting, and those :func:`_fit_worlds`
calls for each world and slot are inlined into it (numba's ``inline="always"``: each call
of a few dozen arrays passed them field by field, about a seventh of the kernel's time).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mecanav.perception.kalman.compiled.motion import (
    QUEUE,
    motion_scratch,
    queue_scratch,
    queue_slot,
    record_echo,
    solve_one,
    solve_queued,
)

SOLO_WORLDS = 8
"""Spans of fewer worlds solve each slot's moving circle alone (:func:`solve_one`): their few
slots a call do not fill a queue's vector loops."""

(
    E_R0, E_HALF_FOV, E_MEMORY, E_GATE, E_MIN_POINTS, E_STD, E_RESIDUAL, E_ALIGN, E_MIN_R,
    E_MAX_R, E_SPAN, E_DRIFT, E_COAST, E_REPORT, N_EXTENT,
) = range(15)  # fmt: skip
"""Indices of the options in the kernel's parameter vector (:func:`extent_params`)."""


def extent_params(cfg: object) -> np.ndarray:
    """The kernel's parameter vector of a tracker's options."""
    p = np.zeros(N_EXTENT)
    p[E_R0], p[E_HALF_FOV] = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    p[E_MEMORY], p[E_GATE] = cfg.extent_memory_s, cfg.extent_gate_m
    p[E_MIN_POINTS], p[E_STD], p[E_RESIDUAL] = (
        cfg.extent_min_points, cfg.extent_std_m, cfg.extent_residual_m
    )  # fmt: skip
    p[E_ALIGN], p[E_MIN_R], p[E_MAX_R] = (
        cfg.extent_max_alignment, cfg.extent_min_m, cfg.extent_max_m
    )  # fmt: skip
    p[E_SPAN], p[E_DRIFT] = cfg.extent_min_span_s, cfg.extent_max_drift_m_s
    p[E_COAST], p[E_REPORT] = cfg.extent_moving_coast_s, cfg.extent_moving_report_s
    return p


@njit(cache=True, _nrt=False)
def _wrap(a: float) -> float:
    """An angle in (-pi, pi]."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


@njit(cache=True, _nrt=False, inline="always")
def _solve(s, ox, oy, p, holds_out, fits_out, centre_out, radius_out, w_idx, t_idx):
    """The circle of one slot's sums s (N_SUMS,) relative to (ox, oy) into the outputs at
    (w_idx, t_idx) (the formulas of ``extent.solve``, in its order)."""
    w, sx, sy, sxx, sxy, syy, sxz, syz, sz, szz, st, stt = (
        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11]
    )  # fmt: skip
    m00, m01, m02, m11, m12, m22 = 4.0 * sxx, 4.0 * sxy, 2.0 * sx, 4.0 * syy, 2.0 * sy, w
    b0, b1, b2 = 2.0 * sxz, 2.0 * syz, sz
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    ok = w >= p[E_MIN_POINTS] and det > 1e-12 * max(m00 * m11 * m22, 1e-300)
    inv = 1.0 / det if ok else np.nan
    c11, c12, c22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
    px = (c00 * b0 + c01 * b1 + c02 * b2) * inv
    py = (c01 * b0 + c11 * b1 + c12 * b2) * inv
    alpha = (c02 * b0 + c12 * b1 + c22 * b2) * inv
    radius = math.sqrt(max(alpha + px * px + py * py, 0.0)) if ok else np.nan
    rss = max(szz - (px * b0 + py * b1 + alpha * b2), 0.0) if ok else np.nan
    var_y = rss / max(w - 3.0, 1e-9)
    centre_std = math.sqrt(var_y * (c00 + c11) * abs(inv)) if ok else np.nan
    gx, gy, ga = 2.0 * px, 2.0 * py, 1.0
    quad = (gx * (c00 * gx + c01 * gy + c02 * ga) + gy * (c01 * gx + c11 * gy + c12 * ga)
            + ga * (c02 * gx + c12 * gy + c22 * ga))  # fmt: skip
    two_r = max(2.0 * radius, 1e-9) if ok else np.nan
    radius_std = math.sqrt(var_y * abs(quad * inv)) / two_r if ok else np.nan
    residual = math.sqrt(rss / max(w, 1e-300)) / two_r if ok else np.nan
    spread = math.hypot(sx - w * px, sy - w * py) / max(w * radius, 1e-300) if ok else np.nan
    mean_t = st / max(w, 1e-300)
    span = math.sqrt(max(stt / max(w, 1e-300) - mean_t * mean_t, 0.0))
    holds = (
        ok and span >= p[E_SPAN] and centre_std < p[E_STD] and radius_std < p[E_STD] and residual < p[E_RESIDUAL]
        and spread < p[E_ALIGN] and radius >= p[E_MIN_R]
    )  # fmt: skip
    holds_out[w_idx, t_idx] = holds
    fits_out[w_idx, t_idx] = holds
    centre_out[w_idx, t_idx, 0] = px + ox
    centre_out[w_idx, t_idx, 1] = py + oy
    radius_out[w_idx, t_idx] = min(max(radius, p[E_MIN_R]), p[E_MAX_R]) if ok else np.nan


@njit(cache=True, _nrt=False, inline="always")
def _no_circle(w, t, holds_out, fits_out, centre_out, radius_out):
    """What :func:`_solve` writes for a slot without a track, whose sums are all 0: the
    determinant 0, so no circle (its centre 0 times ``inv``, a NaN of ``np.nan``'s bits, plus
    a finite origin: that NaN; its radius ``np.nan``)."""
    holds_out[w, t] = fits_out[w, t] = False
    centre_out[w, t, 0] = centre_out[w, t, 1] = radius_out[w, t] = np.nan


@njit(cache=True, _nrt=False, inline="always")
def _assign(w, track_id, pose, mount, pointing, mount_radius, ranges, fired, cx, cy, rr, p, best,
            qx, qy, got, sensor):  # fmt: skip
    """World w's echoes: each heard echo placed toward every slot's centre (cx, cy), and given to
    the slot whose rim (radius rr) it lies nearest within the gate: best (S,) its slot or -1,
    (qx, qy) (S,) its point, got (T,) the slots given an echo, sensor (S, 3) the heard
    sensors' world position and axis heading (for :func:`_record`).

    A slot is passed over, as one whose echo point cannot lie nearer its rim than the best
    one so far or than the gate, where a lower bound of that distance says so: the echo point
    lies at the range r from the sensor, so its distance from the centre is within r of the
    sensor's, d, and its rim distance at least max(|d - r| - R, R - d - r); with a margin of
    1 µm for the bound's rounding, the slot's own distance would not have been smaller, and
    the choice is the one the full loop makes."""
    theta = pose[w, 2]
    for s in range(len(mount)):
        best[s] = -1
        r = ranges[w, s]
        if not (fired[w, s] and r == r):
            continue
        m = theta + mount[s]
        sx, sy = pose[w, 0] + mount_radius * math.cos(m), pose[w, 1] + mount_radius * math.sin(m)
        axis = _wrap(theta + pointing[s])
        sensor[s, 0], sensor[s, 1], sensor[s, 2] = sx, sy, axis
        miss_best, slot = np.inf, 0
        bx, by = 0.0, 0.0
        for t in range(track_id.shape[1]):
            if track_id[w, t] < 0:
                continue
            rx, ry = cx[t] - sx, cy[t] - sy
            d = math.hypot(rx, ry)
            if max(abs(d - r) - rr[t], rr[t] - (d + r)) - 1e-6 >= min(miss_best, p[E_GATE]):
                continue
            bearing = math.atan2(ry, rx) - axis
            bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
            h = axis + min(max(bearing, -p[E_HALF_FOV]), p[E_HALF_FOV])
            x, y = sx + r * math.cos(h), sy + r * math.sin(h)
            miss = abs(math.hypot(x - cx[t], y - cy[t]) - rr[t])
            if miss < miss_best:
                miss_best, slot, bx, by = miss, t, x, y
        if miss_best < p[E_GATE]:
            best[s], qx[s], qy[s] = slot, bx, by
            got[slot] = True


@njit(cache=True, _nrt=False, inline="always")
def _fade(w, t_s, sums, t_last, got, steps, p):
    """The sums of world w's slots given echoes faded to this update and their times made
    relative to it; steps (T,) the time since each one's previous points [s]."""
    for t in range(sums.shape[1]):
        if got[t]:
            dt = t_s[w] - t_last[w, t]
            step = dt if dt == dt else 0.0
            steps[t] = step
            fade = math.exp(-step / p[E_MEMORY])
            for k in range(sums.shape[2]):
                sums[w, t, k] = sums[w, t, k] * fade
            s0, s1 = sums[w, t, 0], sums[w, t, 10]
            sums[w, t, 10] = s1 - step * s0
            sums[w, t, 11] = sums[w, t, 11] - 2.0 * step * s1 + step * step * s0
            t_last[w, t] = t_s[w]


@njit(cache=True, _nrt=False, inline="always")
def _add(w, best, qx, qy, origin, sums):
    """World w's echo points added to their slots' sums, in sensor order."""
    for s in range(len(best)):
        t = best[s]
        if t < 0:
            continue
        px, py = qx[s] - origin[w, t, 0], qy[s] - origin[w, t, 1]
        z = px * px + py * py
        terms = (1.0, px, py, px * px, px * py, py * py, px * z, py * z, z, z * z, 0.0, 0.0)
        for k in range(sums.shape[2]):
            sums[w, t, k] += terms[k]


@njit(cache=True, _nrt=False, inline="always")
def _stands(w, t, same, got, step, prev_centre, prev_holds, centre, drift, p, holds):  # fmt: skip
    """Slot (w, t)'s drift averaged with its circle's new displacement, and its hold withdrawn
    if the circle moves faster than the drift limit (twice it for a circle that held)."""
    ox, oy = prev_centre[w, t, 0], prev_centre[w, t, 1]
    nx, ny = centre[w, t, 0], centre[w, t, 1]
    if got and same and step > 0.0 and ox == ox and nx == nx:
        dx, dy = (nx - ox) / step, (ny - oy) / step
        alpha = 1.0 - math.exp(-step / p[E_MEMORY])
        if drift[w, t, 0] != drift[w, t, 0]:
            drift[w, t, 0], drift[w, t, 1] = dx, dy
        else:
            drift[w, t, 0] = drift[w, t, 0] + alpha * (dx - drift[w, t, 0])
            drift[w, t, 1] = drift[w, t, 1] + alpha * (dy - drift[w, t, 1])
    limit = (2.0 if prev_holds[w, t] and same else 1.0) * p[E_DRIFT]
    if not (math.hypot(drift[w, t, 0], drift[w, t, 1]) < limit):
        holds[w, t] = False


@njit(cache=True, _nrt=False, inline="always")
def _setup(w, prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_fits, prev_centre,
           prev_radius, track_id, position, t_s, p, m_in, moving_on, new_id, origin, sums, t_last,
           drift, rec, count, cx, cy, rr, got, steps, log, m_out, kept):  # fmt: skip
    """World w's slots carried over (or started anew), and the centre and rim each one's
    echoes are placed toward: the standing circle where it fits, the moving circle carried
    to t_s where it holds (solved at most ``extent_moving_coast_s`` ago) and moves or no
    standing one fits, else the filter's centre and R0. ``rec`` holds the previous ring
    buffers already: a slot that changed track is emptied (and logged) if it held echoes (a
    slot holds echoes exactly when its count is above 0). Every entry of the world's rows of
    the outputs not carried over gets the value of a new slot (the outputs may hold an older
    update's numbers): id -1, sums 0, times and drift NaN, count 0, the moving fits' empty
    values (:func:`_empty_motion`) — but for a slot without a track whose id in the outputs
    is -1 already (kept (T,) then True): an update wrote that slot's rows, and they hold
    those values (:func:`_no_circle`'s too) but for the origin."""
    m_count = m_in[1]
    for t in range(track_id.shape[1]):
        valid = track_id[w, t] >= 0
        same = valid and prev_id[w, t] == track_id[w, t]
        kept[t] = not valid and new_id[w, t] == -1
        new_id[w, t] = track_id[w, t] if valid else -1
        if not kept[t]:
            _empty_motion(w, t, m_out)
        if valid:  # (a slot without a track places no echo)
            _placing(w, t, same, prev_fits, prev_centre, prev_radius, position, t_s, p, m_in,
                     moving_on, cx, cy, rr)  # fmt: skip
        if same:
            origin[w, t, 0], origin[w, t, 1] = prev_origin[w, t, 0], prev_origin[w, t, 1]
            for k in range(sums.shape[2]):
                sums[w, t, k] = prev_sums[w, t, k]
            t_last[w, t] = prev_t[w, t]
            drift[w, t, 0], drift[w, t, 1] = prev_drift[w, t, 0], prev_drift[w, t, 1]
            count[w, t] = m_count[w, t] if moving_on else 0
        else:
            x0, y0 = position[w, t, 0], position[w, t, 1]
            origin[w, t, 0] = x0 if x0 == x0 else 0.0
            origin[w, t, 1] = y0 if y0 == y0 else 0.0
            if not kept[t]:
                for k in range(sums.shape[2]):
                    sums[w, t, k] = 0.0
                t_last[w, t] = drift[w, t, 0] = drift[w, t, 1] = np.nan
                count[w, t] = 0
        if not moving_on or (not same and m_count[w, t] > 0):  # an empty buffer
            for k in range(rec.shape[2]):
                for j in range(rec.shape[3]):
                    rec[w, t, k, j] = np.nan
            _log(log, w, t, -1)
        got[t] = False
        steps[t] = 0.0


@njit(cache=True, _nrt=False, inline="always")
def _placing(w, t, same, prev_fits, prev_centre, prev_radius, position, t_s, p, m_in, moving_on,
             cx, cy, rr):  # fmt: skip
    """Slot (w, t)'s centre (cx, cy)[t] and rim rr[t] its echoes are placed toward (see
    :func:`_setup`)."""
    _, _, m_holds, m_moving, m_tref, m_centre, m_vel, m_rad = m_in
    holds = same and prev_fits[w, t]
    cx[t] = prev_centre[w, t, 0] if holds else position[w, t, 0]
    cy[t] = prev_centre[w, t, 1] if holds else position[w, t, 1]
    rr[t] = prev_radius[w, t] if holds else p[E_R0]
    dt = t_s[w] - m_tref[w, t]
    if moving_on and same and m_holds[w, t] and dt <= p[E_COAST] and (m_moving[w, t] or not holds):
        cx[t] = m_centre[w, t, 0] + m_vel[w, t, 0] * dt
        cy[t] = m_centre[w, t, 1] + m_vel[w, t, 1] * dt
        rr[t] = min(max(m_rad[w, t], p[E_MIN_R]), p[E_MAX_R])


@njit(cache=True, _nrt=False, inline="always")
def _empty_motion(w, t, m_out):
    """Slot (w, t)'s moving fit without a circle (not fitted, not held, not moving, time,
    centre, velocity and radius NaN, direction 0), as a new slot starts."""
    o_fits, o_holds, o_moving, o_tref, o_centre, o_vel, o_rad, o_dir = m_out
    o_fits[w, t] = o_holds[w, t] = o_moving[w, t] = False
    o_tref[w, t] = o_rad[w, t] = np.nan
    o_centre[w, t, 0] = o_centre[w, t, 1] = o_vel[w, t, 0] = o_vel[w, t, 1] = np.nan
    o_dir[w, t] = 0


@njit(cache=True, _nrt=False)
def _log(log, w, t, k):
    """Entry (w, t, k) of the ring buffers (k = -1: the whole slot) added to world w's log of
    changed entries (log[w, -1, 0] counts them)."""
    i = log[w, -1, 0]
    log[w, i, 0], log[w, i, 1], log[w, i, 2] = w, t, k
    log[w, -1, 0] = i + 1


@njit(cache=True, _nrt=False, inline="always")
def _record(w, best, sensor, ranges, t_s, rec, count, log):
    """World w's assigned echoes written to their slots' ring buffers, in sensor order (and
    logged), with their sensors' positions and axes as :func:`_assign` found them."""
    for s in range(len(best)):
        if best[s] < 0:
            continue
        _log(log, w, best[s], count[w, best[s]] % rec.shape[2])
        record_echo(rec, count, w, best[s], t_s[w], sensor[s, 0], sensor[s, 1], sensor[s, 2],
                    ranges[w, s])  # fmt: skip


@njit(cache=True, _nrt=False, inline="always")
def _motion(w, t, same, got, t_s, fits_out, centre_out, radius_out, position, velocity, path_dir,
            p, m_in, m_out, start, prior, q):  # fmt: skip
    """Slot (w, t)'s moving circle: queued to be solved again if it took echoes (from its
    previous circle where that fits, else from the standing circle that fits, else the
    filter's state; see :func:`~mecanav.perception.kalman.compiled.motion.solve_queued`),
    kept if not, none for a slot that changed track. Returns the number of slots queued."""
    _, _, m_fits, m_holds, m_moving, m_tref, m_centre, m_vel, m_rad, m_dir = m_in
    o_fits, o_holds, o_moving, o_tref, o_centre, o_vel, o_rad, o_dir = m_out
    if got:
        if fits_out[w, t]:
            prior[0], prior[1] = centre_out[w, t, 0], centre_out[w, t, 1]
            prior[2], prior[3], prior[4] = 0.0, 0.0, radius_out[w, t]
        else:
            prior[0], prior[1] = position[w, t, 0], position[w, t, 1]
            prior[2], prior[3], prior[4] = velocity[w, t, 0], velocity[w, t, 1], p[E_R0]
        dt = t_s[w] - m_tref[w, t]
        if same and m_fits[w, t] and dt <= p[E_COAST]:
            start[0] = m_centre[w, t, 0] + m_vel[w, t, 0] * dt
            start[1] = m_centre[w, t, 1] + m_vel[w, t, 1] * dt
            start[2], start[3], start[4] = m_vel[w, t, 0], m_vel[w, t, 1], m_rad[w, t]
        else:
            for i in range(5):
                start[i] = prior[i]
        return queue_slot(q, w, t, t_s[w], start, prior, path_dir[w, 0], path_dir[w, 1])
    if same:
        recent = t_s[w] - m_tref[w, t] <= p[E_COAST]
        o_fits[w, t], o_holds[w, t] = m_fits[w, t] and recent, m_holds[w, t]
        o_moving[w, t] = m_moving[w, t]
        o_tref[w, t], o_dir[w, t], o_rad[w, t] = m_tref[w, t], m_dir[w, t], m_rad[w, t]
        for j in range(2):
            o_centre[w, t, j], o_vel[w, t, j] = m_centre[w, t, j], m_vel[w, t, j]
    return q[6][0]


@njit(cache=True)
def extent_update(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds, prev_fits,
                  prev_centre, prev_radius, track_id, position, t_s, pose, mount, pointing, mount_radius,
                  ranges, fired, p, m_in, velocity, path_dir, pm, moving_on, rec,
                  log):  # fmt: skip
    """One update of the fits of N worlds.

    Args:
        prev_id, prev_origin, prev_sums, prev_t, prev_drift: The previous fits' arrays (N, T),
            (N, T, 2), (N, T, N_SUMS), (N, T), (N, T, 2).
        prev_holds, prev_fits, prev_centre, prev_radius: Their solution: where it holds and
            where the circle fits its points (N, T) bool, centre (N, T, 2), radius (N, T).
        track_id, position: (N, T) the filter's new ids, (N, T, 2) its new centres.
        t_s: (N,) each world's time [s].
        pose: (N, 3) the estimated robot poses; mount, pointing (S,) the sensors' body-frame
            mount bearings and axis headings [rad]; mount_radius the mount radius [m].
        ranges, fired: (N, S) the readings (NaN: no echo) and the fired sensors.
        p: The parameter vector (:func:`extent_params`).
        m_in: The previous moving fits (records, count, fits, holds, moving, t_ref, centre,
            velocity, radius, direction), as :class:`~mecanav.perception.kalman.motion.Motion`
            holds them.
        velocity: (N, T, 2) the filter's new velocities; path_dir (N, 2) the path directions.
        pm: The moving fit's parameter vector (:func:`motion_params`).
        moving_on: Whether the moving fits are kept (else ``m_in`` is passed on as it is).
        rec: (N, T, K, N_REC) writable, holding ``m_in``'s records: the new records are
            written into it (without ``moving_on``, any buffer of ``m_in``'s records' shape).
        log: (N, S + T + 1, 3) int64, the log each world's entries of ``rec`` this update
            changes are written to, (world, slot, record) or (world, slot, -1) for a whole
            slot, their number in ``log[w, -1, 0]``
            (:class:`~mecanav.perception.kalman.compiled.rings.RingStore`).

    Returns:
        The new (track_id, origin, sums, t_last, drift, holds, fits, centre, radius) arrays
        and the new moving fits (in ``m_in``'s order; empty ones without ``moving_on``), new
        arrays (:func:`extent_update_into` writes them into arrays handed to it).
    """
    fits, m_out = fit_outputs(track_id.shape[0], track_id.shape[1], prev_sums.shape[2])
    extent_update_into(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds,
                       prev_fits, prev_centre, prev_radius, track_id, position, t_s, pose, mount,
                       pointing, mount_radius, ranges, fired, p, m_in, velocity, path_dir, pm,
                       moving_on, rec, log, fits, m_out)  # fmt: skip
    return fits, (rec, m_out[0], m_out[1], m_out[2], m_out[3], m_out[4], m_out[5], m_out[6],
                  m_out[7], m_out[8])  # fmt: skip


@njit(cache=True)
def extent_update_into(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds,
                       prev_fits, prev_centre, prev_radius, track_id, position, t_s, pose, mount,
                       pointing, mount_radius, ranges, fired, p, m_in, velocity, path_dir, pm,
                       moving_on, rec, log, fits, m_out):  # fmt: skip
    """:func:`extent_update` written into ``fits`` and ``m_out``: arrays :func:`fit_outputs`
    made, or that an update wrote (none of them an input). Every entry gets its value, but
    those of the slots without a track whose id is -1 already hold theirs and are not written
    again (but for the origin; see :func:`_setup`)."""
    prev = (prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds, prev_fits,
            prev_centre, prev_radius)  # fmt: skip
    _fit_span(0, track_id.shape[0], prev, track_id, position, t_s, pose, mount, pointing,
              mount_radius, ranges, fired, p, m_in, velocity, path_dir, pm, moving_on, rec, log,
              fits, m_out)  # fmt: skip


@njit(cache=True)
def extent_update_threads(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds,
                          prev_fits, prev_centre, prev_radius, track_id, position, t_s, pose,
                          mount, pointing, mount_radius, ranges, fired, p, m_in, velocity,
                          path_dir, pm, moving_on, rec, log, n_spans):  # fmt: skip
    """:func:`extent_update` with the worlds cut into n_spans contiguous spans run on numba's
    threads (:func:`extent_update_threads_into`, into new arrays)."""
    fits, m_out = fit_outputs(track_id.shape[0], track_id.shape[1], prev_sums.shape[2])
    extent_update_threads_into(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds,
                               prev_fits, prev_centre, prev_radius, track_id, position, t_s, pose,
                               mount, pointing, mount_radius, ranges, fired, p, m_in, velocity,
                               path_dir, pm, moving_on, rec, log, fits, m_out,
                               n_spans)  # fmt: skip
    return fits, (rec, m_out[0], m_out[1], m_out[2], m_out[3], m_out[4], m_out[5], m_out[6],
                  m_out[7], m_out[8])  # fmt: skip


@njit(cache=True, parallel=True)
def extent_update_threads_into(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds,
                               prev_fits, prev_centre, prev_radius, track_id, position, t_s, pose,
                               mount, pointing, mount_radius, ranges, fired, p, m_in, velocity,
                               path_dir, pm, moving_on, rec, log, fits, m_out,
                               n_spans):  # fmt: skip
    """:func:`extent_update_into` with the worlds cut into n_spans contiguous spans run on
    numba's threads, each span with its own scratch: every world runs the same code on the
    same inputs and writes only its own rows (and its own rows of the log), so the results
    are the serial ones bit for bit."""
    prev = (prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds, prev_fits,
            prev_centre, prev_radius)  # fmt: skip
    n = track_id.shape[0]
    for b in prange(n_spans):
        _fit_span(b * n // n_spans, (b + 1) * n // n_spans, prev, track_id, position, t_s, pose,
                  mount, pointing, mount_radius, ranges, fired, p, m_in, velocity, path_dir, pm,
                  moving_on, rec, log, fits, m_out)  # fmt: skip


@njit(cache=True)
def fit_outputs(n, cap, n_sums):
    """Arrays for an update's results, not initialised (the update writes every entry) but
    for the ids, -2 (no update wrote the slot yet; see :func:`_setup`): the fits' (track_id,
    origin, sums, t_last, drift, holds, fits, centre, radius) and the moving fits' (count,
    fits, holds, moving, t_ref, centre, velocity, radius, direction)."""
    fits = (
        np.full((n, cap), -2, dtype=np.int64), np.empty((n, cap, 2)), np.empty((n, cap, n_sums)),
        np.empty((n, cap)), np.empty((n, cap, 2)),
        np.empty((n, cap), dtype=np.bool_), np.empty((n, cap), dtype=np.bool_),
        np.empty((n, cap, 2)), np.empty((n, cap)),
    )  # fmt: skip
    m_out = (
        np.empty((n, cap), dtype=np.int64),
        np.empty((n, cap), dtype=np.bool_), np.empty((n, cap), dtype=np.bool_),
        np.empty((n, cap), dtype=np.bool_), np.empty((n, cap)), np.empty((n, cap, 2)),
        np.empty((n, cap, 2)), np.empty((n, cap)), np.empty((n, cap), dtype=np.int8),
    )  # fmt: skip
    return fits, m_out


@njit(cache=True)
def _fit_span(lo, hi, prev, track_id, position, t_s, pose, mount, pointing, mount_radius, ranges,
              fired, p, m_in, velocity, path_dir, pm, moving_on, rec, log, fits,
              m_all):  # fmt: skip
    """Worlds lo..hi-1 of :func:`extent_update` into their rows of the outputs, with a scratch
    of their own (a world's numbers do not depend on the worlds that used it before)."""
    count = m_all[0]
    m_out = (m_all[1], m_all[2], m_all[3], m_all[4], m_all[5], m_all[6], m_all[7], m_all[8])
    cap, n_s = track_id.shape[1], len(mount)
    steps = np.zeros(cap)
    cx, cy, rr = np.empty(cap), np.empty(cap), np.empty(cap)
    best = np.empty(n_s, dtype=np.int64)
    qx, qy = np.empty(n_s), np.empty(n_s)
    got = np.zeros(cap, dtype=np.bool_)
    m_in4 = (m_in[0], m_in[1], m_in[3], m_in[4], m_in[5], m_in[6], m_in[7], m_in[8])
    start, prior, par, res = np.empty(5), np.empty(5), np.empty(5), np.empty(4)
    scratch = motion_scratch(rec.shape[2])
    # a queue no longer than the span's slots; one lane (each slot solved alone) for a few worlds
    lanes = 1 if hi - lo < SOLO_WORLDS else min(QUEUE, (hi - lo) * cap)
    q, lane_t = queue_scratch(rec.shape[2], rec.shape[3], lanes), np.empty(lanes)
    kept = np.zeros(cap, dtype=np.bool_)
    sensor = np.empty((n_s, 3))
    per_slot = (steps, cx, cy, rr, best, qx, qy, got, start, prior, par, res, lane_t, kept,
                sensor)  # fmt: skip
    _fit_worlds(lo, hi, prev, track_id, position, t_s, pose, mount, pointing, mount_radius,
                ranges, fired, p, m_in, m_in4, velocity, path_dir, pm, moving_on, rec, log, fits,
                count, m_out, per_slot, scratch, q)  # fmt: skip


@njit(cache=True, _nrt=False)
def _fit_worlds(lo, hi, prev, track_id, position, t_s, pose, mount, pointing, mount_radius,
                ranges, fired, p, m_in, m_in4, velocity, path_dir, pm, moving_on, rec, log, fits,
                count, m_out, per_slot, scratch, q):  # fmt: skip
    """The loop over worlds lo..hi-1 of :func:`_fit_span` with its scratch (``per_slot``,
    ``scratch``, ``q``), compiled without reference counting (it allocates nothing)."""
    prev_id, prev_origin, prev_sums, prev_t, prev_drift = (
        prev[0],
        prev[1],
        prev[2],
        prev[3],
        prev[4],
    )
    prev_holds, prev_fits, prev_centre, prev_radius = prev[5], prev[6], prev[7], prev[8]
    new_id, origin, sums, t_last, drift, holds_out, fits_out, centre_out, radius_out = fits
    steps, cx, cy, rr, best, qx, qy, got, start, prior, par, res, lane_t, kept, sensor = per_slot
    solved = (m_out[0], m_out[1], m_out[2], m_out[3], m_out[4], m_out[5], m_out[6], m_out[7],
              holds_out)  # fmt: skip
    for w in range(lo, hi):
        log[w, -1, 0] = 0
        _setup(w, prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_fits, prev_centre,
               prev_radius, track_id, position, t_s, p, m_in4, moving_on, new_id, origin,
               sums, t_last, drift, rec, count, cx, cy, rr, got, steps, log, m_out,
               kept)  # fmt: skip
        _assign(w, track_id, pose, mount, pointing, mount_radius, ranges, fired, cx, cy, rr, p,
                best, qx, qy, got, sensor)  # fmt: skip
        _fade(w, t_s, sums, t_last, got, steps, p)
        _add(w, best, qx, qy, origin, sums)
        if moving_on:
            _record(w, best, sensor, ranges, t_s, rec, count, log)
        for t in range(track_id.shape[1]):
            if track_id[w, t] < 0:  # no track: no sums, and what _solve makes of none
                if not kept[t]:
                    _no_circle(w, t, holds_out, fits_out, centre_out, radius_out)
                continue  # (no drift to check; no moving circle)
            _solve(sums[w, t], origin[w, t, 0], origin[w, t, 1], p, holds_out, fits_out,
                   centre_out, radius_out, w, t)  # fmt: skip
            same = prev_id[w, t] == track_id[w, t]
            _stands(w, t, same, got[t], steps[t], prev_centre, prev_holds, centre_out, drift, p,
                    holds_out)  # fmt: skip
            if moving_on and (got[t] or same):  # (_motion leaves the other slots empty)
                queued = _motion(w, t, same, got[t], t_s, fits_out, centre_out, radius_out,
                                 position, velocity, path_dir, p, m_in, m_out, start,
                                 prior, q)  # fmt: skip
                if not got[t] and m_out[2][w, t]:
                    holds_out[w, t] = False
                if queued == len(lane_t) == 1:
                    solve_one(q, rec, pm, scratch, par, res, solved)
                elif queued == len(lane_t):
                    solve_queued(q, rec, pm, scratch, par, res, lane_t, solved)
    if q[6][0] > 0:
        solve_queued(q, rec, pm, scratch, par, res, lane_t, solved)
