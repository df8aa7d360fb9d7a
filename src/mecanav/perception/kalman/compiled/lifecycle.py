"""Compiled prediction, negative information, merging and expiry of the Kalman tracker.

The one-world forms of :func:`mecanav.perception.kalman.prediction.predict_valid`,
:func:`mecanav.perception.kalman.silence.clear_cones`,
:func:`mecanav.perception.kalman.lifecycle.merge_tracks` and ``expire_tracks``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.algebra import (
    correct_scalar,
    edge_offset,
    quad2,
    truncate_moments,
)
from mecanav.perception.kalman.compiled.constants import (
    ALPHA2,
    CH,
    COAST_F,
    COAST_S,
    E2,
    MAXPOS2,
    MERGE_R2,
    MERGE_V2,
    MISS,
    R_MIN2,
    SH,
    TIMEOUT,
    R,
)


@numba.njit(cache=True, _nrt=False)
def predict_cov(P: np.ndarray, out: np.ndarray, dt: float, q: np.ndarray) -> None:
    """``predict_cov_rows`` of one covariance P (4, 4) into ``out`` (4, 4) (may be P).

    ``q`` holds (q dt³/3, q dt²/2, q dt) as the reference forms them.
    """
    b0 = P[0, 2] + P[2, 2] * dt
    b1 = P[0, 3] + P[2, 3] * dt
    b2 = P[1, 2] + P[3, 2] * dt
    b3 = P[1, 3] + P[3, 3] * dt
    a0 = P[0, 0] + (P[0, 2] + b0) * dt + q[0]
    a1 = P[0, 1] + (P[1, 2] + b1) * dt
    a2 = P[1, 1] + (P[1, 3] + b3) * dt + q[0]
    c22, c23, c32, c33 = P[2, 2] + q[2], P[2, 3], P[3, 2], P[3, 3] + q[2]
    b0 += q[1]
    b3 += q[1]
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = a0, a1, a1, a2
    out[0, 2], out[0, 3], out[1, 2], out[1, 3] = b0, b1, b2, b3
    out[2, 0], out[3, 0], out[2, 1], out[3, 1] = b0, b1, b2, b3
    out[2, 2], out[2, 3], out[3, 2], out[3, 3] = c22, c23, c32, c33


@numba.njit(cache=True, _nrt=False)
def predict_world(
    tid: np.ndarray, x: np.ndarray, P: np.ndarray, dt: float, q: np.ndarray, seen: np.ndarray,
    t_s: float, k: np.ndarray,
) -> None:  # fmt: skip
    """``predict_valid`` of one world's tracks, in place (nothing unless dt > 0): the tracks
    last seen more than ``coast_after_s`` before ``t_s`` with the coasting noise q[3:6]."""
    if not dt > 0.0:
        return
    coast = k[COAST_F] > 1.0
    for t in range(tid.shape[0]):
        if tid[t] >= 0:
            x[t, 0] = x[t, 0] + x[t, 2] * dt
            x[t, 1] = x[t, 1] + x[t, 3] * dt
            if coast and t_s - seen[t] > k[COAST_S]:
                predict_cov(P[t], P[t], dt, q[3:6])
            else:
                predict_cov(P[t], P[t], dt, q)


@numba.njit(cache=True, _nrt=False)
def _constrains(g: np.ndarray, x: np.ndarray, P: np.ndarray, k: np.ndarray) -> bool:
    """``_cone_constrains`` of one (sensor, track) pair: the silent cone of row g binds."""
    radius, ch, sh = k[R], k[CH], k[SH]
    ux, uy = g[3], g[4]
    rx, ry = x[0] - g[0], x[1] - g[1]
    along = rx * ux + ry * uy
    across = ry * ux - rx * uy
    excess = abs(across) * ch - along * sh - radius
    a, b, d = P[0, 0], P[0, 1], P[1, 1]
    lam_max = 0.5 * (a + d) + math.sqrt(0.25 * ((a - d) * (a - d)) + b * b)
    gap2 = rx * rx + ry * ry
    near = max(g[7] + radius, 0.0)
    if not (along > 0.0 and gap2 > k[R_MIN2] and gap2 < near * near):
        return False
    if not (excess < 0.0 or excess * excess < k[ALPHA2] * (lam_max + k[E2])):
        return False
    side = math.copysign(ch, across)
    nx = (-sh) * ux - side * uy
    ny = (-sh) * uy + side * ux
    s2 = nx * nx * a + 2.0 * nx * ny * b + ny * ny * d
    return excess < 0.0 or excess * excess < k[ALPHA2] * (s2 + k[E2])


@numba.njit(cache=True, _nrt=False)
def clear_cones(
    G: np.ndarray,
    fired: np.ndarray,
    touched: np.ndarray,
    cleared: np.ndarray,
    tid: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    k: np.ndarray,
    meas: np.ndarray,
) -> None:
    """``clear_cones`` of one world, in place: tracks a fired cone did not echo lie outside it.

    The pseudo-measurements of a track's binding cones are all formed from its prior and then
    taken in turn, lowest sensor first. ``meas`` (S, 4) is scratch.
    """
    n_s = G.shape[0]
    for t in range(tid.shape[0]):
        if tid[t] < 0 or cleared[t]:
            continue
        count = 0
        for s in range(n_s):
            if fired[s] and not touched[s, t] and _constrains(G[s], x[t], P[t], k):
                meas[count, 0] = s
                count += 1
        if count == 0:
            continue
        p0, p1 = x[t, 0], x[t, 1]
        for c in range(count):
            offset, nx, ny = edge_offset(G[int(meas[c, 0])], p0, p1, k)
            s2 = max(quad2(nx, ny, P[t]), 1e-12)
            innov, var = truncate_moments(s2, offset, k[R], k, k[MISS])
            meas[c, 0], meas[c, 1], meas[c, 2], meas[c, 3] = nx, ny, innov, var
        for c in range(count):
            nx, ny = meas[c, 0], meas[c, 1]
            inn = meas[c, 2] - (nx * (x[t, 0] - p0) + ny * (x[t, 1] - p1))
            correct_scalar(x[t], P[t], nx, ny, inn, meas[c, 3])


@numba.njit(cache=True, _nrt=False)
def delete(
    t: int,
    tid: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    birth: np.ndarray,
    seen: np.ndarray,
    nread: np.ndarray,
) -> None:
    """Empty slot t: id -1, NaN values, 0 readings (``clear_slots``)."""
    tid[t] = -1
    x[t, :] = np.nan
    P[t, :, :] = np.nan
    birth[t] = np.nan
    seen[t] = np.nan
    nread[t] = 0


@numba.njit(cache=True, _nrt=False)
def _weaker(a: int, b: int, tid: np.ndarray, seen: np.ndarray, nread: np.ndarray) -> bool:
    """Track a is the weaker of a close pair: seen less recently, fewer readings, younger."""
    if seen[a] != seen[b]:
        return seen[a] < seen[b]
    if nread[a] != nread[b]:
        return nread[a] < nread[b]
    return tid[a] > tid[b]


@numba.njit(cache=True, _nrt=False)
def _same_velocity(a: int, b: int, x: np.ndarray, P: np.ndarray, chi2: float) -> bool:
    """``_same_velocity`` of tracks a and b: their velocities agree within ``chi2``."""
    s00 = P[a, 2, 2] + P[b, 2, 2]
    s01 = P[a, 2, 3] + P[b, 2, 3]
    s11 = P[a, 3, 3] + P[b, 3, 3]
    dvx, dvy = x[b, 2] - x[a, 2], x[b, 3] - x[a, 3]
    num = s11 * dvx * dvx - 2.0 * s01 * dvx * dvy + s00 * dvy * dvy
    return num <= chi2 * (s00 * s11 - s01 * s01)


@numba.njit(cache=True, _nrt=False)
def merge_and_expire(
    touched_any: np.ndarray,
    t_s: float,
    tid: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    birth: np.ndarray,
    seen: np.ndarray,
    nread: np.ndarray,
    k: np.ndarray,
    drop: np.ndarray,
) -> None:
    """``merge_tracks`` then ``expire_tracks`` of one world, in place; ``drop`` (T,) scratch."""
    cap = tid.shape[0]
    for t in range(cap):
        drop[t] = tid[t] >= 0 and not (max(P[t, 0, 0], P[t, 1, 1]) <= k[MAXPOS2])
    for a in range(cap):
        if not (touched_any[a] and tid[a] >= 0):
            continue
        for b in range(cap):
            if b == a or tid[b] < 0:
                continue
            dx, dy = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1]
            if dx * dx + dy * dy < k[MERGE_R2] and _same_velocity(a, b, x, P, k[MERGE_V2]):
                if _weaker(a, b, tid, seen, nread):
                    drop[a] = True
                else:
                    drop[b] = True
    for t in range(cap):
        if drop[t]:
            delete(t, tid, x, P, birth, seen, nread)
    for t in range(cap):
        if tid[t] >= 0 and t_s - seen[t] > k[TIMEOUT]:
            delete(t, tid, x, P, birth, seen, nread)
