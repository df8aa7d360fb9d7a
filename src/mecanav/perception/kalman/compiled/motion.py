"""The moving-circle fits of :mod:`mecanav.perception.kalman.motion` as compiled kernels.

:func:`record_echo` and :func:`solve_slot` repeat :func:`mecanav.perception.kalman.motion.record`
and :func:`~mecanav.perception.kalman.motion.solve_motion` for one slot, with the same
operations in the same order (each sum over the ring buffer added in its index order, as the
reference's ``total`` adds), so the two agree but for the last bits of ``exp`` and the
trigonometry; :func:`mecanav.perception.kalman.compiled.extent.extent_update` calls them world
by world, so world i's fit never depends on N. For speed (same bits): the scratch arrays are
made once per update (:func:`motion_scratch`), the normal matrix's sums are scalar locals,
only the cone branch an echo takes is computed, and the last pass gives the statistics too.

The size fit's kernel solves its slots through :func:`queue_slot` and :func:`solve_queued`
instead: up to :data:`QUEUE` slots side by side, with the numbers :func:`solve_slot` gives
each of them. Most of a solve is the normal equations' sums (four passes over a slot's 32
records, each sum added record after record: they cannot be reordered within a slot without
changing their bits), but the slots are independent. With the slots' records laid out slot
last, the loops over the queued slots (innermost) are compiled to vector instructions: each
lane computes exactly ``_normal``'s operations for its slot, in its order — both branches of
an echo's residual computed and the echo's one selected; a record of weight 0 adds -0.0 to
every sum (``x + -0.0`` is x, bit for bit, for every x), where ``_normal`` skips it — and the
sums are made in three loops of nine (more arrays per loop and the compiler no longer
vectorizes it). The prior, the Cholesky factor, the step and the statistics run slot by slot
through ``solve_slot``'s own functions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mecanav.perception.kalman.motion import (
    ECHO_STD_M,
    MAX_STEP,
    N_ITER,
    N_PAR,
    PRIOR_STD,
    RADIUS_LIMITS_M,
    RIDGE,
)

(
    M_COS_H, M_SIN_H, M_MEMORY, M_MIN_POINTS, M_SPAN, M_RESIDUAL, M_ALIGN, M_STD, M_SPEED_STD,
    M_MIN_R, M_SPEED, M_SIGMA, M_DIR_SIGMA, M_MIN_SPEED, M_ITER, M_RIDGE, M_ECHO_VAR,
    M_STEP_C, M_STEP_V, M_STEP_R, M_R_LOW, M_R_HIGH, M_INFO,
) = range(23)  # fmt: skip
"""Indices of the options and of the reference's constants in the moving fit's parameter
vector (:func:`motion_params`; the constants pass through it, so that the kernels' disk cache
never keeps old ones); M_INFO is the first of N_PAR: the prior's information per unknown."""
N_MOTION = M_INFO + N_PAR


def motion_params(cfg: object, min_speed_m_s: float) -> np.ndarray:
    """The moving fit's parameter vector of a tracker's options and its static-speed limit."""
    p = np.zeros(N_MOTION)
    half = 0.5 * cfg.fov_rad
    p[M_COS_H], p[M_SIN_H], p[M_MEMORY] = math.cos(half), math.sin(half), cfg.extent_memory_s
    p[M_MIN_POINTS], p[M_SPAN] = cfg.extent_min_points, cfg.extent_moving_span_s
    p[M_RESIDUAL], p[M_ALIGN], p[M_STD] = (
        cfg.extent_residual_m, cfg.extent_max_alignment, cfg.extent_moving_std_m
    )  # fmt: skip
    p[M_SPEED_STD], p[M_MIN_R] = cfg.extent_speed_std_m_s, cfg.extent_moving_min_m
    p[M_SPEED], p[M_SIGMA] = cfg.extent_moving_speed_m_s, cfg.extent_moving_sigma
    p[M_DIR_SIGMA], p[M_MIN_SPEED] = cfg.direction_sigma, min_speed_m_s
    p[M_ITER], p[M_RIDGE], p[M_ECHO_VAR] = N_ITER, RIDGE, ECHO_STD_M**2
    p[M_STEP_C], p[M_STEP_V], p[M_STEP_R] = MAX_STEP
    p[M_R_LOW], p[M_R_HIGH] = RADIUS_LIMITS_M
    # the prior's information in units of echoes, computed as the reference computes it
    p[M_INFO : M_INFO + N_PAR] = [(ECHO_STD_M / s) ** 2 for s in PRIOR_STD]
    return p


@njit(cache=True, _nrt=False)
def record_echo(rec, count, w, t, t_s, sx, sy, axis, r):
    """One echo (time t_s, sensor at (sx, sy) with axis heading ``axis``, range r) written to
    slot (w, t)'s ring buffer at its count modulo the buffer's length."""
    k = count[w, t] % rec.shape[2]
    rec[w, t, k, 0], rec[w, t, k, 1], rec[w, t, k, 2] = t_s, sx, sy
    rec[w, t, k, 3], rec[w, t, k, 4], rec[w, t, k, 5] = math.cos(axis), math.sin(axis), r
    count[w, t] += 1


@njit(cache=True)
def motion_scratch(points):
    """The scratch arrays of :func:`solve_slot`, made once per update and reused by every slot:
    (a, low, cov) (5, 5) the normal matrix, its factor and the inverse, (b, y, x, pri) (5,)
    the gradient, two solve vectors and the prior's means, wts (points,) the echoes' weights."""
    mats = np.zeros((3, N_PAR, N_PAR))
    vecs = np.zeros((4, N_PAR))
    return mats[0], mats[1], mats[2], vecs[0], vecs[1], vecs[2], vecs[3], np.zeros(points)


@njit(cache=True, inline="always")
def _residual(recs, k, c0, c1, v0, v1, rad, t_ref, cos_h, sin_h):
    """(tau, e, jx, jy) of echo record k of recs (K, N_REC) under the circle (c0, c1, v0, v1,
    rad) (the reference's ``residuals``; only the branch the echo takes is computed)."""
    tau = recs[k, 0] - t_ref
    px, py = c0 + v0 * tau, c1 + v1 * tau
    sx, sy, ax, ay, r = recs[k, 1], recs[k, 2], recs[k, 3], recs[k, 4], recs[k, 5]
    dx, dy = px - sx, py - sy
    dist = math.sqrt(dx * dx + dy * dy)
    if dx * ax + dy * ay >= dist * cos_h:
        inv_d = 1.0 / max(dist, 1e-9)
        return tau, dist - r - rad, dx * inv_d, dy * inv_d
    side = 1.0 if ax * dy - ay * dx >= 0.0 else -1.0
    ex, ey = ax * cos_h - side * ay * sin_h, ay * cos_h + side * ax * sin_h
    gx, gy = sx + r * ex - px, sy + r * ey - py
    gd = math.sqrt(gx * gx + gy * gy)
    inv_g = 1.0 / max(gd, 1e-9)
    return tau, gd - rad, -gx * inv_g, -gy * inv_g


@njit(cache=True)
def _normal(recs, wts, par, t_ref, cos_h, sin_h, a, b):
    """The echoes' part of the normal matrix a (5, 5) and gradient b (5,) of the slot's
    records recs (K, N_REC) with weights wts (K,) (the reference's ``normal`` without the
    prior; each entry a scalar sum added in record order), and (sw, rss, Σ w tau, Σ w tau²,
    Σ w ux, Σ w uy) at par."""
    c0, c1, v0, v1, rad = par[0], par[1], par[2], par[3], par[4]
    b0 = b1 = b2 = b3 = b4 = 0.0
    a00 = a10 = a11 = a20 = a21 = a22 = a30 = a31 = a32 = a33 = 0.0
    a40 = a41 = a42 = a43 = a44 = 0.0
    sw = rss = st = stt = sux = suy = 0.0
    for k in range(recs.shape[0]):
        w = wts[k]
        if w == 0.0:
            continue  # (the reference adds its zero terms: the sums are the same)
        tau, e, j0, j1 = _residual(recs, k, c0, c1, v0, v1, rad, t_ref, cos_h, sin_h)
        j2, j3, j4 = tau * j0, tau * j1, -1.0
        w0 = w * j0
        b0 += w0 * e
        a00 += w0 * j0
        w1 = w * j1
        b1 += w1 * e
        a10, a11 = a10 + w1 * j0, a11 + w1 * j1
        w2 = w * j2
        b2 += w2 * e
        a20, a21, a22 = a20 + w2 * j0, a21 + w2 * j1, a22 + w2 * j2
        w3 = w * j3
        b3 += w3 * e
        a30, a31, a32, a33 = a30 + w3 * j0, a31 + w3 * j1, a32 + w3 * j2, a33 + w3 * j3
        w4 = w * j4
        b4 += w4 * e
        a40, a41, a42 = a40 + w4 * j0, a41 + w4 * j1, a42 + w4 * j2
        a43, a44 = a43 + w4 * j3, a44 + w4 * j4
        sw += w
        rss += w * e * e
        st += w * tau
        stt += w * tau * tau
        sux += w * -j0
        suy += w * -j1
    b[0], b[1], b[2], b[3], b[4] = b0, b1, b2, b3, b4
    a[0, 0], a[1, 0], a[1, 1], a[2, 0], a[2, 1], a[2, 2] = a00, a10, a11, a20, a21, a22
    a[3, 0], a[3, 1], a[3, 2], a[3, 3] = a30, a31, a32, a33
    a[4, 0], a[4, 1], a[4, 2], a[4, 3], a[4, 4] = a40, a41, a42, a43, a44
    return sw, rss, st, stt, sux, suy


@njit(cache=True)
def _prior(a, b, par, prior, p):
    """The prior about ``prior`` added to a and b (5, 5), (5,), a's upper half filled."""
    for i in range(N_PAR):
        b[i] = b[i] + p[M_INFO + i] * (par[i] - prior[i])
        a[i, i] += p[M_INFO + i]
        for j in range(i):
            a[j, i] = a[i, j]


@njit(cache=True)
def _cholesky(a, low, ridge):
    """low (5, 5) the lower Cholesky factor of a with ``ridge`` on its diagonal."""
    for j in range(N_PAR):
        s = a[j, j] + ridge
        for k in range(j):
            s = s - low[j, k] * low[j, k]
        d = math.sqrt(max(s, 1e-300))
        low[j, j] = d
        for i in range(j + 1, N_PAR):
            s = a[i, j]
            for k in range(j):
                s = s - low[i, k] * low[j, k]
            low[i, j] = s / d


@njit(cache=True)
def _chol_solve(low, b, y, x):
    """x with (L Lᵀ) x = b; y is scratch."""
    for i in range(N_PAR):
        s = b[i]
        for k in range(i):
            s = s - low[i, k] * y[k]
        y[i] = s / low[i, i]
    for i in range(N_PAR - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, N_PAR):
            s = s - low[k, i] * x[k]
        x[i] = s / low[i, i]


@njit(cache=True)
def _step(par, low, b, y, x, p):
    """One Gauss–Newton step of par in place (the reference's ``step``)."""
    _chol_solve(low, b, y, x)
    for i in range(N_PAR):
        x[i] = -x[i]
    dc, dv, dr = math.hypot(x[0], x[1]), math.hypot(x[2], x[3]), abs(x[4])
    scale = min(1.0, p[M_STEP_C] / max(dc, 1e-300))
    scale = min(scale, p[M_STEP_V] / max(dv, 1e-300))
    scale = min(scale, p[M_STEP_R] / max(dr, 1e-300))
    for i in range(N_PAR):
        par[i] = par[i] + scale * x[i]
    par[4] = min(max(par[4], p[M_R_LOW]), p[M_R_HIGH])


@njit(cache=True)
def _weights(recs, t_ref, memory, wts):
    """wts (K,) each record's fading weight at t_ref, 0 for an empty one."""
    for k in range(recs.shape[0]):
        age = t_ref - recs[k, 0]
        wts[k] = math.exp(-age / memory) if age == age else 0.0


@njit(cache=True)
def solve_slot(recs, t_ref, start, prior, pdx, pdy, p, par, out, scratch):
    """The moving circle of one slot's records recs (K, N_REC) given at t_ref: par (5,) the
    solved (cx, cy, vx, vy, R) from ``start``, with ``prior`` (5,) the prior's means; out (4,)
    fits, holds, moving (0/1) and the crossing direction for the unit path direction
    (pdx, pdy); scratch the arrays of :func:`motion_scratch`."""
    a, low, cov, b, y, x, pri, wts = scratch
    _weights(recs, t_ref, p[M_MEMORY], wts)
    cos_h, sin_h = p[M_COS_H], p[M_SIN_H]
    for i in range(N_PAR):
        par[i] = start[i] if start[i] == start[i] else 0.0
        pri[i] = prior[i] if prior[i] == prior[i] else 0.0
    for _ in range(int(p[M_ITER])):
        _normal(recs, wts, par, t_ref, cos_h, sin_h, a, b)
        _prior(a, b, par, pri, p)
        _cholesky(a, low, p[M_RIDGE])
        _step(par, low, b, y, x, p)
    # the last pass's sums are those of the reference's ``normal`` and its statistics at par
    sw, rss, st, stt, sux, suy = _normal(recs, wts, par, t_ref, cos_h, sin_h, a, b)
    _prior(a, b, par, pri, p)
    _cholesky(a, low, p[M_RIDGE])
    for i in range(N_PAR):
        for k in range(N_PAR):
            b[k] = 1.0 if k == i else 0.0
        _chol_solve(low, b, y, x)
        for k in range(N_PAR):
            cov[k, i] = x[k]
    _decide(sw, rss, st, stt, sux, suy, cov, par, pdx, pdy, p, out)


@njit(cache=True)
def _decide(sw, rss, st, stt, sux, suy, cov, par, pdx, pdy, p, out):
    """out (4,) fits, holds, moving and the crossing direction of the solved circle par with
    the echoes' statistics and the inverse normal matrix cov (see :func:`solve_slot`)."""
    w_safe = max(sw, 1e-300)
    var = max(rss / max(sw - N_PAR, 1e-9), p[M_ECHO_VAR])
    mean_t = st / w_safe
    span = math.sqrt(max(stt / w_safe - mean_t * mean_t, 0.0))
    rms = math.sqrt(rss / w_safe)
    spread = math.hypot(sux, suy) / w_safe
    centre_std = math.sqrt(var * max(cov[0, 0] + cov[1, 1], 0.0))
    speed_std = math.sqrt(var * max(cov[2, 2] + cov[3, 3], 0.0))
    radius_std = math.sqrt(var * max(cov[4, 4], 0.0))
    fits = sw >= p[M_MIN_POINTS] and span >= p[M_SPAN]
    fits = fits and rms < p[M_RESIDUAL] and spread < p[M_ALIGN]
    holds = fits and centre_std < p[M_STD] and radius_std < p[M_STD]
    holds = holds and speed_std < p[M_SPEED_STD] and par[4] >= p[M_MIN_R]
    speed = math.hypot(par[2], par[3])
    moving = holds and speed > p[M_SPEED] and speed > p[M_SIGMA] * speed_std
    nx, ny = -pdy, pdx
    cross = nx * par[2] + ny * par[3]
    cross_var = var * (nx * nx * cov[2, 2] + 2.0 * nx * ny * cov[2, 3]
                       + ny * ny * cov[3, 3])  # fmt: skip
    decided = speed >= p[M_MIN_SPEED] and cross * cross > p[M_DIR_SIGMA] ** 2 * max(cross_var, 0.0)
    out[0], out[1], out[2] = 1.0 if fits else 0.0, 1.0 if holds else 0.0, 1.0 if moving else 0.0
    out[3] = (1.0 if cross > 0.0 else (-1.0 if cross < 0.0 else 0.0)) if decided else 0.0


QUEUE = 64
"""Slots solved side by side at most (a few worlds' queue has fewer lanes). At N = 1,024, 64
took 4.1 ms a call of the size fit, 32 4.7, 16 6.3, 128 4.5 (before the steps were too)."""

N_ACC = 26
"""The sums of a pass: b0..b4, the normal matrix's lower half (15), then sw, rss, Σ w tau,
Σ w tau², Σ w ux, Σ w uy."""

(Q_START, Q_PRIOR, Q_PDX, Q_PDY, Q_TREF, N_QF) = (0, 5, 10, 11, 12, 13)
"""Columns of a queued slot's numbers: its start (5), prior means (5), the world's path
direction and the time the records are solved at."""


@njit(cache=True)
def queue_scratch(points, n_rec, lanes):
    """The arrays of a queue of ``lanes`` slots (at most :data:`QUEUE`; L below): (slots (L, 2)
    int64 (world, slot), numbers (L, N_QF), records (points, n_rec, L), weights (points, L),
    parameters and prior means (2, N_PAR, L), sums (N_ACC, L), the number queued (1,) int64,
    the records' residuals (4, points, L), the Cholesky factors (N_PAR, N_PAR, L), the solves'
    b, y, x (3, N_PAR, L), a lane scratch (L,), the inverses (N_PAR, N_PAR, L), the weights
    already computed (2, MEMO): ages (NaN: none yet), weights)."""
    return (
        np.zeros((lanes, 2), dtype=np.int64), np.zeros((lanes, N_QF)),
        np.zeros((points, n_rec, lanes)), np.zeros((points, lanes)),
        np.zeros((2, N_PAR, lanes)), np.zeros((N_ACC, lanes)), np.zeros(1, dtype=np.int64),
        np.zeros((4, points, lanes)), np.zeros((N_PAR, N_PAR, lanes)),
        np.zeros((3, N_PAR, lanes)), np.zeros(lanes), np.zeros((N_PAR, N_PAR, lanes)),
        np.full((2, MEMO), np.nan),
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _normal_lanes(rec, wts, pp, t_ref, n, cos_h, sin_h, tr, acc):
    """``_normal``'s sums of lanes 0..n-1 into acc (N_ACC, QUEUE): lane j's records
    rec[:, :, j] with weights wts[:, j] at parameters pp[0, :, j], time t_ref[j]; tr
    (4, K, QUEUE) scratch: each record's (tau, e, jx, jy). Each sum is added record after
    record, as ``_normal`` adds it; the sums are made in four loops of a few each, so that
    every loop is vectorized over the lanes."""
    _residuals(rec, pp, t_ref, n, cos_h, sin_h, tr)
    for j in range(n):
        for i in range(N_ACC):
            acc[i, j] = 0.0
    _sums_0(tr, wts, n, acc)
    _sums_1(tr, wts, n, acc)
    _sums_2(tr, wts, n, acc)


@njit(cache=True, _nrt=False)
def _residuals(rec, pp, t_ref, n, cos_h, sin_h, tr):
    """(tau, e, jx, jy) of every record of lanes 0..n-1 into tr (``_residual``'s, both of
    its branches computed and the echo's taken)."""
    for k in range(rec.shape[0]):
        for j in range(n):
            c0, c1, v0, v1, rad = pp[0, 0, j], pp[0, 1, j], pp[0, 2, j], pp[0, 3, j], pp[0, 4, j]
            tau = rec[k, 0, j] - t_ref[j]
            px, py = c0 + v0 * tau, c1 + v1 * tau
            sx, sy, ax, ay, r = rec[k, 1, j], rec[k, 2, j], rec[k, 3, j], rec[k, 4, j], rec[k, 5, j]
            dx, dy = px - sx, py - sy
            dist = math.sqrt(dx * dx + dy * dy)
            cone = dx * ax + dy * ay >= dist * cos_h
            inv_d = 1.0 / max(dist, 1e-9)
            side = 1.0 if ax * dy - ay * dx >= 0.0 else -1.0
            ex, ey = ax * cos_h - side * ay * sin_h, ay * cos_h + side * ax * sin_h
            gx, gy = sx + r * ex - px, sy + r * ey - py
            gd = math.sqrt(gx * gx + gy * gy)
            inv_g = 1.0 / max(gd, 1e-9)
            tr[0, k, j] = tau
            tr[1, k, j] = dist - r - rad if cone else gd - rad
            tr[2, k, j] = dx * inv_d if cone else -gx * inv_g
            tr[3, k, j] = dy * inv_d if cone else -gy * inv_g


@njit(cache=True, _nrt=False)
def _sums_0(tr, wts, n, acc):
    """Sums 0, 3, 6, 9, 12, 15, 18, 21, 24 of :func:`_normal_lanes`."""
    for k in range(tr.shape[1]):
        for j in range(n):
            w, tau, e, j0, j1 = wts[k, j], tr[0, k, j], tr[1, k, j], tr[2, k, j], tr[3, k, j]
            on = w != 0.0
            j2, j3, j4 = tau * j0, tau * j1, -1.0
            w0, w1, w2, w3, w4 = w * j0, w * j1, w * j2, w * j3, w * j4
            acc[0, j] = acc[0, j] + (w0 * e if on else -0.0)
            acc[3, j] = acc[3, j] + (w3 * e if on else -0.0)
            acc[6, j] = acc[6, j] + (w1 * j0 if on else -0.0)
            acc[9, j] = acc[9, j] + (w2 * j1 if on else -0.0)
            acc[12, j] = acc[12, j] + (w3 * j1 if on else -0.0)
            acc[15, j] = acc[15, j] + (w4 * j0 if on else -0.0)
            acc[18, j] = acc[18, j] + (w4 * j3 if on else -0.0)
            acc[21, j] = acc[21, j] + (w * e * e if on else -0.0)
            acc[24, j] = acc[24, j] + (w * -j0 if on else -0.0)


@njit(cache=True, _nrt=False)
def _sums_1(tr, wts, n, acc):
    """Sums 1, 4, 7, 10, 13, 16, 19, 22, 25 of :func:`_normal_lanes`."""
    for k in range(tr.shape[1]):
        for j in range(n):
            w, tau, e, j0, j1 = wts[k, j], tr[0, k, j], tr[1, k, j], tr[2, k, j], tr[3, k, j]
            on = w != 0.0
            j2, j3, j4 = tau * j0, tau * j1, -1.0
            w1, w2, w3, w4 = w * j1, w * j2, w * j3, w * j4
            acc[1, j] = acc[1, j] + (w1 * e if on else -0.0)
            acc[4, j] = acc[4, j] + (w4 * e if on else -0.0)
            acc[7, j] = acc[7, j] + (w1 * j1 if on else -0.0)
            acc[10, j] = acc[10, j] + (w2 * j2 if on else -0.0)
            acc[13, j] = acc[13, j] + (w3 * j2 if on else -0.0)
            acc[16, j] = acc[16, j] + (w4 * j1 if on else -0.0)
            acc[19, j] = acc[19, j] + (w4 * j4 if on else -0.0)
            acc[22, j] = acc[22, j] + (w * tau if on else -0.0)
            acc[25, j] = acc[25, j] + (w * -j1 if on else -0.0)


@njit(cache=True, _nrt=False)
def _sums_2(tr, wts, n, acc):
    """Sums 2, 5, 8, 11, 14, 17, 20, 23 of :func:`_normal_lanes`."""
    for k in range(tr.shape[1]):
        for j in range(n):
            w, tau, e, j0, j1 = wts[k, j], tr[0, k, j], tr[1, k, j], tr[2, k, j], tr[3, k, j]
            on = w != 0.0
            j2, j3, j4 = tau * j0, tau * j1, -1.0
            w0, w2, w3, w4 = w * j0, w * j2, w * j3, w * j4
            acc[2, j] = acc[2, j] + (w2 * e if on else -0.0)
            acc[5, j] = acc[5, j] + (w0 * j0 if on else -0.0)
            acc[8, j] = acc[8, j] + (w2 * j0 if on else -0.0)
            acc[11, j] = acc[11, j] + (w3 * j0 if on else -0.0)
            acc[14, j] = acc[14, j] + (w3 * j3 if on else -0.0)
            acc[17, j] = acc[17, j] + (w4 * j2 if on else -0.0)
            acc[20, j] = acc[20, j] + (w if on else -0.0)
            acc[23, j] = acc[23, j] + (w * tau * tau if on else -0.0)


@njit(cache=True, _nrt=False)
def queue_slot(q, w, t, t_ref, start, prior, pdx, pdy):
    """Slot (w, t)'s solve at t_ref queued, with its start and prior means (``solve_slot``'s
    ``start`` and ``prior``) and the path direction; returns the number queued."""
    slots, nums, pp = q[0], q[1], q[4]
    j = q[6][0]
    slots[j, 0], slots[j, 1] = w, t
    for i in range(N_PAR):
        nums[j, Q_START + i], nums[j, Q_PRIOR + i] = start[i], prior[i]
        pp[0, i, j] = start[i] if start[i] == start[i] else 0.0
        pp[1, i, j] = prior[i] if prior[i] == prior[i] else 0.0
    nums[j, Q_PDX], nums[j, Q_PDY], nums[j, Q_TREF] = pdx, pdy, t_ref
    q[6][0] = j + 1
    return j + 1


@njit(cache=True, _nrt=False)
def _factor_lanes(acc, pp, p, la, lb, s, n):
    """``_prior`` and ``_cholesky`` of lanes 0..n-1, each operation in its order, lane by
    lane: lb[0] (N_PAR, QUEUE) the gradient with the prior, la the lower factor of the sums'
    normal matrix (entry (r, c) at acc[N_PAR + r (r + 1) / 2 + c]) with the prior and the
    ridge on its diagonal; s (QUEUE,) scratch."""
    for i in range(N_PAR):
        info = p[M_INFO + i]
        for j in range(n):
            lb[0, i, j] = acc[i, j] + info * (pp[0, i, j] - pp[1, i, j])
    ridge = p[M_RIDGE]
    for c in range(N_PAR):
        d, info = N_PAR + c * (c + 1) // 2 + c, p[M_INFO + c]
        for j in range(n):
            s[j] = (acc[d, j] + info) + ridge
        for k in range(c):
            for j in range(n):
                s[j] = s[j] - la[c, k, j] * la[c, k, j]
        for j in range(n):
            la[c, c, j] = math.sqrt(max(s[j], 1e-300))
        for r in range(c + 1, N_PAR):
            m = N_PAR + r * (r + 1) // 2 + c
            for j in range(n):
                s[j] = acc[m, j]
            for k in range(c):
                for j in range(n):
                    s[j] = s[j] - la[r, k, j] * la[c, k, j]
            for j in range(n):
                la[r, c, j] = s[j] / la[c, c, j]


@njit(cache=True, _nrt=False)
def _step_lanes(pp, p, la, lb, s, n):
    """``_step`` of lanes 0..n-1 (their parameters pp[0] in place), lane by lane in its
    order."""
    _solve_lanes(la, lb, s, n)
    for j in range(n):
        x0, x1, x2, x3, x4 = -lb[2, 0, j], -lb[2, 1, j], -lb[2, 2, j], -lb[2, 3, j], -lb[2, 4, j]
        dc, dv, dr = math.hypot(x0, x1), math.hypot(x2, x3), abs(x4)
        scale = min(1.0, p[M_STEP_C] / max(dc, 1e-300))
        scale = min(scale, p[M_STEP_V] / max(dv, 1e-300))
        scale = min(scale, p[M_STEP_R] / max(dr, 1e-300))
        pp[0, 0, j] = pp[0, 0, j] + scale * x0
        pp[0, 1, j] = pp[0, 1, j] + scale * x1
        pp[0, 2, j] = pp[0, 2, j] + scale * x2
        pp[0, 3, j] = pp[0, 3, j] + scale * x3
        pp[0, 4, j] = min(max(pp[0, 4, j] + scale * x4, p[M_R_LOW]), p[M_R_HIGH])


@njit(cache=True, _nrt=False)
def _solve_lanes(la, lb, s, n):
    """``_chol_solve`` of lanes 0..n-1, lane by lane in its order: the factors la, the
    right-hand sides lb[0], the solutions into lb[2] (lb[1] y); s (QUEUE,) scratch."""
    for i in range(N_PAR):
        for j in range(n):
            s[j] = lb[0, i, j]
        for k in range(i):
            for j in range(n):
                s[j] = s[j] - la[i, k, j] * lb[1, k, j]
        for j in range(n):
            lb[1, i, j] = s[j] / la[i, i, j]
    for i in range(N_PAR - 1, -1, -1):
        for j in range(n):
            s[j] = lb[1, i, j]
        for k in range(i + 1, N_PAR):
            for j in range(n):
                s[j] = s[j] - la[k, i, j] * lb[2, k, j]
        for j in range(n):
            lb[2, i, j] = s[j] / la[i, i, j]


MEMO = 256  # weights _weight keeps, by a hash of their age


@njit(cache=True, _nrt=False)
def _weight(age, memory, memo):
    """``_weights``' ``exp(-age / memory)`` of a record's age [s] (0 for NaN), found in memo
    (2, MEMO) by a hash of the age (ages recur across a world's slots and across worlds) or
    computed and kept there: a kept weight is an equal age's (0 and -0 both weigh 1)."""
    if age != age:
        return 0.0
    if not abs(age) < 1e6:  # (far outside the hash's range: computed)
        return math.exp(-age / memory)
    h = int(age * 4096.0) & (MEMO - 1)
    if memo[0, h] == age:
        return memo[1, h]
    wt = math.exp(-age / memory)
    memo[0, h], memo[1, h] = age, wt
    return wt


@njit(cache=True, _nrt=False)
def _gather(rec, slots, t_ref, n, memory, recs, wts, memo):
    """The records of the n queued slots into recs (K, N_REC, QUEUE), slot last, and their
    weights at t_ref into wts (K, QUEUE) (:func:`_weight`, memo its weights kept), slot by
    slot: each slot's records are one contiguous block of the ring buffers."""
    for j in range(n):
        src = rec[slots[j, 0], slots[j, 1]]
        for k in range(recs.shape[0]):
            wts[k, j] = _weight(t_ref[j] - src[k, 0], memory, memo)
            for c in range(recs.shape[1]):
                recs[k, c, j] = src[k, c]


@njit(cache=True, _nrt=False)
def solve_queued(q, rec, p, scratch, par, res, t_ref, out):
    """The queued slots of the ring buffers rec (N, T, K, N_REC) solved (``solve_slot``'s
    passes, see the module docstring), each one's circle written by :func:`write_lane` into
    ``out``; the queue is then empty. ``scratch`` is :func:`motion_scratch`'s (its ``cov``
    used), par (5,), res (4,) and t_ref (the queue's lanes,) scratch too."""
    slots, nums, recs, wts, pp, acc = q[0], q[1], q[2], q[3], q[4], q[5]
    n = q[6][0]
    cov = scratch[2]
    cos_h, sin_h = p[M_COS_H], p[M_SIN_H]
    for j in range(n):
        t_ref[j] = nums[j, Q_TREF]
    _gather(rec, slots, t_ref, n, p[M_MEMORY], recs, wts, q[12])
    for _ in range(int(p[M_ITER])):
        _normal_lanes(recs, wts, pp, t_ref, n, cos_h, sin_h, q[7], acc)
        _factor_lanes(acc, pp, p, q[8], q[9], q[10], n)
        _step_lanes(pp, p, q[8], q[9], q[10], n)
    _normal_lanes(recs, wts, pp, t_ref, n, cos_h, sin_h, q[7], acc)
    la, lb, lanes = q[8], q[9], q[10]
    _factor_lanes(acc, pp, p, la, lb, lanes, n)
    cl = q[11]
    for i in range(N_PAR):  # the inverse, column by column (as solve_slot makes it)
        for k in range(N_PAR):
            for j in range(n):
                lb[0, k, j] = 1.0 if k == i else 0.0
        _solve_lanes(la, lb, lanes, n)
        for k in range(N_PAR):
            for j in range(n):
                cl[k, i, j] = lb[2, k, j]
    for j in range(n):
        for i in range(N_PAR):
            par[i] = pp[0, i, j]
            for k in range(N_PAR):
                cov[k, i] = cl[k, i, j]
        m = 5 + 15
        _decide(acc[m, j], acc[m + 1, j], acc[m + 2, j], acc[m + 3, j], acc[m + 4, j],
                acc[m + 5, j], cov, par, nums[j, Q_PDX], nums[j, Q_PDY], p, res)  # fmt: skip
        write_lane(slots[j, 0], slots[j, 1], t_ref[j], par, res, out)
    q[6][0] = 0


@njit(cache=True, _nrt=False)
def solve_one(q, rec, p, scratch, par, res, out):
    """The one slot queued solved by :func:`solve_slot` itself and written by
    :func:`write_lane` (a queue of one lane: a batch of a few worlds, where queueing would
    not pay); the queue is then empty."""
    slots, nums = q[0], q[1]
    w, t = slots[0, 0], slots[0, 1]
    start, prior = nums[0, Q_START : Q_START + N_PAR], nums[0, Q_PRIOR : Q_PRIOR + N_PAR]
    solve_slot(rec[w, t], nums[0, Q_TREF], start, prior, nums[0, Q_PDX], nums[0, Q_PDY], p, par,
               res, scratch)  # fmt: skip
    write_lane(w, t, nums[0, Q_TREF], par, res, out)
    q[6][0] = 0


@njit(cache=True, _nrt=False)
def write_lane(w, t, t_ref, par, res, out):
    """A solved slot's circle written to the moving fits ``out`` (fits, holds, moving, t_ref,
    centre, velocity, radius, direction) and, where it moves, its standing hold withdrawn
    (out[8], the standing fits' holds), as ``_motion`` and ``_fit_span`` write them."""
    o_fits, o_holds, o_moving, o_tref, o_centre, o_vel, o_rad, o_dir, holds_out = out
    o_fits[w, t], o_holds[w, t], o_moving[w, t] = res[0] > 0.0, res[1] > 0.0, res[2] > 0.0
    o_tref[w, t], o_dir[w, t] = t_ref, np.int8(res[3])
    o_centre[w, t, 0], o_centre[w, t, 1], o_rad[w, t] = par[0], par[1], par[4]
    o_vel[w, t, 0], o_vel[w, t, 1] = par[2], par[3]
    if o_moving[w, t]:
        holds_out[w, t] = False
