"""Compiled track table of the Kalman tracker: directions, and the lazy prediction.

The kernels of :func:`mecanav.perception.kalman.tracker.state_tracks`: the crossing direction
of every valid track (``track_direction``) and, when the state's prediction is lazy, the
positions and covariances predicted to the state's time; and the table's columns with the
held circles of the size fits merged in (:func:`merge_table`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.constants import DIR_SIGMA, DIR_SIGMA2, MIN_SPEED2
from mecanav.perception.kalman.compiled.extent import E_MAX_R, E_MIN_R, E_REPORT
from mecanav.perception.kalman.compiled.lifecycle import predict_cov


@numba.njit(cache=True)
def _direction(v: np.ndarray, C: np.ndarray, path: np.ndarray, k: np.ndarray) -> np.int8:
    """``track_direction`` of one track: velocity v (2,), predicted covariance C (4, 4)."""
    nx, ny = -path[1], path[0]
    vx, vy = v[0], v[1]
    cross = nx * vx + ny * vy
    decided = vx * vx + vy * vy >= k[MIN_SPEED2]
    if k[DIR_SIGMA] > 0.0:
        var = nx * nx * C[2, 2] + 2.0 * nx * ny * C[2, 3] + ny * ny * C[3, 3]
        decided = decided and cross * cross > k[DIR_SIGMA2] * max(var, 0.0)
    if not decided or cross == 0.0:
        return np.int8(0)
    return np.int8(1) if cross > 0.0 else np.int8(-1)


@numba.njit(cache=True)
def directions(
    tid: np.ndarray, x: np.ndarray, P: np.ndarray, path: np.ndarray, k: np.ndarray
) -> np.ndarray:
    """(N, T) int8 crossing directions of a state whose prediction is current."""
    n, cap = tid.shape
    out = np.zeros((n, cap), dtype=np.int8)
    for i in range(n):
        for t in range(cap):
            if tid[i, t] >= 0:
                out[i, t] = _direction(x[i, t, 2:], P[i, t], path[i], k)
    return out


@numba.njit(cache=True)
def predicted_table(
    tid: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    path: np.ndarray,
    dt: float,
    q: np.ndarray,
    k: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (N, T, 2), covariances (N, T, 4, 4), directions (N, T)) predicted by dt.

    Every slot's position is extrapolated (NaN staying NaN); the valid tracks' covariances
    are predicted, the empty slots' copied (NaN).
    """
    n, cap = tid.shape
    pos = np.empty((n, cap, 2))
    cov = P.copy()
    out = np.zeros((n, cap), dtype=np.int8)
    for i in range(n):
        for t in range(cap):
            pos[i, t, 0] = x[i, t, 0] + dt * x[i, t, 2]
            pos[i, t, 1] = x[i, t, 1] + dt * x[i, t, 3]
            if tid[i, t] >= 0:
                predict_cov(P[i, t], cov[i, t], dt, q)
                out[i, t] = _direction(x[i, t, 2:], cov[i, t], path[i], k)
    return pos, cov, out


@numba.njit(cache=True)
def any_stale(tid: np.ndarray, seen: np.ndarray, t_s: float, timeout_s: float) -> bool:
    """Whether a valid track of (N, T) ids and last-seen times expires at ``t_s``."""
    n, cap = tid.shape
    for i in range(n):
        for t in range(cap):
            if tid[i, t] >= 0 and t_s - seen[i, t] > timeout_s:
                return True
    return False


@numba.njit(cache=True)
def _circles(w, track_id, fit_id, holds, centre, radius, m_in, t_s, p, c_hold, c_xy, c_v, c_r,
             c_dir):  # fmt: skip
    """World w's shown circles: the held standing circle of each slot (velocity 0), else its
    held moving circle carried to t_s (clamped radius, its direction), as ``with_extent``."""
    m_holds, m_tref, m_centre, m_vel, m_rad, m_dir = m_in
    for j in range(track_id.shape[1]):
        mine = fit_id[w, j] == track_id[w, j]
        stand = holds[w, j] and mine
        moves = m_holds.shape[0] > 0 and m_holds[w, j] and mine and not stand
        moves = moves and t_s[w] - m_tref[w, j] <= p[E_REPORT]
        c_hold[j] = stand or moves
        if stand:
            c_xy[j, 0], c_xy[j, 1], c_v[j, 0], c_v[j, 1] = (
                centre[w, j, 0],
                centre[w, j, 1],
                0.0,
                0.0,
            )
            c_r[j], c_dir[j] = radius[w, j], 0
        elif moves:
            dt = t_s[w] - m_tref[w, j]
            c_xy[j, 0] = m_centre[w, j, 0] + m_vel[w, j, 0] * dt
            c_xy[j, 1] = m_centre[w, j, 1] + m_vel[w, j, 1] * dt
            c_v[j, 0], c_v[j, 1] = m_vel[w, j, 0], m_vel[w, j, 1]
            c_r[j], c_dir[j] = min(max(m_rad[w, j], p[E_MIN_R]), p[E_MAX_R]), m_dir[w, j]


@numba.njit(cache=True)
def merge_table(track_id, position, velocity, direction, fit_id, holds, centre, radius, r0, m_in,
                t_s, p):  # fmt: skip
    """:func:`mecanav.perception.kalman.extent.with_extent`'s table columns: the held circles'
    centre, velocity, direction and radius (a standing circle's velocity and direction 0, a
    moving circle's carried to t_s (N,)) on their tracks and on the tracks whose filter centre
    lies inside one (the first such circle), the filter's values and ``r0`` elsewhere; m_in
    the moving fits' (holds, t_ref, centre, velocity, radius, direction), empty (0 worlds)
    without them.

    Returns:
        (position (N, T, 2), velocity (N, T, 2), direction (N, T) int8, radius (N, T)).
    """
    n, cap = track_id.shape
    pos, vel, dirn = position.copy(), velocity.copy(), direction.copy()
    rad = np.full((n, cap), np.nan)
    c_hold = np.zeros(cap, dtype=np.bool_)
    c_xy, c_v, c_r = np.empty((cap, 2)), np.empty((cap, 2)), np.empty(cap)
    c_dir = np.zeros(cap, dtype=np.int8)
    for w in range(n):
        _circles(w, track_id, fit_id, holds, centre, radius, m_in, t_s, p, c_hold, c_xy, c_v,
                 c_r, c_dir)  # fmt: skip
        for k in range(cap):
            if track_id[w, k] < 0:
                continue
            rad[w, k] = r0
            src = k if c_hold[k] else -1
            if src < 0:
                for j in range(cap):
                    if not c_hold[j]:
                        continue
                    d = math.hypot(position[w, k, 0] - c_xy[j, 0], position[w, k, 1] - c_xy[j, 1])
                    if d < c_r[j]:
                        src = j
                        break
            if src >= 0:
                pos[w, k, 0], pos[w, k, 1] = c_xy[src, 0], c_xy[src, 1]
                vel[w, k, 0], vel[w, k, 1] = c_v[src, 0], c_v[src, 1]
                dirn[w, k], rad[w, k] = c_dir[src], c_r[src]
    return pos, vel, dirn, rad
