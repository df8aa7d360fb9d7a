"""Compiled echo steps of the Kalman tracker ("cone"): what one echo does to its track.

The one-echo forms of :func:`mecanav.perception.kalman.update.cone_step` and its helpers: the
linearized range step (after the echo's cone constraint), the locus integration near the
sensor, the births and :func:`mecanav.perception.kalman.lifecycle.start_tracks`. A world's
work arrays are passed as in :mod:`mecanav.perception.kalman.compiled.echoes`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.algebra import (
    beam_cov,
    condition_on_position,
    cone_range,
    correct_scalar,
    echo_frame,
    edge_offset,
    locus_moments_closed,
    quad2,
    rotate_abd,
    truncate_moments,
)
from mecanav.perception.kalman.compiled.constants import (
    ALPHA2,
    CH,
    E2,
    FOLD_SPREAD,
    ITERS,
    LIN_SPREAD,
    LOCUS_R,
    MAN_CHI2,
    MAN_CROSS,
    MAN_POS,
    MAN_VEL,
    MIN_ALPHA,
    SH,
    VALONG2,
    VSTD2,
    R,
)
from mecanav.perception.kalman.compiled.echoes import cone_distance2
from mecanav.perception.kalman.compiled.locus import locus_posterior


@numba.njit(cache=True, _nrt=False)
def _iterated_range(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, k: np.ndarray, it: np.ndarray
) -> None:
    """``_update_range`` of one track (Gauss-Newton iterated range step), in place; ``it``
    (6, 4) scratch: the iterate, the trial and the trial's covariance."""
    r, var = g[5], g[6] * g[6]
    x_i, x_new, P_i = it[0], it[1], it[2:6]
    for j in range(4):
        x_i[j] = x[j]
    ok = True
    for _ in range(int(k[ITERS])):
        h, g0, g1 = cone_range(g, x_i[0], x_i[1], k)
        ok = math.isfinite(h)
        if not ok:
            h, g0, g1 = 0.0, 0.0, 0.0
        innov = r - h - (g0 * (x[0] - x_i[0]) + g1 * (x[1] - x_i[1]))
        for i in range(4):
            x_new[i] = x[i]
            for j in range(4):
                P_i[i, j] = P[i, j]
        correct_scalar(x_new, P_i, g0, g1, innov if ok else 0.0, var)
        if ok:
            for j in range(4):
                x_i[j] = x_new[j]
    for j in range(4):
        x[j] = x_i[j]
    if ok:
        for i in range(4):
            for j in range(4):
                P[i, j] = P_i[i, j]


@numba.njit(cache=True, _nrt=False)
def linear_range_step(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, k: np.ndarray, it: np.ndarray
) -> bool:
    """``_linear_range_step`` of one track, in place; False where the range is undefined
    (``it`` the scratch of :func:`_iterated_range`)."""
    radius, ch, sh = k[R], k[CH], k[SH]
    ux, uy = g[3], g[4]
    rx, ry = x[0] - g[0], x[1] - g[1]
    along = rx * ux + ry * uy
    across = ry * ux - rx * uy
    excess = abs(across) * ch - along * sh - radius
    moved = False
    if excess > 0.0 or excess * excess < k[ALPHA2] * (P[0, 0] + P[1, 1] + k[E2]):
        offset, nx, ny = edge_offset(g, x[0], x[1], k)
        s2 = max(quad2(nx, ny, P), 1e-12)
        if offset - radius > k[MIN_ALPHA] * math.sqrt(s2 + k[E2]):
            innov, var = truncate_moments(s2, -offset, -radius, k, 0.0)
            correct_scalar(x, P, -nx, -ny, innov, var)
            moved = True
    d = max(math.sqrt(rx * rx + ry * ry), 1e-12)
    h, g0, g1 = d - radius, rx / d, ry / d
    if moved or abs(across) * ch > along * sh:
        h, g0, g1 = cone_range(g, x[0], x[1], k)
    if not math.isfinite(h):
        return False
    if k[ITERS] > 1:
        _iterated_range(x, P, g, k, it)
    else:
        correct_scalar(x, P, g0, g1, g[5] - h, g[6] * g[6])
    return True


@numba.njit(cache=True, _nrt=False)
def _track_prior(
    x: np.ndarray, P: np.ndarray, g: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """A track's prior in the echo's frame: (mean a, mean c, Λ_aa, Λ_ac, Λ_cc, spread)."""
    along, across = echo_frame(g, x[0], x[1])
    s00, s01, s11 = rotate_abd(P[0, 0], P[0, 1], P[1, 1], g[3], g[4], True)
    inv_det = 1.0 / max(s00 * s11 - s01 * s01, 1e-30)
    spread = math.sqrt(s00 + s11)
    return along, across, s11 * inv_det, -s01 * inv_det, s00 * inv_det, spread


@numba.njit(cache=True, _nrt=False)
def maneuver(Pt: np.ndarray, k: np.ndarray) -> None:
    """The maneuver's added noise on one track's covariance (4, 4), in place (see
    :func:`mecanav.perception.kalman.update.maneuver`)."""
    q_pos, q_cross, q_vel = k[MAN_POS], k[MAN_CROSS], k[MAN_VEL]
    Pt[0, 0] += q_pos
    Pt[1, 1] += q_pos
    Pt[0, 2] += q_cross
    Pt[2, 0] += q_cross
    Pt[1, 3] += q_cross
    Pt[3, 1] += q_cross
    Pt[2, 2] += q_vel
    Pt[3, 3] += q_vel


@numba.njit(cache=True, _nrt=False)
def update_track(
    own: int,
    G: np.ndarray,
    fired: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    cleared: np.ndarray,
    t: int,
    k: np.ndarray,
    nodes: np.ndarray,
    wk: np.ndarray,
    sil: np.ndarray,
    on: np.ndarray,
    it: np.ndarray,
) -> None:
    """The update half of ``cone_step`` for the echo of sensor ``own`` and track t, in place.

    Far from the sensor or with a tight prior the linearized range step; otherwise (and where
    that step finds no range) the locus integration, the silences folded in for a wide prior
    not yet cleared in this update.
    """
    g = G[own]
    xt, Pt = x[t], P[t]
    if k[MAN_CHI2] < np.inf and cone_distance2(xt, Pt, g, k, nodes, False) > k[MAN_CHI2]:
        maneuver(Pt, k)
    spread_xy = math.sqrt(Pt[0, 0] + Pt[1, 1])
    fold = (not cleared[t]) and spread_xy >= k[FOLD_SPREAD]
    linear = g[5] >= k[LOCUS_R] or spread_xy < k[LIN_SPREAD]
    if linear and linear_range_step(xt, Pt, g, k, it):
        return
    prior = _track_prior(xt, Pt, g)
    m0, m1, c00, c01, c11 = locus_posterior(own, G, fired, prior, fold, k, nodes, wk, sil, on)
    condition_on_position(xt, Pt, m0, m1, c00, c01, c11)
    if fold:
        cleared[t] = True


@numba.njit(cache=True, _nrt=False)
def birth_moments(
    own: int,
    G: np.ndarray,
    fired: np.ndarray,
    k: np.ndarray,
    nodes: np.ndarray,
    wk: np.ndarray,
    sil: np.ndarray,
    on: np.ndarray,
) -> tuple[float, float, float, float, float]:
    """Position moments (m0, m1, c00, c01, c11) of a track born from the echo of ``own``.

    The closed-form locus moments far out; near the sensor the locus integration without a
    prior, with the silences.
    """
    g = G[own]
    along, va, vc = locus_moments_closed(g[5], k)
    if g[5] < k[LOCUS_R]:
        prior = (along, 0.0, 0.0, 0.0, 0.0, np.inf)
        return locus_posterior(own, G, fired, prior, True, k, nodes, wk, sil, on)
    c00, c01, c11 = beam_cov(g[3], g[4], va + g[6] * g[6], vc)
    return g[0] + along * g[3], g[1] + along * g[4], c00, c01, c11


@numba.njit(cache=True, _nrt=False)
def start_track(
    t: int,
    moments: tuple[float, float, float, float, float],
    t_s: float,
    path: np.ndarray,
    tid: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    birth: np.ndarray,
    seen: np.ndarray,
    nread: np.ndarray,
    next_id: np.ndarray,
    k: np.ndarray,
) -> None:
    """``start_tracks`` of one track in slot t at the position moments, at rest."""
    m0, m1, c00, c01, c11 = moments
    tid[t] = next_id[0]
    next_id[0] += 1
    P[t, :, :] = 0.0
    P[t, 0, 0], P[t, 0, 1], P[t, 1, 0], P[t, 1, 1] = c00, c01, c01, c11
    for i in range(2):
        for j in range(2):
            o = path[i] * path[j]
            eye = 1.0 if i == j else 0.0
            P[t, 2 + i, 2 + j] = k[VALONG2] * o + k[VSTD2] * (eye - o)
    x[t, 0], x[t, 1], x[t, 2], x[t, 3] = m0, m1, 0.0, 0.0
    birth[t] = t_s
    seen[t] = t_s
    nread[t] = 1
