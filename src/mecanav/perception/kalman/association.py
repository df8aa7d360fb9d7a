"""Association of echoes with tracks: the gate distances of both measurement models.

"centre": the Mahalanobis distance of the track to the detection centre (on the axis at
range + R_ob, with its cone covariance). "cone": the distance of the track from the locus of
disc centres that echo at that range, over its standard deviation across the locus; where
that misses, a second look at the prior's Mahalanobis distance to the locus' nodes.
"""

from __future__ import annotations

import math

import numpy as np

from mecanav.perception.geometry import range_locus_distance
from mecanav.perception.kalman.frames import inverse2, nonzero2, rotate_abd, to_echo_frame
from mecanav.perception.kalman.locus import locus_nodes
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.readings import ReadingRows
from mecanav.perception.kalman.state import Work, position_cov


def _centre_distance2(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(k,) squared Mahalanobis distance of tracks (x, P) to detection centres z (cov R)."""
    dx, dy = z[:, 0] - x[:, 0], z[:, 1] - x[:, 1]
    a, b, d = P[:, 0, 0] + R[:, 0, 0], P[:, 0, 1] + R[:, 0, 1], P[:, 1, 1] + R[:, 1, 1]
    return (d * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / (a * d - b * b)


def locus_offset(
    along: np.ndarray, across: np.ndarray, ranges: np.ndarray, radius: float, fov_rad: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance of points from the locus of centres that echo at a range, and its direction.

    As :func:`mecanav.perception.geometry.range_locus_distance` (same distance, same nearest
    point), but the direction returned is that of the point's offset from its nearest locus
    point. Where that point lies within an arc's span the two agree (the offset is along the
    arc's normal); beyond an arc's end (a centre off the cone's side, past the edge arc) the
    locus' normal there can be across the offset, and a variance taken along it is not the
    offset's.

    Args:
        along: (k,) point coordinates along the sensor axis [m].
        across: (k,) point coordinates across the axis (left +) [m].
        ranges: (k,) ranges r [m].
        radius: Disc radius R [m].
        fov_rad: Full cone angle [rad].

    Returns:
        (distance (k,) [m], unit direction (u_along, u_across) (k,) each).
    """
    half = 0.5 * fov_rad
    ch, sh = math.cos(half), math.sin(half)
    y, x = np.abs(across), along
    dist_c = np.maximum(np.sqrt(x * x + y * y), 1e-12)
    within = y * ch <= x * sh
    in_x = np.where(within, x / dist_c, ch)
    in_y = np.where(within, y / dist_c, sh)
    rho = ranges + radius
    ix, iy = x - rho * in_x, y - rho * in_y
    d_in = np.sqrt(ix * ix + iy * iy)
    vx, vy = x - ranges * ch, y - ranges * sh
    a1, a2 = vx * ch + vy * sh, vy * ch - vx * sh
    norm_v = np.maximum(np.sqrt(a1 * a1 + a2 * a2), 1e-12)
    span = (a1 >= 0.0) & (a2 >= 0.0)
    head_on = ~span & (a2 < 0.0) & (a1 > a2)
    b1 = np.where(span, a1 / norm_v, head_on.astype(float))
    b2 = np.where(span, a2 / norm_v, (~head_on & ~span).astype(float))
    ex, ey = a1 - radius * b1, a2 - radius * b2
    d_edge = np.sqrt(ex * ex + ey * ey)
    edge = d_edge < d_in
    dist = np.where(edge, d_edge, d_in)
    safe = np.maximum(dist, 1e-12)
    side = np.copysign(1.0, across)
    # Normals (within a span, or on the locus), then the offsets' directions past an end.
    u_a = np.where(edge, b1 * ch - b2 * sh, in_x)
    u_c = np.copysign(np.where(edge, b1 * sh + b2 * ch, in_y), across)
    past_edge = edge & ~span & (d_edge >= 1e-12)
    past_in = ~edge & ~within & (d_in >= 1e-12)
    u_a = np.where(past_edge, (ex * ch - ey * sh) / safe, np.where(past_in, ix / safe, u_a))
    u_c = np.where(
        past_edge, side * (ex * sh + ey * ch) / safe, np.where(past_in, side * iy / safe, u_c)
    )
    return dist, u_a, u_c


def _cone_distance2(
    x: np.ndarray,
    cov: tuple[np.ndarray, np.ndarray, np.ndarray],
    g: np.ndarray,
    cfg: KalmanOptions,
    second_look: bool = False,
) -> np.ndarray:
    """(k,) squared normalized distance of tracks to the echoes of reading rows g.

    The tracks are given by their states x (k, >= 2) (only the position is read) and the
    entries (P_xx, P_xy, P_yy) (k,) each of their position covariances. The distance of the
    track's centre from the locus of centres that echo at r
    (:func:`mecanav.perception.geometry.range_locus_distance`) over its standard deviation
    along the locus' normal there, or with ``gate_along_offset`` along the offset from the
    nearest locus point (:func:`locus_offset`), range noise included: inside the cone the
    range innovation of d - R_ob over its standard deviation. Past an arc's end the offset is
    not along the normal, and the normal's variance (of a prior wide across the beam, say)
    passes a centre far behind or ahead of the locus along the beam. With ``second_look``, where that exceeds
    ``gate_chi2`` although the locus comes within reach of the prior (distance² /
    (λ_max + σ_r²) within the gate, λ_max the largest variance of the position), the smallest
    Mahalanobis distance of the locus' nodes is taken instead: a prior elongated across the
    beam may meet the locus far from its Euclidean-nearest point, on an edge arc.
    """
    # In place (out=, +=, *=) where the operands allow it: one (k,) temporary at a time
    # for every echo-track pair.
    radius = cfg.obstacle_radius_m
    along, across = to_echo_frame(g, x)
    ux, uy, r, var_r = g[:, 3], g[:, 4], g[:, 5], g[:, 6] ** 2
    locus = locus_offset if cfg.gate_along_offset else range_locus_distance
    dist, n_a, n_c = locus(along, across, r, radius, cfg.fov_rad)
    a, b, d = cov
    # wx, wy = n_a ux - n_c uy, n_a uy + n_c ux; var_n = wx² a + 2 wx wy b + wy² d.
    wx = n_a * ux
    wx -= n_c * uy
    wy = np.multiply(n_a, uy, out=n_a)
    wy += np.multiply(n_c, ux, out=n_c)
    var_n = wx * wx
    var_n *= a
    t = np.multiply(2.0, wx, out=wx)
    t *= wy
    t *= b
    var_n += t
    wy *= wy
    wy *= d
    var_n += wy
    var_n += var_r
    d2 = dist * dist
    d2 /= var_n
    if not second_look:
        return d2
    lam_max = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    retry = np.flatnonzero((d2 > cfg.gate_chi2) & (dist**2 <= cfg.gate_chi2 * (lam_max + var_r)))
    if retry.size:
        P_s = rotate_abd(a[retry], b[retry], d[retry], ux[retry], uy[retry], inverse=True)
        P_s[:, 0, 0] += var_r[retry]
        P_s[:, 1, 1] += var_r[retry]
        lam = inverse2(P_s)
        pa, pc = locus_nodes(cfg).points(r[retry], radius)
        dx, dy = pa - along[retry, None], pc - across[retry, None]
        m2 = lam[:, 0:1] * dx * dx + 2.0 * lam[:, 1:2] * dx * dy + lam[:, 2:3] * dy * dy
        d2[retry] = np.minimum(d2[retry], np.min(m2, axis=1))
    return d2


_PAIR_BLOCK = 8192
"""Echo-track pairs :func:`associate` measures at a time (bounds its temporaries)."""


def associate(
    w: Work, rd: ReadingRows, echoes: np.ndarray, cfg: KalmanOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest track in its world for each echo of ``echoes`` (k,), by the model's distance.

    "cone": :func:`_cone_distance2`, its second look only for echoes that no track passed at
    first; the pairs are measured in blocks of :data:`_PAIR_BLOCK`.

    Returns:
        (slot (k,) int, associated (k,) bool): the chosen slot and whether it lies in the gate.
    """
    if echoes.size == 0:
        return echoes.copy(), np.zeros(0, dtype=bool)
    worlds = rd.world[echoes]
    cap, n_e = w.capacity, echoes.size
    i, t = nonzero2(np.take(w.track_id, worlds, axis=0) >= 0)
    flat = worlds[i] * cap + t
    cone = cfg.measurement_model == "cone"
    # Distances slot-major (T, k): the reductions over the slots run along whole rows.
    d2 = np.full((cap, n_e), np.inf)
    if flat.size:
        pair_echo = echoes[i]
        d2f, pair = d2.reshape(-1), t * n_e + i
        if cone:
            for lo in range(0, flat.size, _PAIR_BLOCK):
                b = slice(lo, lo + _PAIR_BLOCK)
                fb = flat[b]
                d2f[pair[b]] = _cone_distance2(
                    np.take(w.xf, fb, axis=0),
                    position_cov(w, fb),
                    np.take(rd.g, pair_echo[b], axis=0),
                    cfg,
                )
            missed = np.min(d2, axis=0) > cfg.gate_chi2
            again = np.flatnonzero(missed[i])
            if again.size:
                fa = flat[again]
                d2f[pair[again]] = _cone_distance2(
                    np.take(w.xf, fa, axis=0),
                    position_cov(w, fa),
                    np.take(rd.g, pair_echo[again], axis=0),
                    cfg,
                    second_look=True,
                )
        else:
            x, P = w.gather(flat)
            g = np.take(rd.g, pair_echo, axis=0)
            d2f[pair] = _centre_distance2(x, P, rd.centre(g), rd.cov(g))
    slot = np.argmin(d2, axis=0)
    return slot, np.take(d2.reshape(-1), slot * n_e + np.arange(n_e)) <= cfg.gate_chi2


def gate_check(
    w: Work, rd: ReadingRows, echoes: np.ndarray, slots: np.ndarray, cfg: KalmanOptions
) -> np.ndarray:
    """(k,) bool: ``echoes`` still pass the gate of the tracks ``slots`` of their worlds."""
    flat = rd.world[echoes] * w.capacity + slots
    valid = np.take(w.track_id, flat) >= 0
    g = np.take(rd.g, echoes, axis=0)
    if cfg.measurement_model == "cone":
        x = np.take(w.xf, flat, axis=0)
        d2 = _cone_distance2(x, position_cov(w, flat), g, cfg, second_look=True)
    else:
        x, P = w.gather(flat)
        d2 = _centre_distance2(x, P, rd.centre(g), rd.cov(g))
    return valid & (d2 <= cfg.gate_chi2)
