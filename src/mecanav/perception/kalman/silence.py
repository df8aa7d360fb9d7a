"""Negative information: what the silence of a fired sensor says about the tracks.

A fired sensor without an echo, or with an echo farther than a track's predicted range by
a margin, says the track's disc is outside its cone, unless the sensor missed it or the disc
is nearer than the shortest range. It enters either as a likelihood inside the locus
integration (:func:`silence_likelihood`) or as a truncation of the track's Gaussian along the
cone edge's normal (:func:`clear_cones`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.perception.geometry import cone_edge_offset
from mecanav.perception.kalman.correction import (
    TRUNCATE_MIN_ALPHA,
    correct_scalar,
    truncate_moments,
)
from mecanav.perception.kalman.frames import nonzero2, quad2
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.readings import ReadingRows
from mecanav.perception.kalman.state import Work, position_cov


@dataclass(frozen=True)
class Silences:
    """Silent cones of other sensors near some locus rows, in each row's sensor frame.

    For k rows and S' other sensors: ``apex`` (k, S', 2) and ``axis`` (k, S', 2) of each other
    sensor in the frame of the row's echoing sensor, ``limit`` (k, S') the range within which
    its silence clears a disc, and ``active`` (k, S') bool, where it fired and its cone comes
    near the row's prior.
    """

    apex: np.ndarray
    axis: np.ndarray
    limit: np.ndarray
    active: np.ndarray


def silence_likelihood(
    silent: Silences, along: np.ndarray, across: np.ndarray, cfg: KalmanOptions
) -> np.ndarray:
    """(k, m) probability that the other sensors stay silent for discs at the nodes (k, m).

    A disc in front of a sensor, beyond ``range_min_m`` and nearer than its clear limit,
    meets its cone with probability Φ((R_ob - o) / ``cone_edge_std_m``), o the offset from the
    cone's edge line (:func:`mecanav.perception.geometry.cone_edge_offset`), Φ taken as the
    logistic 1 / (1 + exp(-1.702 z)) (within 0.01 of the normal distribution); a disc that
    meets it stays silent with probability ``miss_prob``. Evaluated for the active (row,
    sensor) pairs only and multiplied up per row.
    """
    # Products of the factors per row by reduceat, into the preallocated output.
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    out = np.ones(along.shape)
    pi, pj = nonzero2(silent.active)
    if pi.size == 0:
        return out
    apex, axis = silent.apex[pi, pj], silent.axis[pi, pj]
    rx = np.take(along, pi, axis=0) - apex[:, 0:1]
    ry = np.take(across, pi, axis=0) - apex[:, 1:2]
    ux, uy = axis[:, 0:1], axis[:, 1:2]
    s_along = rx * ux + ry * uy
    offset = np.abs(ry * ux - rx * uy) * math.cos(half) - s_along * math.sin(half)
    d2 = rx * rx + ry * ry
    near = np.maximum(silent.limit[pi, pj] + radius, 0.0)[:, None]
    seen = (s_along > 0.0) & (d2 > (radius + cfg.range_min_m) ** 2) & (d2 < near * near)
    meet = 1.0 / (1.0 + np.exp((1.702 / cfg.cone_edge_std_m) * (offset - radius)))
    factor = 1.0 - (1.0 - cfg.miss_prob) * (meet * seen)
    # Pairs come row by row: multiply each row's factors together.
    first = np.empty(pi.size, dtype=bool)
    first[0] = True
    np.not_equal(pi[1:], pi[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    out[pi[starts]] = np.multiply.reduceat(factor, starts, axis=0)
    return out


def silences(
    rd: ReadingRows,
    echoes: np.ndarray,
    mean_s: np.ndarray,
    spread_m: np.ndarray,
    fold: np.ndarray,
    cfg: KalmanOptions,
) -> Silences | None:
    """The other fired sensors whose silence may matter on the loci of ``echoes`` (k,).

    Only for the echoes where ``fold`` (k,). The edge offset, the coordinate along the axis
    and the distance of another sensor change by at most the distance moved, so a cone
    cannot matter if its tests (:func:`silence_likelihood`) fail by more than the reach at
    two points: the middle of the locus (r + R_ob on the axis), every locus point lying within
    D = sqrt(r² + ρ² - 2 r ρ cos(fov/2)) + R_ob of it (ρ = r + R_ob); and the prior mean
    (sensor frame, ``mean_s`` (k, 2)), every node of weight above e^-12 lying within
    sqrt(24) ``spread_m`` (k,) of it (``spread_m`` inf without a prior). The soft edge counts
    up to 5 ``cone_edge_std_m`` beyond R_ob.
    """
    # The activity mask is narrowed in place (&=) test by test.
    if rd.n_fired < 2:
        return None
    worlds = rd.world[echoes]
    gx, gy, gux, guy, limit = (rd.column(c, slice(None), worlds) for c in (0, 1, 3, 4, 7))
    own = np.take(rd.g, echoes, axis=0)
    ux, uy = own[:, 3], own[:, 4]
    # Other apexes and axes (S_f, k) in the echo's sensor frame.
    rx, ry = gx - own[:, 0], gy - own[:, 1]
    apex_a, apex_c = rx * ux + ry * uy, ry * ux - rx * uy
    axis_a, axis_c = gux * ux + guy * uy, guy * ux - gux * uy
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    r = own[:, 5]
    rho = r + radius
    locus_reach = np.sqrt(np.maximum(r * r + rho * rho - 2.0 * r * rho * math.cos(half), 0.0))
    others = np.arange(rd.n_fired)[:, None] != rd.sensor[echoes]
    active = np.take(rd.fired, worlds, axis=1) & others
    for centre, reach in (
        (np.stack([rho, np.zeros_like(r)], axis=1), locus_reach + radius),
        (mean_s, math.sqrt(24.0) * spread_m),
    ):
        dx, dy = centre[:, 0] - apex_a, centre[:, 1] - apex_c
        s_along = dx * axis_a + dy * axis_c
        offset = np.abs(dy * axis_a - dx * axis_c) * math.cos(half)
        offset -= s_along * math.sin(half)
        dist = np.sqrt(dx * dx + dy * dy)
        active &= (
            (offset - reach < radius + 5.0 * cfg.cone_edge_std_m)
            & (s_along + reach > 0.0)
            & (dist - reach - radius < limit)
            & (dist + reach > radius + cfg.range_min_m)
        )
    active &= fold
    if not np.any(active):
        return None
    apex = np.stack([apex_a.T, apex_c.T], axis=-1)
    axis = np.stack([axis_a.T, axis_c.T], axis=-1)
    return Silences(apex, axis, limit.T, np.swapaxes(active, 0, 1))


def clear_cones(w: Work, rd: ReadingRows, touched: np.ndarray, cfg: KalmanOptions) -> None:
    """Negative information: tracks a fired cone did not echo lie outside it (in place).

    Every valid track in front of a fired sensor and nearer than its echo by max(5 σ_r, R_ob)
    (or than ``range_max_m`` without one), beyond ``range_min_m``, is truncated to "edge
    offset >= R_ob", a bound softened by ``cone_edge_std_m``, unless that sensor's echo
    updated or started it (``touched`` (S_f, N, T)) or an echo update already accounted for
    its silences (``cleared``). All (sensor, track) pairs are tested and their truncations
    computed at once (:func:`_cone_constrains`, :func:`truncate_moments`); a track with
    several such cones takes them in turn, lowest sensor first, as linear measurements of the
    offset. The tracks with such cones are gathered once, updated in that flat form and
    scattered back.
    """
    flat = np.flatnonzero(w.track_id >= 0)
    if flat.size == 0:
        return
    rows = flat // w.capacity
    skip = np.take(touched.reshape(touched.shape[0], -1), flat, axis=1) | np.take(w.cleared, flat)
    eligible = np.take(rd.fired, rows, axis=1) & ~skip
    pos, cov = np.take(w.xf, flat, axis=0), position_cov(w, flat)
    sens, m = [], []
    for lo in range(0, flat.size, _TRACK_BLOCK):
        b = slice(lo, lo + _TRACK_BLOCK)
        si, ti = _cone_constrains(
            pos[b], tuple(c[b] for c in cov), rd, rows[b], eligible[:, b], cfg
        )
        sens.append(si)
        m.append(ti + lo)
    sens, m = np.concatenate(sens), np.concatenate(m)
    if m.size == 0:
        return
    g = rd.rows(sens, rows[m])
    # Only the tracks some cone constrains are gathered; m becomes the index among them.
    hit = np.zeros(flat.size, dtype=bool)
    hit[m] = True
    flat = flat[hit]
    m = (np.cumsum(hit) - 1)[m]
    x, P = w.gather(flat)
    # Pseudo-measurements of all pairs from the prior; in rounds (a track's pairs lowest sensor
    # first) they correct the state as linear measurements, the innovation of a later one
    # reduced by what the earlier ones moved the state along its normal. The pairs come
    # sensor-major within blocks of tracks: a track's pairs are in sensor order either way.
    prior = np.take(x, m, axis=0)[:, :2]
    offset, normal = cone_edge_offset(g[:, :3], prior, cfg.fov_rad, g[:, 3:5])
    s2 = np.maximum(quad2(normal, np.take(P, m, axis=0)), 1e-12)
    innov, var = truncate_moments(
        s2, offset, cfg.obstacle_radius_m, cfg.cone_edge_std_m, cfg.miss_prob
    )
    while m.size:
        order = np.argsort(m, kind="stable")
        m, normal, innov, var, prior = (
            m[order],
            np.take(normal, order, axis=0),
            innov[order],
            var[order],
            np.take(prior, order, axis=0),
        )
        first = np.ones(m.size, dtype=bool)
        first[1:] = m[1:] != m[:-1]
        mm = m[first]
        x_m, P_m = np.take(x, mm, axis=0), np.take(P, mm, axis=0)
        moved = x_m[:, :2] - np.compress(first, prior, axis=0)
        nf = np.compress(first, normal, axis=0)
        inn = innov[first] - (nf[:, 0] * moved[:, 0] + nf[:, 1] * moved[:, 1])
        x[mm], P[mm] = correct_scalar(x_m, P_m, nf, inn, var[first])
        rest = ~first
        m, innov, var = m[rest], innov[rest], var[rest]
        normal, prior = np.compress(rest, normal, axis=0), np.compress(rest, prior, axis=0)
    w.xf[flat], w.Pf[flat] = x, P


_TRACK_BLOCK = 4096
"""Tracks :func:`clear_cones` tests against all fired cones at a time (bounds the
temporaries)."""


def _cone_constrains(
    x: np.ndarray,
    cov: tuple[np.ndarray, np.ndarray, np.ndarray],
    rd: ReadingRows,
    rows: np.ndarray,
    eligible: np.ndarray,
    cfg: KalmanOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """(sensor, track) pairs whose silent cone constrains tracks (k,), sensor-major.

    The tracks are given by their states x (k, >= 2) (only the position is read), the entries
    (P_xx, P_xy, P_yy) (k,) each of their position covariances and their worlds ``rows``
    (k,). Among the ``eligible`` (S_f, k) pairs: the track's disc lies in front of the sensor,
    beyond ``range_min_m`` and nearer than the clear limit, and close enough to the cone that
    the constraint "edge offset >= R_ob" is not satisfied by far (:data:`TRUNCATE_MIN_ALPHA`).
    The cheap tests, with the largest position variance for the variance along the edge
    normal, come first; the exact one on what passes them.

    Returns:
        (sensor indices, track indices) of the pairs, ordered by sensor.
    """
    # In place (out=, -=, &=) on the (S_f, k) temporaries: they span every fired cone
    # and every track of a block.
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    ch, sh = math.cos(half), math.sin(half)
    every = slice(None)
    ux, uy = rd.column(3, every, rows), rd.column(4, every, rows)
    rx = np.subtract(x[:, 0], rd.column(0, every, rows))
    ry = np.subtract(x[:, 1], rd.column(1, every, rows))
    along = rx * ux
    along += ry * uy
    across = ry * ux
    across -= rx * uy
    excess = np.abs(across) * ch
    excess -= along * sh
    excess -= radius
    a, b, d = cov
    lam_max = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    alpha2 = TRUNCATE_MIN_ALPHA**2
    gap2 = np.multiply(rx, rx, out=rx)
    gap2 += np.multiply(ry, ry, out=ry)
    near = rd.column(7, every, rows)
    near += radius
    np.maximum(near, 0.0, out=near)
    cand = eligible & (along > 0.0) & (gap2 > (radius + cfg.range_min_m) ** 2)
    cand &= gap2 < np.multiply(near, near, out=near)
    cand &= (excess < 0.0) | (excess * excess < alpha2 * (lam_max + cfg.cone_edge_std_m**2))
    si, ti = nonzero2(cand)
    # Exact: the variance along the outward normal of the edge on the track's side.
    ij = si * cand.shape[1] + ti
    u_x, u_y = np.take(ux, ij), np.take(uy, ij)
    side = np.copysign(ch, np.take(across, ij))
    nx = -sh * u_x - side * u_y
    ny = -sh * u_y + side * u_x
    s2 = nx * nx * a[ti] + 2.0 * nx * ny * b[ti] + ny * ny * d[ti]
    e = np.take(excess, ij)
    keep = (e < 0.0) | (e * e < alpha2 * (s2 + cfg.cone_edge_std_m**2))
    return si[keep], ti[keep]
