"""Each Kalman track's size, place and velocity, fitted as a MOVING circle through its echoes.

The standing-circle fit of :mod:`mecanav.perception.kalman.extent` gives up on a moving disc,
so a large moving disc kept the filter's assumed radius R0 and the false velocity the filter
takes up while the line of sight turns. Here every track slot keeps its last K echoes (a ring
buffer of the echo's time, the sensor's position and axis, and the range), and a disc moving at
constant velocity,

    c(t) = c + v (t - t_ref),  radius R,

is fitted to them by a few weighted Gauss–Newton steps on the range residuals of the cone
model: an echo is the distance from the sensor to the nearest point of the disc inside its
cone, on the ray toward c(t_i) when that bearing lies inside the cone, else on the nearer edge
ray. Each step places every echo again toward the circle's centre at its own time, so the echo
points need not be right when they are taken. The weights fade as exp(-age / extent_memory_s).

The fit starts from the slot's previous moving circle (carried to the update's time), else
from the standing circle where one fits, else from the filter's centre, velocity and R0. It
holds where it has at least ``extent_min_points`` (faded) echoes spread over at least
``extent_moving_span_s``, an RMS residual below ``extent_residual_m``, standard deviations of the
centre and the radius below ``extent_moving_std_m`` and of the velocity below
``extent_speed_std_m_s``, echoes over enough of the rim (in the disc's own frame) and a radius
of at least ``extent_moving_min_m``. A standing disc is the case v = 0; a held moving circle
whose speed exceeds ``extent_moving_speed_m_s`` and ``extent_moving_sigma`` of its standard
deviation is *moving*, and withdraws the standing circle's hold on its slot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.perception.tracks import readonly

N_REC = 6
"""Numbers per echo record: time [s], sensor x, y [m], sensor axis unit x, y, range [m]."""
N_PAR = 5
"""Unknowns of the fit: centre x, y [m] at t_ref, velocity x, y [m/s], radius [m]."""
N_ITER = 3
"""Gauss–Newton steps per update (each update starts from the last one's circle)."""
MAX_STEP = (0.2, 0.5, 0.1)
"""Largest change of the centre [m], the velocity [m/s] and the radius [m] per step (a longer
step is shortened as a whole)."""
RADIUS_LIMITS_M = (0.02, 2.0)
"""The radius is kept in this range while iterating [m]."""
RIDGE = 1e-9
"""Added to the normal matrix's diagonal, so that it can always be factored."""
ECHO_STD_M = 0.01
"""The residual's standard deviation assumed at least [m] (the sonar's noise at 1 m); the
parameters' standard deviations are scaled with the larger of it and the fit's residual."""
PRIOR_STD = (1.0, 1.0, 1.0, 1.0, 0.3)
"""Standard deviations of the prior on the unknowns about the first guess (the standing
circle, else the filter's centre, velocity and R0) [m, m, m/s, m/s, m]: where the echoes do
not determine an unknown (a disc seen by one sensor along its axis gives only its distance),
it stays near the guess."""


@dataclass(frozen=True)
class Motion:
    """The moving-circle fits of N worlds' T track slots (read-only arrays)."""

    records: np.ndarray
    """(N, T, K, N_REC) each slot's last K echoes (:data:`N_REC`; time NaN for none)."""
    count: np.ndarray
    """(N, T) int64 echoes recorded since the slot's track began (the next goes to count % K)."""
    fits: np.ndarray
    """(N, T) bool: the circle fits its echoes (residual and point conditions); it is the next
    update's start and the circle echoes are placed toward."""
    holds: np.ndarray
    """(N, T) bool: the fit holds (see the module docstring)."""
    moving: np.ndarray
    """(N, T) bool: it holds and moves (its hold replaces a standing circle's)."""
    t_ref_s: np.ndarray
    """(N, T) the time the centre is given at [s]."""
    centre_m: np.ndarray
    """(N, T, 2) the centre at ``t_ref_s`` [m]."""
    velocity_m_s: np.ndarray
    """(N, T, 2) the velocity [m/s]."""
    radius_m: np.ndarray
    """(N, T) the radius [m]."""
    direction: np.ndarray
    """(N, T) int8 the crossing direction of the velocity (the filter's rule)."""


def init_motion(n_worlds: int, capacity: int, points: int) -> Motion:
    """No fits for ``n_worlds`` worlds of ``capacity`` slots of ``points`` echoes each."""
    n, t = n_worlds, capacity
    rec = np.full((n, t, points, N_REC), np.nan)
    return Motion(
        records=readonly(rec),
        count=readonly(np.zeros((n, t), dtype=np.int64)),
        fits=readonly(np.zeros((n, t), dtype=bool)),
        holds=readonly(np.zeros((n, t), dtype=bool)),
        moving=readonly(np.zeros((n, t), dtype=bool)),
        t_ref_s=readonly(np.full((n, t), np.nan)),
        centre_m=readonly(np.full((n, t, 2), np.nan)),
        velocity_m_s=readonly(np.full((n, t, 2), np.nan)),
        radius_m=readonly(np.full((n, t), np.nan)),
        direction=readonly(np.zeros((n, t), dtype=np.int8)),
    )


def fresh(motion: Motion, t_s: np.ndarray, cfg: object) -> np.ndarray:
    """(N, T) bool: the slots whose circle was solved at most ``extent_moving_coast_s`` before
    the worlds' times ``t_s`` (N, 1) (a circle carried on longer places no echoes)."""
    return t_s - motion.t_ref_s <= cfg.extent_moving_coast_s


def centre_at(motion: Motion, t_s: np.ndarray) -> np.ndarray:
    """(N, T, 2) each slot's moving centre carried to the worlds' times ``t_s`` (N, 1) [m]."""
    dt = t_s - motion.t_ref_s
    return motion.centre_m + motion.velocity_m_s * dt[..., None]


def record(
    motion: Motion, same: np.ndarray, rows: np.ndarray, sens: np.ndarray, slots: np.ndarray,
    sp: np.ndarray, ranges: np.ndarray, t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The ring buffers after this update's assigned echoes (slots that changed track emptied).

    Args:
        motion: The previous fits.
        same: (N, T) bool, the slots that keep their track.
        rows, sens, slots: (E,) each assigned echo's world, sensor and slot, ordered by world
            then sensor.
        sp: (N, S, 3) the sensors' world poses [m, m, rad].
        ranges: (N, S) the ranges [m].
        t: (N, T) the worlds' times [s].

    Returns:
        (records (N, T, K, N_REC), count (N, T)).
    """
    rec = np.where(same[..., None, None], motion.records, np.nan)
    count = np.where(same, motion.count, 0)
    if rows.size:
        key = rows * same.shape[1] + slots
        order = np.argsort(key, kind="stable")
        ks = key[order]
        first = np.searchsorted(ks, ks, side="left")
        rank = np.empty_like(rows)
        rank[order] = np.arange(ks.size) - first
        k = rec.shape[2]
        pos = (count[rows, slots] + rank) % k
        axis = sp[rows, sens, 2]
        rec[rows, slots, pos] = np.stack(
            [t[rows, slots], sp[rows, sens, 0], sp[rows, sens, 1], np.cos(axis), np.sin(axis),
             ranges[rows, sens]], axis=-1,
        )  # fmt: skip
        np.add.at(count, (rows, slots), 1)
    return rec, count


def residuals(par: tuple, rec: np.ndarray, t_ref: np.ndarray, cos_h: float, sin_h: float):
    """Each echo's range residual under the circle par = (cx, cy, vx, vy, R) (N, T) each.

    Returns:
        (tau, e, jx, jy, ux, uy) (N, T, K): the echo's time from t_ref [s], its residual [m]
        (the signed distance of the echo, placed toward the centre at its time, from the rim),
        the residual's gradient in that centre, and the unit direction from that centre to the
        echo point.
    """
    cx, cy, vx, vy, rad = (a[..., None] for a in par)
    tau = rec[..., 0] - t_ref[..., None]
    px, py = cx + vx * tau, cy + vy * tau
    dx, dy = px - rec[..., 1], py - rec[..., 2]
    ax, ay, r = rec[..., 3], rec[..., 4], rec[..., 5]
    dist = np.sqrt(dx * dx + dy * dy)
    inside = dx * ax + dy * ay >= dist * cos_h
    side = np.where(ax * dy - ay * dx >= 0.0, 1.0, -1.0)
    ex, ey = ax * cos_h - side * ay * sin_h, ay * cos_h + side * ax * sin_h
    gx, gy = rec[..., 1] + r * ex - px, rec[..., 2] + r * ey - py
    gd = np.sqrt(gx * gx + gy * gy)
    inv_d, inv_g = 1.0 / np.maximum(dist, 1e-9), 1.0 / np.maximum(gd, 1e-9)
    e = np.where(inside, dist - r - rad, gd - rad)
    jx = np.where(inside, dx * inv_d, -gx * inv_g)
    jy = np.where(inside, dy * inv_d, -gy * inv_g)
    return tau, e, jx, jy, -jx, -jy


def total(a: np.ndarray) -> np.ndarray:
    """The sum over the last axis, added in order (as the compiled kernel adds)."""
    return np.cumsum(a, axis=-1)[..., -1]


def normal(w, tau, e, jx, jy, par: tuple, prior: tuple):
    """The weighted normal matrix (N, T, 5, 5) and gradient (N, T, 5) of the residuals and of
    the prior (:data:`PRIOR_STD`, in units of echoes of :data:`ECHO_STD_M`) about ``prior``."""
    rows = (jx, jy, tau * jx, tau * jy, -np.ones_like(jx))
    a = np.empty((*w.shape[:-1], N_PAR, N_PAR))
    b = np.empty((*w.shape[:-1], N_PAR))
    for i in range(N_PAR):
        wi = w * rows[i]
        info = (ECHO_STD_M / PRIOR_STD[i]) ** 2
        b[..., i] = total(wi * e) + info * (par[i] - prior[i])
        for j in range(i + 1):
            a[..., i, j] = a[..., j, i] = total(wi * rows[j])
        a[..., i, i] += info
    return a, b


def cholesky(a: np.ndarray) -> np.ndarray:
    """(…, 5, 5) lower Cholesky factor of a (…, 5, 5) with :data:`RIDGE` on the diagonal."""
    low = np.zeros_like(a)
    for j in range(N_PAR):
        s = a[..., j, j] + RIDGE
        for k in range(j):
            s = s - low[..., j, k] * low[..., j, k]
        d = np.sqrt(np.maximum(s, 1e-300))
        low[..., j, j] = d
        for i in range(j + 1, N_PAR):
            s = a[..., i, j]
            for k in range(j):
                s = s - low[..., i, k] * low[..., j, k]
            low[..., i, j] = s / d
    return low


def chol_solve(low: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with (L Lᵀ) x = b for L (…, 5, 5) and b (…, 5)."""
    y = np.empty_like(b)
    for i in range(N_PAR):
        s = b[..., i]
        for k in range(i):
            s = s - low[..., i, k] * y[..., k]
        y[..., i] = s / low[..., i, i]
    x = np.empty_like(b)
    for i in range(N_PAR - 1, -1, -1):
        s = y[..., i]
        for k in range(i + 1, N_PAR):
            s = s - low[..., k, i] * x[..., k]
        x[..., i] = s / low[..., i, i]
    return x


def step(par: tuple, low: np.ndarray, b: np.ndarray) -> tuple:
    """One Gauss–Newton step from par, shortened to :data:`MAX_STEP`, radius kept in limits."""
    d = -chol_solve(low, b)
    dc, dv, dr = np.hypot(d[..., 0], d[..., 1]), np.hypot(d[..., 2], d[..., 3]), np.abs(d[..., 4])
    scale = np.minimum(1.0, MAX_STEP[0] / np.maximum(dc, 1e-300))
    scale = np.minimum(scale, MAX_STEP[1] / np.maximum(dv, 1e-300))
    scale = np.minimum(scale, MAX_STEP[2] / np.maximum(dr, 1e-300))
    out = [par[i] + scale * d[..., i] for i in range(N_PAR)]
    out[4] = np.clip(out[4], RADIUS_LIMITS_M[0], RADIUS_LIMITS_M[1])
    return tuple(out)


def solve_motion(rec: np.ndarray, t_ref: np.ndarray, start: tuple, prior: tuple,
                 path_dir: np.ndarray, cfg: object, min_speed_m_s: float) -> dict:  # fmt: skip
    """The moving circle of every slot's echoes rec (N, T, K, N_REC), given at t_ref (N, T).

    Args:
        rec: The echoes.
        t_ref: (N, T) the time the centre is given at [s].
        start: (cx, cy, vx, vy, R) (N, T) each, the first guess.
        prior: (cx, cy, vx, vy, R) (N, T) each, the prior's means.
        path_dir: (N, 2) unit path directions (for the crossing direction).
        cfg: The tracker's options.
        min_speed_m_s: Slower circles have crossing direction 0 [m/s].

    Returns:
        Arrays (N, T) fits, holds, moving, direction and (N, T, 2) centre, velocity, (N, T)
        radius; under "stats", the (N, T) quantities the conditions test (points, span, rms,
        spread, centre_std, speed_std, radius_std).
    """
    half = 0.5 * cfg.fov_rad
    cos_h, sin_h = math.cos(half), math.sin(half)
    age = t_ref[..., None] - rec[..., 0]
    valid = np.isfinite(age)
    w = np.where(valid, np.exp(-np.where(valid, age, 0.0) / cfg.extent_memory_s), 0.0)
    rec = np.where(valid[..., None], rec, 0.0)
    par = tuple(np.nan_to_num(p) for p in start)
    prior = tuple(np.nan_to_num(p) for p in prior)
    for _ in range(N_ITER):
        tau, e, jx, jy, _, _ = residuals(par, rec, t_ref, cos_h, sin_h)
        a, b = normal(w, tau, e, jx, jy, par, prior)
        par = step(par, cholesky(a), b)
    tau, e, jx, jy, ux, uy = residuals(par, rec, t_ref, cos_h, sin_h)
    a, _ = normal(w, tau, e, jx, jy, par, prior)
    low = cholesky(a)
    cov = np.stack([chol_solve(low, np.broadcast_to(np.eye(N_PAR)[i], a.shape[:-1]))
                    for i in range(N_PAR)], axis=-1)  # fmt: skip
    sw = total(w)
    w_safe = np.maximum(sw, 1e-300)
    rss = total(w * e * e)
    var = np.maximum(rss / np.maximum(sw - N_PAR, 1e-9), ECHO_STD_M**2)
    mean_t = total(w * tau) / w_safe
    span = np.sqrt(np.maximum(total(w * tau * tau) / w_safe - mean_t * mean_t, 0.0))
    rms = np.sqrt(rss / w_safe)
    spread = np.hypot(total(w * ux), total(w * uy)) / w_safe
    centre_std = np.sqrt(var * np.maximum(cov[..., 0, 0] + cov[..., 1, 1], 0.0))
    speed_std = np.sqrt(var * np.maximum(cov[..., 2, 2] + cov[..., 3, 3], 0.0))
    radius_std = np.sqrt(var * np.maximum(cov[..., 4, 4], 0.0))
    rad = par[4]
    fits = (sw >= cfg.extent_min_points) & (span >= cfg.extent_moving_span_s)
    fits &= (rms < cfg.extent_residual_m) & (spread < cfg.extent_max_alignment)
    holds = fits & (centre_std < cfg.extent_moving_std_m) & (radius_std < cfg.extent_moving_std_m)
    holds &= (speed_std < cfg.extent_speed_std_m_s) & (rad >= cfg.extent_moving_min_m)
    speed = np.hypot(par[2], par[3])
    moving = holds & (speed > cfg.extent_moving_speed_m_s)
    moving &= speed > cfg.extent_moving_sigma * speed_std
    # the crossing direction: the sign of n·v, n the path's left normal, where significant
    nx, ny = -path_dir[:, 1, None], path_dir[:, 0, None]
    cross = nx * par[2] + ny * par[3]
    cross_var = var * (nx * nx * cov[..., 2, 2] + 2.0 * nx * ny * cov[..., 2, 3]
                       + ny * ny * cov[..., 3, 3])  # fmt: skip
    decided = (speed >= min_speed_m_s) & (
        cross * cross > cfg.direction_sigma**2 * np.maximum(cross_var, 0.0)
    )
    return {
        "fits": fits, "holds": holds, "moving": moving,
        "direction": np.where(decided, np.sign(cross), 0.0).astype(np.int8),
        "centre": np.stack([par[0], par[1]], axis=-1),
        "velocity": np.stack([par[2], par[3]], axis=-1), "radius": rad,
        "stats": {"points": sw, "span": span, "rms": rms, "spread": spread,
                  "centre_std": centre_std, "speed_std": speed_std, "radius_std": radius_std},
    }  # fmt: skip


def update_motion(
    motion: Motion, same: np.ndarray, got: np.ndarray, rec: np.ndarray, count: np.ndarray,
    t: np.ndarray, start: tuple, path_dir: np.ndarray, cfg: object, min_speed_m_s: float,
) -> Motion:  # fmt: skip
    """The fits after an update: solved again on the slots given echoes (``got``), as they were
    on the others that keep their track (but no longer fitting once ``extent_moving_coast_s``
    old), none on the slots that changed.

    Args:
        motion: The previous fits.
        same, got: (N, T) bool, the slots that keep their track and those given echoes.
        rec, count: The ring buffers after the update (:func:`record`).
        t: (N, T) the worlds' times [s].
        start: (cx, cy, vx, vy, R) (N, T) each, the first guess where the previous circle
            does not fit.
        path_dir: (N, 2) unit path directions.
        cfg: The tracker's options.
        min_speed_m_s: Slower circles have crossing direction 0 [m/s].
    """
    recent = fresh(motion, t, cfg)
    keep = same & ~got
    prev_ok = same & recent & motion.fits
    c_now = centre_at(motion, t)
    guess = (
        np.where(prev_ok, c_now[..., 0], start[0]), np.where(prev_ok, c_now[..., 1], start[1]),
        np.where(prev_ok, motion.velocity_m_s[..., 0], start[2]),
        np.where(prev_ok, motion.velocity_m_s[..., 1], start[3]),
        np.where(prev_ok, motion.radius_m, start[4]),
    )  # fmt: skip
    sol = solve_motion(rec, t, guess, start, path_dir, cfg, min_speed_m_s)

    def pick(new, old, empty):
        k = keep.reshape(keep.shape + (1,) * (new.ndim - 2))
        g = got.reshape(k.shape)
        return readonly(np.where(g, new, np.where(k, old, empty)))

    return Motion(
        records=readonly(rec), count=readonly(count),
        fits=pick(sol["fits"], motion.fits & recent, False),
        holds=pick(sol["holds"], motion.holds, False),
        moving=pick(sol["moving"], motion.moving, False),
        t_ref_s=pick(t, motion.t_ref_s, np.nan),
        centre_m=pick(sol["centre"], motion.centre_m, np.nan),
        velocity_m_s=pick(sol["velocity"], motion.velocity_m_s, np.nan),
        radius_m=pick(sol["radius"], motion.radius_m, np.nan),
        direction=readonly(pick(sol["direction"], motion.direction, 0).astype(np.int8)),
    )  # fmt: skip
