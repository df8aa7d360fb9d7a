"""Track lifecycle of the Kalman tracker: birth, re-acquisition, merging, expiry.

An unassociated echo starts a track unless a recently seen track lies near it; near only a
coasting track it re-acquires that track. Close duplicates are merged, tracks with a
diverged covariance or not seen for ``track_timeout_s`` are deleted.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mecanav.perception.geometry import beam_covariance, range_locus_distance, range_locus_moments
from mecanav.perception.kalman.frames import nonzero2, to_echo_frame
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.readings import ReadingRows
from mecanav.perception.kalman.state import Work
from mecanav.perception.tracks import world_column


def crowded(
    w: Work, rd: ReadingRows, echoes: np.ndarray, cfg: KalmanOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Tracks near the echoes (k,) in their worlds: recently seen ones, and coasting ones.

    Near: within ``birth_radius_m``. "centre": Euclidean distance to the detection centre.
    "cone": distance to the locus of centres that echo at that range. A track not seen for
    more than ``crowd_stale_s`` is coasting: it may have drifted off its obstacle.

    Returns:
        ((k,) bool, a recently seen track lies near; (k,) slot of the nearest coasting track
        near, -1 if none).
    """
    worlds = rd.world[echoes]
    valid = w.track_id[worlds] >= 0
    k, slots = nonzero2(valid)
    fresh = np.zeros(echoes.size, dtype=bool)
    coasting = np.full(echoes.size, -1)
    if k.size == 0:
        return fresh, coasting
    pos = np.take(w.xf, worlds[k] * w.capacity + slots, axis=0)[:, :2]
    g = rd.g[echoes[k]]
    if cfg.measurement_model == "cone":
        along, across = to_echo_frame(g, pos)
        gap, _, _ = range_locus_distance(along, across, g[:, 5], cfg.obstacle_radius_m, cfg.fov_rad)
    else:
        delta = pos - rd.centre(g)
        gap = np.hypot(delta[:, 0], delta[:, 1])
    near = gap < cfg.birth_radius_m
    recent = rd.time_of(worlds[k]) - w.last_seen_s[worlds[k], slots] <= cfg.crowd_stale_s
    fresh[k[near & recent]] = True
    far = np.full((echoes.size, w.capacity), np.inf)
    old = near & ~recent
    far[k[old], slots[old]] = gap[old]
    nearest = np.argmin(far, axis=1)
    has = np.isfinite(far[np.arange(echoes.size), nearest])
    coasting[has] = nearest[has]
    return fresh, coasting


def _velocity_prior(path_dir: np.ndarray, cfg: KalmanOptions) -> np.ndarray:
    """Velocity covariance (k, 2, 2) of newborn tracks: σ across the path, σ_along along it."""
    across, along = cfg.init_velocity_std_m_s**2, cfg.init_velocity_along_std_m_s**2
    outer = path_dir[:, :, None] * path_dir[:, None, :]
    return along * outer + across * (np.eye(2) - outer)


def birth_slots(
    w: Work, rd: ReadingRows, echoes: np.ndarray, cfg: KalmanOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the unassociated ``echoes`` do: start tracks, re-acquire coasting ones, or nothing.

    Near a recently seen track (:func:`crowded`) an echo does nothing: it would duplicate
    that track from just outside its gate. Near only a coasting track it re-acquires the
    nearest such track (:func:`reacquire`). Otherwise it starts a track in a free or stale
    slot.

    Returns:
        (echoes, slots) that start tracks, (echoes, slots) that re-acquire tracks.
    """
    if echoes.size == 0:
        return echoes, echoes, echoes, echoes
    rows = rd.world[echoes]
    fresh, coasting = crowded(w, rd, echoes, cfg)
    again = ~fresh & (coasting >= 0)
    score = np.where(w.track_id[rows] >= 0, w.last_seen_s[rows], -np.inf)
    slot = np.argmin(score, axis=1)
    born = ~fresh & ~again & (score[np.arange(rows.size), slot] < rd.time_of(rows))
    return echoes[born], slot[born], echoes[again], coasting[again]


def reacquire(
    w: Work, rd: ReadingRows, echoes: np.ndarray, slots: np.ndarray, cfg: KalmanOptions
) -> None:
    """Widen the positions of coasting tracks so that the echoes near them can correct them.

    A track that coasted (through the blind sectors between the cones) may come back off its
    obstacle and too confident to pass the gate of that obstacle's echoes. Its position
    covariance takes in the spread of a newborn track from the echo (the locus moments of
    :func:`mecanav.perception.geometry.range_locus_moments`, or the "centre" covariance), and
    the echo then updates it as if associated: the track keeps its identity and, through its
    position-velocity correlation, what its velocity knew.
    """
    rows = rd.world[echoes]
    g = rd.g[echoes]
    if cfg.measurement_model == "cone":
        _, var_along, var_across, _ = range_locus_moments(
            g[:, 5], cfg.obstacle_radius_m, cfg.fov_rad
        )
        extra = beam_covariance(None, var_along + g[:, 6] ** 2, var_across, g[:, 3:5])
    else:
        extra = rd.cov(g)
    flat = rows * w.capacity + slots
    P = np.take(w.Pf, flat, axis=0)
    P[:, :2, :2] += extra
    w.Pf[flat] = P


def start_tracks(
    w: Work,
    rd: ReadingRows,
    rows: np.ndarray,
    slots: np.ndarray,
    centre: np.ndarray,
    cov: np.ndarray,
    cfg: KalmanOptions,
) -> None:
    """New tracks in (rows, slots) at centres (k, 2) with position covariances (k, 2, 2)."""
    if rows.size == 0:
        return
    w.track_id[rows, slots] = w.next_id[rows]
    w.next_id[rows] += 1
    P = np.zeros((rows.size, 4, 4))
    P[:, :2, :2] = cov
    P[:, 2:, 2:] = _velocity_prior(w.path_dir[rows], cfg)
    w.x[rows, slots] = np.concatenate([centre, np.zeros((rows.size, 2))], axis=1)
    w.P[rows, slots] = P
    w.birth_s[rows, slots] = rd.time_of(rows)
    w.last_seen_s[rows, slots] = rd.time_of(rows)
    w.n_readings[rows, slots] = 1


def expire_tracks(w: Work, t_s: float | np.ndarray, cfg: KalmanOptions) -> None:
    """Delete tracks not seen for ``track_timeout_s`` (in place); ``t_s`` [s] may be (N,)."""
    stale = (w.track_id >= 0) & (world_column(t_s) - w.last_seen_s > cfg.track_timeout_s)
    if np.any(stale):
        w.delete(stale)


def _same_velocity(
    w: Work, own_and_all: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], chi2: float
) -> np.ndarray:
    """(T, k) bool: the velocities of each touched track and of the slots of its world agree.

    The squared Mahalanobis distance of their difference under the sum of their velocity
    covariances is at most ``chi2``; ``own_and_all`` gathers an (N, T) field as in
    :func:`merge_tracks`.
    """
    vx_a, vx_b = own_and_all(w.x[..., 2])
    vy_a, vy_b = own_and_all(w.x[..., 3])
    p = w.P16.reshape(*w.track_id.shape, 16)
    s00_a, s00_b = own_and_all(p[..., 10])
    s01_a, s01_b = own_and_all(p[..., 11])
    s11_a, s11_b = own_and_all(p[..., 15])
    s00, s01, s11 = s00_a + s00_b, s01_a + s01_b, s11_a + s11_b
    dvx, dvy = vx_b - vx_a, vy_b - vy_a
    num = s11 * dvx * dvx - 2.0 * s01 * dvx * dvy + s00 * dvy * dvy
    return num <= chi2 * (s00 * s11 - s01 * s01)  # False for the NaN of empty slots


def merge_tracks(w: Work, touched: np.ndarray, cfg: KalmanOptions) -> None:
    """Drop the weaker of close duplicates and tracks whose covariance diverged (in place).

    Of two tracks closer than ``merge_radius_m`` whose velocities agree (the squared
    Mahalanobis distance of their difference within ``merge_velocity_chi2``) the one seen
    less recently goes, then the one with fewer readings, then the younger: where a coasting
    track and one fed by echoes meet, the echoes' one holds the obstacle. Two discs passing
    close to each other at different velocities keep their tracks. Only pairs with a track
    ``touched`` (N, T) in this update are compared: tracks that were only predicted keep
    their mutual distances but for their velocities' differences.
    """
    cap = w.capacity
    valid = w.track_id >= 0
    pos_var = np.maximum(w.P16[:, 0], w.P16[:, 5]).reshape(valid.shape)
    drop = valid & ~(pos_var <= cfg.max_position_std_m**2)
    flat = np.flatnonzero(touched & valid)
    if flat.size:
        rows, slots = np.divmod(flat, cap)

        # Slot-major (T, k): each touched track (column) against the slots of its world.
        def own_and_all(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return np.take(a.reshape(-1), flat), np.take(a.T, rows, axis=1)

        x_a, x_b = own_and_all(w.x[..., 0])
        y_a, y_b = own_and_all(w.x[..., 1])
        dx, dy = x_b - x_a, y_b - y_a
        other = np.arange(cap)[:, None] != slots
        close = np.take(valid.T, rows, axis=1) & other & (dx * dx + dy * dy < cfg.merge_radius_m**2)
        close &= _same_velocity(w, own_and_all, cfg.merge_velocity_chi2)
        s_a, s_b = own_and_all(w.last_seen_s)
        n_a, n_b = own_and_all(w.n_readings)
        id_a, id_b = own_and_all(w.track_id)
        a_weaker = (s_a < s_b) | ((s_a == s_b) & ((n_a < n_b) | ((n_a == n_b) & (id_a > id_b))))
        drop_f = drop.reshape(-1)
        drop_f[flat] |= np.any(close & a_weaker, axis=0)
        b, k = nonzero2(close & ~a_weaker)
        drop_f[rows[k] * cap + b] = True
    if np.any(drop):
        w.delete(drop)
