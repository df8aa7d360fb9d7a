"""Each Kalman track's size and place, fitted as a standing circle through its echo points.

The filter assumes every disc has the radius R0 = ``obstacle_radius_m``. For a larger disc its
range model is wrong, and as the robot passes, the cones' echoes and silences push the
filter's centre around (it slides along with the robot, or off the disc): the track takes up
a false velocity, often above 0.3 m/s for a static disc beside the path.

Downstream of the filter, each echo is placed where it came from: the echo point, at the
reported range from the sensor, toward the track's centre where that direction lies inside the
cone, else on the nearer edge ray (the first part of the cone to meet a disc outside it). The
echo points of a standing disc lie on its rim. Each echo goes to the track whose rim it lies
nearest (within ``extent_gate_m``), and per track a circle is fitted to its echo points by
linear least squares (|q|² = 2 q·c + (R² - |c|²), three unknowns) with weights that fade
exponentially with age (``extent_memory_s``); the weighted sums it needs are kept per slot
(:data:`N_SUMS`), so an update costs a few array operations over all worlds, sensors and
tracks, with no loop over them.

The fit holds while it has at least ``extent_min_points`` (faded) echo points spread over at
least ``extent_min_span_s`` in time (standard deviation of their times), the standard
deviations of its centre and of its radius are below ``extent_std_m``, its RMS radial residual
is below ``extent_residual_m`` (a moving disc's echo points do not lie on one circle) and the
points cover enough of the rim: the mean of their unit directions from the centre is shorter
than ``extent_max_alignment`` (a cluster of echoes from one side fits a small circle well). A circle smaller
than ``extent_min_m`` does not hold either (a few echoes of a far or moving disc fit a small
circle well). While the fit holds, the track table reports the circle's centre, velocity 0,
and its radius (at most ``extent_max_m``); otherwise the filter's centre and velocity and R0.
A track whose filter centre lies inside a held circle of another track of its world (the
filter started a second track on the same disc, its first one off it) reports that circle too.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from mecanav.perception.kalman.motion import (
    Motion,
    centre_at,
    fresh,
    init_motion,
    record,
    update_motion,
)
from mecanav.perception.tracks import Tracks, assumed_radius, readonly, world_column
from mecanav.sensing.layout import sensor_poses

if TYPE_CHECKING:
    from mecanav.perception.base import TrackerInput

N_SUMS = 12
"""Weighted sums per slot, of echo points q relative to the slot's origin o (p = q - o):
w, w px, w py, w px², w px py, w py², w px y, w py y, w y, w y² with y = |p|², and of their
times τ relative to the latest one (τ <= 0): w τ, w τ²."""


@dataclass(frozen=True)
class Fit:
    """The solved circle of every slot (N, T)."""

    holds: np.ndarray
    """(N, T) bool: the fit holds (see the module docstring)."""
    fits: np.ndarray
    """(N, T) bool: the circle fits its points (every condition but the drift's); echoes are
    placed toward it and gated on its rim."""
    centre_m: np.ndarray
    """(N, T, 2) the circle's centre [m] (NaN where the sums do not determine it)."""
    radius_m: np.ndarray
    """(N, T) its radius, clamped to the allowed range [m]."""


@dataclass(frozen=True)
class Extent:
    """The circle fits of N worlds' T track slots (read-only arrays)."""

    track_id: np.ndarray
    """(N, T) int64 the track each slot's sums belong to, -1 for none."""
    origin_m: np.ndarray
    """(N, T, 2) the point the slot's echo points are taken relative to [m]."""
    sums: np.ndarray
    """(N, T, N_SUMS) the weighted sums (see :data:`N_SUMS`), faded to ``t_last_s``."""
    t_last_s: np.ndarray
    """(N, T) time of the latest echo point in the sums [s], NaN for none."""
    drift_m_s: np.ndarray
    """(N, T, 2) how fast the circle's centre moves, averaged over ``extent_memory_s`` [m/s]
    (NaN until two solved circles follow each other)."""
    fit: Fit
    """The sums solved (:func:`solve`)."""
    motion: Motion | None = None
    """The moving-circle fits (:mod:`mecanav.perception.kalman.motion`), None without
    ``extent_moving``."""
    any_held: bool = False
    """Whether a standing or a moving circle holds on some slot (else the table is the
    filter's, and is built without looking at the fits)."""


def init_extent(n_worlds: int, capacity: int, cfg: object | None = None) -> Extent:
    """No fits for ``n_worlds`` worlds of ``capacity`` slots (and no moving fits, with
    ``cfg.extent_moving``)."""
    n, t = n_worlds, capacity
    fit = Fit(
        holds=readonly(np.zeros((n, t), dtype=bool)),
        fits=readonly(np.zeros((n, t), dtype=bool)),
        centre_m=readonly(np.full((n, t, 2), np.nan)),
        radius_m=readonly(np.full((n, t), np.nan)),
    )
    return Extent(
        track_id=readonly(np.full((n, t), -1, dtype=np.int64)),
        origin_m=readonly(np.zeros((n, t, 2))),
        sums=readonly(np.zeros((n, t, N_SUMS))),
        t_last_s=readonly(np.full((n, t), np.nan)),
        drift_m_s=readonly(np.full((n, t, 2), np.nan)),
        fit=fit,
        motion=init_motion(n, t, cfg.extent_points) if cfg and cfg.extent_moving else None,
    )


def solve(sums: np.ndarray, origin_m: np.ndarray, cfg: object) -> Fit:
    """The weighted least-squares circle of every slot from its sums (N, T, N_SUMS) relative to
    ``origin_m`` (N, T, 2), by Cramer's rule on the 3 × 3 normal equations in
    (c - o, R² - |c - o|²)."""
    s = sums
    w, sx, sy, sxx, sxy, syy, sxz, syz, sz, szz, st, stt = (s[..., i] for i in range(N_SUMS))
    # rows of x = (2 px, 2 py, 1) against y = |p|²: M = Σ w x xᵀ, b = Σ w x y
    m00, m01, m02, m11, m12, m22 = 4.0 * sxx, 4.0 * sxy, 2.0 * sx, 4.0 * syy, 2.0 * sy, w
    b0, b1, b2 = 2.0 * sxz, 2.0 * syz, sz
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    ok = (w >= cfg.extent_min_points) & (det > 1e-12 * np.maximum(m00 * m11 * m22, 1e-300))
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), np.nan)
    c11, c12, c22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
    px = (c00 * b0 + c01 * b1 + c02 * b2) * inv
    py = (c01 * b0 + c11 * b1 + c12 * b2) * inv
    alpha = (c02 * b0 + c12 * b1 + c22 * b2) * inv
    radius = np.sqrt(np.maximum(alpha + px * px + py * py, 0.0))
    rss = np.maximum(szz - (px * b0 + py * b1 + alpha * b2), 0.0)
    dof = np.maximum(w - 3.0, 1e-9)
    var_y = rss / dof
    centre_std = np.sqrt(var_y * (c00 + c11) * np.abs(inv))
    # R² = alpha + |p|²: dR = (dalpha + 2 p·dp) / 2R, with g = (2 px, 2 py, 1) / 2R
    gx, gy, ga = 2.0 * px, 2.0 * py, np.ones_like(px)
    quad = (gx * (c00 * gx + c01 * gy + c02 * ga) + gy * (c01 * gx + c11 * gy + c12 * ga)
            + ga * (c02 * gx + c12 * gy + c22 * ga))  # fmt: skip
    two_r = np.maximum(2.0 * radius, 1e-9)
    radius_std = np.sqrt(var_y * np.abs(quad * inv)) / two_r
    residual = np.sqrt(rss / np.maximum(w, 1e-300)) / two_r
    # how much of the rim the points cover: the length of their mean direction from the centre
    spread = np.hypot(sx - w * px, sy - w * py) / np.maximum(w * radius, 1e-300)
    mean_t = st / np.maximum(w, 1e-300)
    span = np.sqrt(np.maximum(stt / np.maximum(w, 1e-300) - mean_t * mean_t, 0.0))
    holds = (
        ok
        & (span >= cfg.extent_min_span_s)
        & (centre_std < cfg.extent_std_m)
        & (radius_std < cfg.extent_std_m)
        & (residual < cfg.extent_residual_m)
        & (spread < cfg.extent_max_alignment)
        & (radius >= cfg.extent_min_m)
    )
    centre = np.stack([px, py], axis=-1) + origin_m
    return Fit(
        holds=readonly(holds),
        fits=readonly(holds),
        centre_m=readonly(centre),
        radius_m=readonly(np.clip(radius, cfg.extent_min_m, cfg.extent_max_m)),
    )


def echo_points(
    centre: np.ndarray, inp: TrackerInput, cfg: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every echo placed toward every track: where it came from if the track made it.

    Args:
        centre: (N, T, 2) the tracks' centres [m] (NaN in empty slots).
        inp: The update's input (ranges, fired sensors, layout, the estimated pose).
        cfg: The tracker's options (``fov_rad``).

    Returns:
        (N, S, T, 2) echo points [m], (N, S) bool, the sensors that heard an echo, and (N, S, 3)
        the sensors' world poses.
    """
    rd = inp.readings
    pose = np.asarray(inp.pose_est, dtype=float)
    sp = sensor_poses(rd.layout, pose)  # (N, S, 3)
    ranges = np.asarray(rd.ranges_m, dtype=float)
    fired = np.broadcast_to(np.asarray(rd.fired, dtype=bool), ranges.shape)
    heard = fired & np.isfinite(ranges)
    rel = centre[:, None, :, :] - sp[:, :, None, :2]  # (N, S, T, 2)
    axis = sp[..., 2][:, :, None]
    bearing = np.arctan2(rel[..., 1], rel[..., 0]) - axis
    half = 0.5 * cfg.fov_rad
    heading = axis + np.clip((bearing + np.pi) % (2.0 * np.pi) - np.pi, -half, half)
    r = np.where(heard, ranges, 0.0)[:, :, None]
    q = sp[:, :, None, :2] + r[..., None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return q, heard, sp


def unchanged(extent: Extent | None, track_id: np.ndarray, inp: TrackerInput) -> bool:
    """Whether an update leaves the fits as they are: no sensor heard an echo and every slot
    holds the track it held (then :func:`update_extent` would return the same arrays)."""
    if extent is None:
        return False
    rd = inp.readings  # the echoes first: a tick that heard one is decided without the ids
    if np.any(np.asarray(rd.fired, dtype=bool) & ~np.isnan(rd.ranges_m)):
        return False
    # the fits' own (read-only) ids, as update_fits hands them on, hold the same tracks
    if extent.track_id is track_id and not track_id.flags.writeable:
        return True
    return np.array_equal(extent.track_id, np.where(track_id >= 0, track_id, -1))


def _placing(
    extent: Extent, same: np.ndarray, position_m: np.ndarray, t: np.ndarray, cfg: object
) -> tuple[np.ndarray, np.ndarray]:
    """(N, T, 2) centres [m] and (N, T) radii [m] this update's echoes are placed toward and
    gated on: a slot's circle where one fits, a fresh moving circle that holds where it moves
    or no standing one fits, else the filter's centre and the assumed radius."""
    fits = extent.fit.fits & same
    centre = np.where(fits[..., None], extent.fit.centre_m, position_m)
    radius = np.where(fits, extent.fit.radius_m, cfg.obstacle_radius_m)
    mo = extent.motion
    if mo is not None:
        use = same & mo.holds & fresh(mo, t, cfg) & (mo.moving | ~fits)
        centre = np.where(use[..., None], centre_at(mo, t), centre)
        radius = np.where(use, np.clip(mo.radius_m, cfg.extent_min_m, cfg.extent_max_m), radius)
    return centre, radius


def update_extent(
    extent: Extent | None,
    track_id: np.ndarray,
    position_m: np.ndarray,
    inp: TrackerInput,
    cfg: object,
    velocity_m_s: np.ndarray | None = None,
    min_speed_m_s: float = 0.0,
) -> Extent:
    """The fits after an update: this update's echoes added to the tracks they fit best.

    Args:
        extent: The previous fits (None: none); where a circle fits its points, it is the
            centre echoes are placed toward and the rim they are gated on (a moving circle
            that holds where no standing one fits, or that moves, carried to the update's time,
            if solved at most ``extent_moving_coast_s`` before).
        track_id: (N, T) the filter's new track ids.
        position_m: (N, T, 2) the filter's new centres [m].
        inp: The update's input.
        cfg: The tracker's options.
        velocity_m_s: (N, T, 2) the filter's new velocities [m/s] (the moving fit's first
            guess; None: zero).
        min_speed_m_s: Moving circles slower than this have crossing direction 0 [m/s].

    Returns:
        The new fits (slots whose track changed start anew).
    """
    n, cap = track_id.shape
    if extent is None:
        extent = init_extent(n, cap, cfg)
    valid = track_id >= 0
    same = (extent.track_id == track_id) & valid
    t = np.broadcast_to(world_column(inp.t_s), (n, cap))
    mo = extent.motion
    centre, radius = _placing(extent, same, position_m, t, cfg)
    origin = np.where(same[..., None], extent.origin_m, np.nan_to_num(position_m))
    sums = np.where(same[..., None], extent.sums, 0.0)
    t_last = np.where(same, extent.t_last_s, np.nan)
    got, step = np.zeros((n, cap), dtype=bool), np.zeros((n, cap))
    rows = sens = slots = np.zeros(0, dtype=np.int64)
    sp = ranges = None
    if inp.readings.n_sensors and cap:
        q, heard, sp = echo_points(np.where(valid[..., None], centre, np.nan), inp, cfg)
        ranges = np.asarray(inp.readings.ranges_m, dtype=float)
        miss = np.abs(np.hypot(q[..., 0] - centre[:, None, :, 0],
                               q[..., 1] - centre[:, None, :, 1]) - radius[:, None, :])  # fmt: skip
        miss = np.where(heard[..., None] & valid[:, None, :], miss, np.inf)  # (N, S, T)
        best = np.argmin(miss, axis=2)
        rows, sens = np.nonzero(np.take_along_axis(miss, best[..., None], axis=2)[..., 0]
                                < cfg.extent_gate_m)  # fmt: skip
        if rows.size:
            slots = best[rows, sens]
            sums, t_last, step = _add_points(
                sums, t_last, got, q, origin, rows, sens, slots, t, cfg
            )
    fit = solve(sums, origin, cfg)
    drift = _drift(extent, same, got, step, fit.centre_m, cfg)
    # hysteresis: a circle that held goes on holding up to twice the drift
    limit = np.where(extent.fit.holds & same, 2.0, 1.0) * cfg.extent_max_drift_m_s
    holds = fit.holds & (np.hypot(drift[..., 0], drift[..., 1]) < limit)
    motion = None
    if mo is not None:
        echoes = (rows, sens, slots, sp, ranges)
        motion = _moving(mo, same, got, echoes, t, fit, position_m, velocity_m_s, inp, cfg,
                         min_speed_m_s)  # fmt: skip
        holds &= ~motion.moving
    return Extent(
        track_id=readonly(np.where(valid, track_id, -1)),
        origin_m=readonly(origin),
        sums=readonly(sums),
        t_last_s=readonly(t_last),
        drift_m_s=readonly(drift),
        fit=replace(fit, holds=readonly(holds)),
        motion=motion,
        any_held=bool(np.any(holds) or (motion is not None and np.any(motion.holds))),
    )


def _moving(
    mo: Motion, same: np.ndarray, got: np.ndarray, echoes: tuple, t: np.ndarray, fit: Fit,
    position_m: np.ndarray, velocity_m_s: np.ndarray | None, inp: TrackerInput, cfg: object,
    min_speed_m_s: float,
) -> Motion:  # fmt: skip
    """The moving fits after an update: the assigned echoes (rows, sens, slots, sensor poses,
    ranges; poses None without sensors) recorded, and the slots that took echoes solved again,
    first guess and prior the standing circle where it fits (velocity 0), else the filter's
    centre and velocity (``velocity_m_s``; None: zero) with R0."""
    rows, sens, slots, sp, ranges = echoes
    if sp is not None:
        rec, count = record(mo, same, rows, sens, slots, sp, ranges, t)
    else:
        rec = np.where(same[..., None, None], mo.records, np.nan)
        count = np.where(same, mo.count, 0)
    vel = np.zeros_like(position_m) if velocity_m_s is None else velocity_m_s
    f2 = fit.fits[..., None]
    centre = np.where(f2, fit.centre_m, position_m)
    start = (
        centre[..., 0], centre[..., 1],
        np.where(fit.fits, 0.0, vel[..., 0]), np.where(fit.fits, 0.0, vel[..., 1]),
        np.where(fit.fits, fit.radius_m, cfg.obstacle_radius_m),
    )  # fmt: skip
    path_dir = np.asarray(inp.path_dir, dtype=float)
    return update_motion(mo, same, got, rec, count, t, start, path_dir, cfg, min_speed_m_s)


def _add_points(
    sums: np.ndarray, t_last: np.ndarray, got: np.ndarray, q: np.ndarray, origin: np.ndarray,
    rows: np.ndarray, sens: np.ndarray, slots: np.ndarray, t: np.ndarray, cfg: object,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The sums after the assigned echo points (rows, sens, slots) are added; ``got`` (N, T)
    is set where a slot took points. Returns (sums, t_last, step), step the time since each
    slot's previous points [s]."""
    p = q[rows, sens, slots] - origin[rows, slots]
    got[rows, slots] = True
    step = np.nan_to_num(t - t_last)
    fade = np.exp(-step / cfg.extent_memory_s)
    sums = np.where(got[..., None], sums * fade[..., None], sums)
    # the times become relative to this update's: τ - step
    shift_t = sums[..., 10] - step * sums[..., 0]
    shift_tt = sums[..., 11] - 2.0 * step * sums[..., 10] + step * step * sums[..., 0]
    sums[..., 10] = np.where(got, shift_t, sums[..., 10])
    sums[..., 11] = np.where(got, shift_tt, sums[..., 11])
    t_last = np.where(got, t, t_last)
    z = p[:, 0] ** 2 + p[:, 1] ** 2
    terms = np.stack(
        [np.ones_like(z), p[:, 0], p[:, 1], p[:, 0] ** 2, p[:, 0] * p[:, 1],
         p[:, 1] ** 2, p[:, 0] * z, p[:, 1] * z, z, z * z, np.zeros_like(z),
         np.zeros_like(z)], axis=1,
    )  # fmt: skip
    np.add.at(sums, (rows, slots), terms)
    return sums, t_last, step


def _drift(
    extent: Extent, same: np.ndarray, got: np.ndarray, step: np.ndarray, centre: np.ndarray,
    cfg: object,
) -> np.ndarray:  # fmt: skip
    """(N, T, 2) the new drift: where a slot took points, its circle's displacement over the
    time since its previous points, averaged exponentially over ``extent_memory_s`` (the first
    displacement as it is); elsewhere as it was (NaN for a new slot)."""
    prev = np.where(same[..., None], extent.drift_m_s, np.nan)
    old = extent.fit.centre_m
    moved = got & same & (step > 0.0) & np.isfinite(old[..., 0]) & np.isfinite(centre[..., 0])
    d = (centre - old) / np.where(moved, step, 1.0)[..., None]
    alpha = (1.0 - np.exp(-step / cfg.extent_memory_s))[..., None]
    mean = np.where(np.isnan(prev), d, prev + alpha * (d - prev))
    return np.where(moved[..., None], mean, prev)


def with_extent(tracks: Tracks, extent: Extent | None, cfg: object, t_s=None) -> Tracks:
    """The filter's table with the held circles: a standing one's centre, velocity 0 and
    radius, a moving one's centre at ``t_s``, velocity, radius and crossing direction.

    Args:
        tracks: The filter's table of the state.
        extent: The state's fits (None: none yet).
        cfg: The tracker's options.
        t_s: The state's time [s] (a float or (N,)); needed where a moving circle holds.

    Returns:
        The table; its radius is R0 on the slots where no fit holds.
    """
    r0 = assumed_radius(tracks.track_id, cfg.obstacle_radius_m)
    if extent is None or not extent.any_held:
        return replace(tracks, radius_m=r0)
    fit, mo = extent.fit, extent.motion
    mine = extent.track_id == tracks.track_id
    stand = fit.holds & mine  # empty slots never hold
    moves = np.zeros_like(stand)
    if mo is not None:
        t = np.broadcast_to(world_column(t_s), stand.shape)
        moves = mo.holds & mine & ~stand & (t - mo.t_ref_s <= cfg.extent_moving_report_s)
    holds = stand | moves
    if not np.any(holds):
        return replace(tracks, radius_m=r0)
    centre, velocity, radius = fit.centre_m, np.zeros_like(fit.centre_m), fit.radius_m
    direction = np.zeros(holds.shape, dtype=np.int8)
    if np.any(moves):
        m2 = moves[..., None]
        centre = np.where(m2, centre_at(mo, t), centre)
        velocity = np.where(m2, mo.velocity_m_s, velocity)
        radius = np.where(moves, np.clip(mo.radius_m, cfg.extent_min_m, cfg.extent_max_m), radius)
        direction = np.where(moves, mo.direction, direction)
    # a track of the filter's inside a held circle (a duplicate the filter started on the
    # same disc, its own estimate off it) reports that circle too
    rel = tracks.position_m[:, :, None, :] - centre[:, None, :, :]  # (N, k, j, 2)
    inside = holds[:, None, :] & (np.hypot(rel[..., 0], rel[..., 1]) < radius[:, None, :])
    dup = ~holds & (tracks.track_id >= 0) & np.any(inside, axis=2)
    src = np.where(dup, np.argmax(inside, axis=2), np.arange(holds.shape[1])[None, :])
    shown = holds | dup
    h2 = shown[..., None]
    take = lambda a: np.take_along_axis(a, src[..., None] if a.ndim == 3 else src, axis=1)  # noqa: E731
    return replace(
        tracks,
        position_m=readonly(np.where(h2, take(centre), tracks.position_m)),
        velocity_m_s=readonly(np.where(h2, take(velocity), tracks.velocity_m_s)),
        radius_m=readonly(np.where(shown, take(radius), r0)),
        direction=readonly(np.where(shown, take(direction), tracks.direction).astype(np.int8)),
    )
