"""The circle fits of :mod:`mecanav.perception.kalman.extent` as one compiled kernel.

:func:`extent_update` repeats :func:`mecanav.perception.kalman.extent.update_extent` and its
:func:`~mecanav.perception.kalman.extent.solve` one world, one sensor and one slot at a time,
in the same order (the echoes of a world are added to their slots in sensor order, as
``np.add.at`` adds them), so the two agree but for the last bits of ``exp``, ``atan2`` and the
trigonometry; worlds are taken one after another, so world i's fit never depends on N.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

(
    E_R0, E_HALF_FOV, E_MEMORY, E_GATE, E_MIN_POINTS, E_STD, E_RESIDUAL, E_ALIGN, E_MIN_R,
    E_MAX_R, E_SPAN, E_DRIFT, N_EXTENT,
) = range(13)  # fmt: skip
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
    return p


@njit(cache=True)
def _wrap(a: float) -> float:
    """An angle in (-pi, pi]."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


@njit(cache=True)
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


@njit(cache=True)
def _assign(w, track_id, pose, mount, pointing, mount_radius, ranges, fired, cx, cy, rr, p, best,
            qx, qy, got):  # fmt: skip
    """World w's echoes: each heard echo placed toward every slot's centre (cx, cy), and given to
    the slot whose rim (radius rr) it lies nearest within the gate: best (S,) its slot or -1,
    (qx, qy) (S,) its point, got (T,) the slots given an echo."""
    theta = pose[w, 2]
    for s in range(len(mount)):
        best[s] = -1
        r = ranges[w, s]
        if not (fired[w, s] and r == r):
            continue
        m = theta + mount[s]
        sx, sy = pose[w, 0] + mount_radius * math.cos(m), pose[w, 1] + mount_radius * math.sin(m)
        axis = _wrap(theta + pointing[s])
        miss_best, slot = np.inf, 0
        bx, by = 0.0, 0.0
        for t in range(track_id.shape[1]):
            if track_id[w, t] < 0:
                continue
            rx, ry = cx[t] - sx, cy[t] - sy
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def extent_update(prev_id, prev_origin, prev_sums, prev_t, prev_drift, prev_holds, prev_fits,
                  prev_centre, prev_radius, track_id, position, t_s, pose, mount, pointing, mount_radius,
                  ranges, fired, p):  # fmt: skip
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

    Returns:
        The new (track_id, origin, sums, t_last, drift, holds, fits, centre, radius) arrays.
    """
    n, cap = track_id.shape
    n_s, n_sums = len(mount), prev_sums.shape[2]
    new_id = np.full((n, cap), -1, dtype=np.int64)
    origin = np.zeros((n, cap, 2))
    sums = np.zeros((n, cap, n_sums))
    t_last = np.full((n, cap), np.nan)
    drift = np.full((n, cap, 2), np.nan)
    steps = np.zeros(cap)
    holds_out = np.zeros((n, cap), dtype=np.bool_)
    fits_out = np.zeros((n, cap), dtype=np.bool_)
    centre_out = np.empty((n, cap, 2))
    radius_out = np.empty((n, cap))
    cx, cy, rr = np.empty(cap), np.empty(cap), np.empty(cap)
    best = np.empty(n_s, dtype=np.int64)
    qx, qy = np.empty(n_s), np.empty(n_s)
    got = np.zeros(cap, dtype=np.bool_)
    for w in range(n):
        for t in range(cap):
            valid = track_id[w, t] >= 0
            same = valid and prev_id[w, t] == track_id[w, t]
            if valid:
                new_id[w, t] = track_id[w, t]
            holds = same and prev_fits[w, t]
            cx[t] = prev_centre[w, t, 0] if holds else position[w, t, 0]
            cy[t] = prev_centre[w, t, 1] if holds else position[w, t, 1]
            rr[t] = prev_radius[w, t] if holds else p[E_R0]
            if same:
                origin[w, t, 0], origin[w, t, 1] = prev_origin[w, t, 0], prev_origin[w, t, 1]
                for k in range(n_sums):
                    sums[w, t, k] = prev_sums[w, t, k]
                t_last[w, t] = prev_t[w, t]
                drift[w, t, 0], drift[w, t, 1] = prev_drift[w, t, 0], prev_drift[w, t, 1]
            else:
                x0, y0 = position[w, t, 0], position[w, t, 1]
                origin[w, t, 0] = x0 if x0 == x0 else 0.0
                origin[w, t, 1] = y0 if y0 == y0 else 0.0
            got[t] = False
            steps[t] = 0.0
        _assign(w, track_id, pose, mount, pointing, mount_radius, ranges, fired, cx, cy, rr, p,
                best, qx, qy, got)  # fmt: skip
        _fade(w, t_s, sums, t_last, got, steps, p)
        _add(w, best, qx, qy, origin, sums)
        for t in range(cap):
            _solve(sums[w, t], origin[w, t, 0], origin[w, t, 1], p, holds_out, fits_out,
                   centre_out, radius_out, w, t)  # fmt: skip
            same = track_id[w, t] >= 0 and prev_id[w, t] == track_id[w, t]
            _stands(w, t, same, got[t], steps[t], prev_centre, prev_holds, centre_out, drift, p,
                    holds_out)  # fmt: skip
    return new_id, origin, sums, t_last, drift, holds_out, fits_out, centre_out, radius_out


@njit(cache=True)
def merge_table(track_id, position, velocity, direction, fit_id, holds, centre, radius, r0):  # fmt: skip
    """:func:`mecanav.perception.kalman.extent.with_extent`'s table columns: the held circles'
    centre, velocity 0, direction 0 and radius on their tracks and on the tracks whose filter
    centre lies inside one (the first such circle), the filter's values and ``r0`` elsewhere.

    Returns:
        (position (N, T, 2), velocity (N, T, 2), direction (N, T) int8, radius (N, T)).
    """
    n, cap = track_id.shape
    pos, vel, dirn = position.copy(), velocity.copy(), direction.copy()
    rad = np.full((n, cap), np.nan)
    for w in range(n):
        for k in range(cap):
            if track_id[w, k] < 0:
                continue
            rad[w, k] = r0
            src = k if holds[w, k] and fit_id[w, k] == track_id[w, k] else -1
            if src < 0:
                for j in range(cap):
                    if not (holds[w, j] and fit_id[w, j] == track_id[w, j]):
                        continue
                    d = math.hypot(position[w, k, 0] - centre[w, j, 0],
                                   position[w, k, 1] - centre[w, j, 1])  # fmt: skip
                    if d < radius[w, j]:
                        src = j
                        break
            if src >= 0:
                pos[w, k, 0], pos[w, k, 1] = centre[w, src, 0], centre[w, src, 1]
                vel[w, k, 0], vel[w, k, 1] = 0.0, 0.0
                dirn[w, k], rad[w, k] = 0, radius[w, src]
    return pos, vel, dirn, rad
