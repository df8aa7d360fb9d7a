"""Compiled association, births and re-acquisition of the Kalman tracker, one world at a time.

The one-world forms of :mod:`mecanav.perception.kalman.association` and of the birth logic of
:mod:`mecanav.perception.kalman.lifecycle` ("cone" model). A world's tracks are its slices of
the update's arrays: ids ``tid`` (T,), states ``x`` (T, 4), covariances ``P`` (T, 4, 4), last
seen times ``seen`` (T,); a reading row ``g`` (9,) is the echo's sensor row.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.algebra import (
    beam_cov,
    echo_frame,
    locus_distance,
    locus_moments_closed,
    locus_offset,
    rotate_abd,
)
from mecanav.perception.kalman.compiled.constants import (
    A_0,
    A_R,
    A_RHO,
    BIRTH_R,
    C_0,
    C_R,
    C_RHO,
    CROWD,
    GATE,
    GATE_OFFSET,
    R,
)

NOTHING, BORN, AGAIN = 0, 1, 2
"""What an unassociated echo does (:func:`birth_slot`)."""


@numba.njit(cache=True, _nrt=False)
def cone_distance2(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, k: np.ndarray, nodes: np.ndarray, second: bool
) -> float:
    """``_cone_distance2`` of one track and one echo (``second``: with the second look)."""
    a, b, d = P[0, 0], P[0, 1], P[1, 1]
    along, across = echo_frame(g, x[0], x[1])
    ux, uy, r, var_r = g[3], g[4], g[5], g[6] * g[6]
    if k[GATE_OFFSET] > 0.0:
        dist, n_a, n_c = locus_offset(along, across, r, k)
    else:
        dist, n_a, n_c = locus_distance(along, across, r, k)
    wx = n_a * ux - n_c * uy
    wy = n_a * uy + n_c * ux
    var_n = wx * wx * a + 2.0 * wx * wy * b + wy * wy * d + var_r
    d2 = dist * dist / var_n
    if not second:
        return d2
    gate = k[GATE]
    lam_max = 0.5 * (a + d) + math.sqrt(0.25 * ((a - d) * (a - d)) + b * b)
    if not (d2 > gate and dist * dist <= gate * (lam_max + var_r)):
        return d2
    s00, s01, s11 = rotate_abd(a, b, d, ux, uy, True)
    s00 += var_r
    s11 += var_r
    inv_det = 1.0 / max(s00 * s11 - s01 * s01, 1e-30)
    l0, l1, l2 = s11 * inv_det, -s01 * inv_det, s00 * inv_det
    rho = r + k[R]
    best = np.inf
    for j in range(nodes.shape[1]):
        pa = rho * nodes[A_RHO, j] + r * nodes[A_R, j] + nodes[A_0, j]
        pc = rho * nodes[C_RHO, j] + r * nodes[C_R, j] + nodes[C_0, j]
        dx, dy = pa - along, pc - across
        best = min(best, l0 * dx * dx + 2.0 * l1 * dx * dy + l2 * dy * dy)
    return min(d2, best)


@numba.njit(cache=True, _nrt=False)
def associate(
    g: np.ndarray,
    tid: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    k: np.ndarray,
    nodes: np.ndarray,
    d2: np.ndarray,
) -> tuple[int, bool]:
    """``associate`` of one echo: (nearest slot, within the gate); ``d2`` (T,) is scratch."""
    cap = tid.shape[0]
    lowest = np.inf
    for t in range(cap):
        d2[t] = cone_distance2(x[t], P[t], g, k, nodes, False) if tid[t] >= 0 else np.inf
        lowest = min(lowest, d2[t])
    if lowest > k[GATE]:
        for t in range(cap):
            if tid[t] >= 0:
                d2[t] = cone_distance2(x[t], P[t], g, k, nodes, True)
    slot = 0
    for t in range(1, cap):
        if d2[t] < d2[slot]:
            slot = t
    return slot, d2[slot] <= k[GATE]


@numba.njit(cache=True, _nrt=False)
def gate_check(
    g: np.ndarray, slot: int, tid: np.ndarray, x: np.ndarray, P: np.ndarray, k, nodes
) -> bool:
    """``gate_check`` of one echo on the track it chose."""
    if tid[slot] < 0:
        return False
    return cone_distance2(x[slot], P[slot], g, k, nodes, True) <= k[GATE]


@numba.njit(cache=True, _nrt=False)
def birth_slot(
    g: np.ndarray,
    t_s: float,
    tid: np.ndarray,
    x: np.ndarray,
    seen: np.ndarray,
    k: np.ndarray,
) -> tuple[int, int]:
    """``birth_slots`` of one unassociated echo: (NOTHING | BORN | AGAIN, slot).

    Near a recently seen track (within ``birth_radius_m`` of the locus) nothing; near only
    coasting tracks, the nearest of them is re-acquired; else a track starts in the free or
    stalest slot, if one was not seen at ``t_s``.
    """
    cap = tid.shape[0]
    fresh = False
    coasting, gap_best = -1, np.inf
    for t in range(cap):
        if tid[t] < 0:
            continue
        along, across = echo_frame(g, x[t, 0], x[t, 1])
        gap = locus_distance(along, across, g[5], k)[0]
        if gap < k[BIRTH_R]:
            if t_s - seen[t] <= k[CROWD]:
                fresh = True
            elif gap < gap_best:
                coasting, gap_best = t, gap
    if fresh:
        return NOTHING, 0
    if coasting >= 0:
        return AGAIN, coasting
    slot, score = 0, np.inf
    for t in range(cap):
        s = seen[t] if tid[t] >= 0 else -np.inf
        if s < score:
            slot, score = t, s
    if score < t_s:
        return BORN, slot
    return NOTHING, 0


@numba.njit(cache=True, _nrt=False)
def reacquire(g: np.ndarray, P: np.ndarray, k: np.ndarray) -> None:
    """``reacquire`` of one coasting track's covariance P (4, 4), in place."""
    _, va, vc = locus_moments_closed(g[5], k)
    c00, c01, c11 = beam_cov(g[3], g[4], va + g[6] * g[6], vc)
    P[0, 0] += c00
    P[0, 1] += c01
    P[1, 0] += c01
    P[1, 1] += c11
