"""Compiled track table of the Kalman tracker: directions, and the lazy prediction.

The kernels of :func:`mecanav.perception.kalman.tracker.state_tracks`: the crossing direction
of every valid track (``track_direction``) and, when the state's prediction is lazy, the
positions and covariances predicted to the state's time.
"""

from __future__ import annotations

import numba
import numpy as np

from mecanav.perception.kalman.compiled.constants import DIR_SIGMA, DIR_SIGMA2, MIN_SPEED2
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
