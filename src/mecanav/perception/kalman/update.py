"""The echo updates of the Kalman tracker: what an associated echo does to its track.

"cone": a linearized range step (after the echo's own cone constraint) far from the sensor
or for a tight prior, the locus integration near it; births take the locus moments. "centre":
a position correction with the detection centre and its cone covariance.
"""

from __future__ import annotations

import math

import numpy as np

from mecanav.perception.geometry import (
    beam_covariance,
    cone_edge_offset,
    cone_range,
    range_locus_moments,
)
from mecanav.perception.kalman.association import _cone_distance2
from mecanav.perception.kalman.correction import (
    TRUNCATE_MIN_ALPHA,
    condition_on_position,
    correct_position,
    correct_scalar,
    truncate_moments,
)
from mecanav.perception.kalman.frames import (
    from_echo_frame,
    inverse2,
    quad2,
    rotate_cov,
    to_echo_frame,
)
from mecanav.perception.kalman.lifecycle import start_tracks
from mecanav.perception.kalman.locus import locus_moments
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.readings import ReadingRows
from mecanav.perception.kalman.silence import silences
from mecanav.perception.kalman.state import Work, position_cov

MANEUVER_OFF = 1e12
"""``maneuver_chi2`` at (or above) this leaves maneuver detection off."""


def _update_range(
    x: np.ndarray,
    P: np.ndarray,
    pose: np.ndarray,
    axis: np.ndarray,
    r: np.ndarray,
    var: np.ndarray,
    cfg: KalmanOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Iterated extended Kalman correction with cone-model ranges r (k,) of variance var (k,).

    Gauss-Newton iterates x_i: the range is re-linearized at x_i and the correction is
    applied to the prior x with the innovation r - h(x_i) - H (x - x_i).

    Args:
        x: (k, 4) prior states.
        P: (k, 4, 4) prior covariances.
        pose: (k, 3) sensor poses.
        axis: (k, 2) unit sensor axes.
        r: (k,) ranges [m].
        var: (k,) range variances [m²].
        cfg: Settings (``range_iterations``, obstacle radius, cone angle).

    Returns:
        (states, covariances, ok): ``ok`` False where the predicted range is undefined at the
        last iterate; those rows keep the prior covariance.
    """
    x_i, P_i, ok = x, P, np.ones(x.shape[0], dtype=bool)
    for _ in range(cfg.range_iterations):
        h, grad = cone_range(pose, x_i[:, :2], cfg.obstacle_radius_m, cfg.fov_rad, axis=axis)
        ok = np.isfinite(h)
        g = np.nan_to_num(grad)
        innov = r - np.nan_to_num(h) - np.sum(g * (x[:, :2] - x_i[:, :2]), axis=1)
        x_new, P_i = correct_scalar(x, P, g, np.where(ok, innov, 0.0), var)
        x_i = np.where(ok[:, None], x_new, x_i)
    return x_i, np.where(ok[:, None, None], P_i, P), ok


_LINEAR_SPREAD_FRAC = 0.3
"""Near the sensor a prior whose position spread (root of the covariance's trace) is below
this fraction of R_ob takes the linearized range step: over it the range is nearly linear.
Larger values save work but let confident, wrong tracks linearize on the wrong arc."""


_FOLD_SPREAD_FRAC = 0.3
"""Priors at least this wide (in R_ob) take the other sensors' silences into the locus
integration; tighter ones take them as truncations afterwards, which is then as good."""


def _linear_range_step(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, cfg: KalmanOptions
) -> np.ndarray:
    """Echo constraint and extended Kalman range step for states (k,) and reading rows g, in place.

    First the echo's cone constraint (the disc meets the cone: edge offset <= R_ob, softened
    by ``cone_edge_std_m``), imposed by truncation where it is not satisfied by far (tested
    first with the trace of the position covariance, which bounds the variance along any
    direction); then the range r through the cone model, Gauss-Newton iterated when
    ``range_iterations`` > 1: d - R_ob with the radial gradient for centres inside the cone,
    the edge-ray hit of :func:`mecanav.perception.geometry.cone_range` for the others and
    where the truncation moved the state. Rows whose predicted range is undefined are left as
    they are.

    Returns:
        (k,) bool, the rows that took the range step.
    """
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    ch, sh = math.cos(half), math.sin(half)
    pose, axis, r, var_r = g[:, :3], g[:, 3:5], g[:, 5], g[:, 6] ** 2
    ux, uy = g[:, 3], g[:, 4]
    rx, ry = x[:, 0] - g[:, 0], x[:, 1] - g[:, 1]
    along = rx * ux + ry * uy
    across = ry * ux - rx * uy
    excess = np.abs(across) * ch - along * sh - radius
    e2 = cfg.cone_edge_std_m**2
    bound = TRUNCATE_MIN_ALPHA**2 * (P[:, 0, 0] + P[:, 1, 1] + e2)
    maybe = np.flatnonzero((excess > 0.0) | (excess * excess < bound))
    moved = np.zeros(x.shape[0], dtype=bool)
    if maybe.size:
        g_m, x_m, P_m = (np.take(a, maybe, axis=0) for a in (g, x, P))
        offset, normal = cone_edge_offset(g_m[:, :3], x_m[:, :2], cfg.fov_rad, g_m[:, 3:5])
        s2 = np.maximum(quad2(normal, P_m), 1e-12)
        sel = offset - radius > TRUNCATE_MIN_ALPHA * np.sqrt(s2 + e2)
        act = maybe[sel]
        if act.size:
            innov, var = truncate_moments(s2[sel], -offset[sel], -radius, cfg.cone_edge_std_m)
            x[act], P[act] = correct_scalar(
                np.compress(sel, x_m, axis=0),
                np.compress(sel, P_m, axis=0),
                -np.compress(sel, normal, axis=0),
                innov,
                var,
            )
            moved[act] = True
    d = np.maximum(np.sqrt(rx * rx + ry * ry), 1e-12)
    h = d - radius
    grad = np.stack([rx / d, ry / d], axis=1)
    other = np.flatnonzero(moved | (np.abs(across) * ch > along * sh))
    if other.size:
        g_o = np.take(g, other, axis=0)
        h[other], grad[other] = cone_range(
            g_o[:, :3], np.take(x, other, axis=0)[:, :2], radius, cfg.fov_rad, axis=g_o[:, 3:5]
        )
    ok = np.isfinite(h)
    k = np.flatnonzero(ok)
    if cfg.range_iterations > 1:
        x[k], P[k], _ = _update_range(x[k], P[k], pose[k], axis[k], r[k], var_r[k], cfg)
    elif k.size == x.shape[0]:
        x[...], P[...] = correct_scalar(x, P, grad, r - h, var_r)
    elif k.size:
        x[k], P[k] = correct_scalar(
            np.take(x, k, axis=0),
            np.take(P, k, axis=0),
            np.take(grad, k, axis=0),
            r[k] - h[k],
            var_r[k],
        )
    return ok


def maneuver(w: Work, flat: np.ndarray, g: np.ndarray, cfg: KalmanOptions) -> None:
    """Maneuver detection before the echo updates of the tracks ``flat`` (k,), in place.

    Where the squared normalized distance of a track from its echo's locus (the gate's first
    look, with reading rows g) exceeds ``maneuver_chi2``, the process noise of
    ``maneuver_noise_m2_s3`` over ``maneuver_window_s`` is added to its covariance: a
    velocity change larger than the model's noise allows shows as a large innovation, and the
    added position-velocity covariance lets the update correct the velocity.
    """
    d2 = _cone_distance2(np.take(w.xf, flat, axis=0), position_cov(w, flat), g, cfg)
    hit = flat[d2 > cfg.maneuver_chi2]
    if hit.size == 0:
        return
    q_pos, q_cross, q_vel = cfg.maneuver_noise()
    P = w.P16
    for entry, value in ((0, q_pos), (5, q_pos), (2, q_cross), (8, q_cross), (7, q_cross),
                         (13, q_cross), (10, q_vel), (15, q_vel)):  # fmt: skip
        P[hit, entry] += value


def cone_step(
    w: Work,
    rd: ReadingRows,
    echoes: np.ndarray,
    slots: np.ndarray,
    born: np.ndarray,
    born_slots: np.ndarray,
    cfg: KalmanOptions,
) -> None:
    """ "cone": update the tracks ``slots`` with ``echoes``, start tracks from ``born`` echoes.

    Updates. Echoes from beyond ``locus_range_m``, or of a prior tighter than
    :data:`_LINEAR_SPREAD_FRAC` R_ob (over which the range is nearly linear in the position):
    first the echo's cone constraint (the disc meets the cone: edge offset <= R_ob), then an
    extended Kalman step with the cone range. Otherwise, and where the track's disc still
    misses the cone: near the sensor a disc may echo with its centre up to
    fov/2 + asin(R_ob/d) off the axis, the range is strongly nonlinear in the position over
    the prior's spread and a linearization at the prior mean can be far off. The posterior is
    then taken by integration along the locus of centres that echo at that range
    (:func:`locus_moments`), the rest of the state following by Gaussian conditioning
    (:func:`condition_on_position`).

    Births: the moments of the locus without a prior; from beyond ``locus_range_m`` in closed
    form (:func:`mecanav.perception.geometry.range_locus_moments`, near the axis at range +
    R_ob), nearer by the same integration as the updates, in the same call.

    Where a prior is still wide (from :data:`_FOLD_SPREAD_FRAC` R_ob) and for near births, the
    silences of the other sensors fired in the same update enter the integration
    (:func:`silence_likelihood`) rather than being imposed as separate truncations
    afterwards: "on this locus and outside that cone" often singles out one end of an edge
    arc, which a Gaussian truncated along the other cone's edge normal misses. Those tracks
    are marked ``cleared``.
    """
    radius = cfg.obstacle_radius_m
    rows = rd.world[echoes]
    g = np.take(rd.g, echoes, axis=0)
    flat = rows * w.capacity + slots
    if cfg.maneuver_chi2 < MANEUVER_OFF and flat.size:
        maneuver(w, flat, g, cfg)
    r = g[:, 5]
    spread_xy = np.sqrt(w.P16[flat, 0] + w.P16[flat, 5])
    linear = (r >= cfg.locus_range_m) | (spread_xy < _LINEAR_SPREAD_FRAC * radius)
    cleared = w.cleared.reshape(-1)
    fold = ~cleared[flat] & (spread_xy >= _FOLD_SPREAD_FRAC * radius)
    # The tracks are gathered and scattered back per step (linear, then by the locus), the
    # locus step reading what the linear one left.
    near = np.flatnonzero(~linear)
    if near.size < linear.size:
        far = np.flatnonzero(linear) if near.size else np.arange(linear.size)
        x_f, P_f = w.gather(flat[far])
        ok = _linear_range_step(x_f, P_f, np.take(g, far, axis=0) if near.size else g, cfg)
        w.xf[flat[far]], w.Pf[flat[far]] = x_f, P_f
        near = np.concatenate([near, far[~ok]])
    born_rows = rd.world[born]
    near_b, along_b = born[:0], np.zeros(0)
    if born.size:
        g_b = np.take(rd.g, born, axis=0)
        r_b, std_b = g_b[:, 5], g_b[:, 6]
        along_b, var_along_b, var_across_b, _ = range_locus_moments(r_b, radius, cfg.fov_rad)
        mean_b = g_b[:, 0:2] + along_b[:, None] * g_b[:, 3:5]
        cov_b = beam_covariance(None, var_along_b + std_b**2, var_across_b, g_b[:, 3:5])
        near_b = np.flatnonzero(r_b < cfg.locus_range_m)
    if near.size or near_b.size:
        born_flat = born_rows[near_b] * w.capacity + born_slots[near_b]
        mean_nb, cov_nb = _locus_step(
            w, rd, echoes[near], flat[near], fold[near], born[near_b], born_flat,
            along_b[near_b], cfg,
        )  # fmt: skip
        if near_b.size:
            mean_b[near_b], cov_b[near_b] = mean_nb, cov_nb
    w.last_seen_s.reshape(-1)[flat] = rd.time_of(flat // w.capacity)
    w.n_readings.reshape(-1)[flat] += 1
    if born.size:
        start_tracks(w, rd, born_rows, born_slots, mean_b, cov_b, cfg)


def _locus_step(
    w: Work,
    rd: ReadingRows,
    echoes: np.ndarray,
    flat: np.ndarray,
    fold: np.ndarray,
    born: np.ndarray,
    born_flat: np.ndarray,
    along_b: np.ndarray,
    cfg: KalmanOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """The locus integration of :func:`cone_step`, for updates and near births in one call.

    Updates the tracks at flat indices ``flat`` (k,) with ``echoes`` (k,) in place (the
    silences folded in where ``fold``), and marks them and the births' slots ``born_flat``
    ``cleared`` as the docstring of :func:`cone_step` says.

    Args:
        w: The update's work arrays.
        rd: The update's reading rows.
        echoes: (k,) echoes that update tracks by the locus.
        flat: (k,) flat slot indices of their tracks.
        fold: (k,) whether the other sensors' silences enter the integration.
        born: (b,) echoes of near births.
        born_flat: (b,) flat slot indices the births go to.
        along_b: (b,) the births' closed-form locus mean along the axis [m] (the prior mean).
        cfg: Settings.

    Returns:
        The births' position means (b, 2) and covariances (b, 2, 2).
    """
    g_n = np.take(rd.g, echoes, axis=0)
    x_n, P_n = w.gather(flat)
    along, across = to_echo_frame(g_n, x_n)
    P_s = rotate_cov(P_n, g_n[:, 3], g_n[:, 4], inverse=True)
    k_u = echoes.size
    l_echoes = np.concatenate([echoes, born])
    mean_prior = np.zeros((k_u + born.size, 2))
    mean_prior[:k_u, 0], mean_prior[:k_u, 1] = along, across
    if born.size:
        mean_prior[k_u:, 0] = along_b
    precision = np.concatenate([inverse2(P_s), np.zeros((born.size, 3))])
    spread = np.concatenate([np.sqrt(P_s[:, 0, 0] + P_s[:, 1, 1]), np.full(born.size, np.inf)])
    l_fold = np.concatenate([fold, np.ones(born.size, dtype=bool)])
    silent = silences(rd, l_echoes, mean_prior, spread, l_fold, cfg)
    l_g = np.take(rd.g, l_echoes, axis=0)
    mean_s, cov_s = locus_moments(l_g[:, 5], l_g[:, 6], mean_prior, precision, cfg, silent)
    mean, cov = from_echo_frame(l_g, mean_s, cov_s)
    w.xf[flat], w.Pf[flat] = condition_on_position(x_n, P_n, mean[:k_u], cov[:k_u])
    cleared = w.cleared.reshape(-1)
    cleared[flat[fold]] = True
    cleared[born_flat] = True
    return mean[k_u:], cov[k_u:]


def centre_step(
    w: Work,
    rd: ReadingRows,
    echoes: np.ndarray,
    slots: np.ndarray,
    born: np.ndarray,
    born_slots: np.ndarray,
    cfg: KalmanOptions,
) -> None:
    """ "centre": update the tracks ``slots`` with the detection centres of ``echoes``, start
    tracks from ``born`` echoes."""
    rows = rd.world[echoes]
    g = rd.g[echoes]
    flat = rows * w.capacity + slots
    x, P = w.gather(flat)
    w.xf[flat], w.Pf[flat] = correct_position(x, P, rd.centre(g), rd.cov(g))
    w.last_seen_s[rows, slots] = rd.time_of(rows)
    w.n_readings[rows, slots] += 1
    g_b = rd.g[born]
    start_tracks(w, rd, rd.world[born], born_slots, rd.centre(g_b), rd.cov(g_b), cfg)
