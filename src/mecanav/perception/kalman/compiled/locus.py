"""Compiled locus integration of the Kalman tracker, with the other sensors' silences.

The one-row forms of :func:`mecanav.perception.kalman.locus.locus_moments` and of
:func:`mecanav.perception.kalman.silence.silences` / ``silence_likelihood``: the posterior of
a disc centre on the locus of one echo, in the echo's sensor frame, the silent cones of the
other sensors fired in the same world multiplying the nodes' weights. ``G`` (S, 9) holds the
world's reading rows, ``fired`` (S,) its fired sensors.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.algebra import pairwise_sum, rotate_abd
from mecanav.perception.kalman.compiled.constants import (
    A_0,
    A_R,
    A_RHO,
    C_0,
    C_R,
    C_RHO,
    CH,
    COS2,
    COS_PHI,
    DS_0,
    DS_RHO,
    KEEP_MISS,
    LOGI,
    R_EDGE5,
    R_MIN,
    R_MIN2,
    SH,
    SQRT24,
    U_A,
    U_C,
    UAA,
    UAC,
    UAC2,
    UCC,
    R,
)

# Rows of the silence scratch (5, S): apex along / across, axis along / across, clear limit.
_APEX_A, _APEX_C, _AXIS_A, _AXIS_C, _LIMIT = range(5)
# Rows of the node scratch (8, m).
_ALONG, _ACROSS, _DS, _W, _B, _PREC, _F, _T = range(8)


@numba.njit(cache=True, _nrt=False)
def _reaches(c0: float, c1: float, reach: float, sil: np.ndarray, s: int, k: np.ndarray) -> bool:
    """The tests of ``silences`` for one centre and reach against the cone of sensor s."""
    dx, dy = c0 - sil[_APEX_A, s], c1 - sil[_APEX_C, s]
    ax, ay = sil[_AXIS_A, s], sil[_AXIS_C, s]
    s_along = dx * ax + dy * ay
    offset = abs(dy * ax - dx * ay) * k[CH] - s_along * k[SH]
    dist = math.sqrt(dx * dx + dy * dy)
    return (
        offset - reach < k[R_EDGE5]
        and s_along + reach > 0.0
        and dist - reach - k[R] < sil[_LIMIT, s]
        and dist + reach > k[R_MIN]
    )


@numba.njit(cache=True, _nrt=False)
def silences(
    own: int,
    G: np.ndarray,
    fired: np.ndarray,
    mean_a: float,
    mean_c: float,
    spread: float,
    k: np.ndarray,
    sil: np.ndarray,
    on: np.ndarray,
) -> int:
    """Silent cones near the locus of the echo of sensor ``own``; returns how many.

    Fills ``sil`` (5, S) with the other sensors' apexes, axes and clear limits in the echo's
    frame and ``on`` (S,) with the ones that may matter (``silences``).
    """
    g = G[own]
    ux, uy = g[3], g[4]
    r = g[5]
    rho = r + k[R]
    locus_reach = math.sqrt(max(r * r + rho * rho - 2.0 * r * rho * k[CH], 0.0))
    count = 0
    for s in range(G.shape[0]):
        on[s] = False
        if s == own or not fired[s]:
            continue
        rx, ry = G[s, 0] - g[0], G[s, 1] - g[1]
        sil[_APEX_A, s], sil[_APEX_C, s] = rx * ux + ry * uy, ry * ux - rx * uy
        gux, guy = G[s, 3], G[s, 4]
        sil[_AXIS_A, s], sil[_AXIS_C, s] = gux * ux + guy * uy, guy * ux - gux * uy
        sil[_LIMIT, s] = G[s, 7]
        if _reaches(rho, 0.0, locus_reach + k[R], sil, s, k) and _reaches(
            mean_a, mean_c, k[SQRT24] * spread, sil, s, k
        ):
            on[s] = True
            count += 1
    return count


@numba.njit(cache=True, _nrt=False)
def _silence_factor(along: float, across: float, sil: np.ndarray, s: int, k: np.ndarray) -> float:
    """``silence_likelihood``'s factor of sensor s at one node."""
    rx, ry = along - sil[_APEX_A, s], across - sil[_APEX_C, s]
    ux, uy = sil[_AXIS_A, s], sil[_AXIS_C, s]
    s_along = rx * ux + ry * uy
    offset = abs(ry * ux - rx * uy) * k[CH] - s_along * k[SH]
    d2 = rx * rx + ry * ry
    near = max(sil[_LIMIT, s] + k[R], 0.0)
    seen = s_along > 0.0 and d2 > k[R_MIN2] and d2 < near * near
    meet = 1.0 / (1.0 + math.exp(k[LOGI] * (offset - k[R])))
    return 1.0 - k[KEEP_MISS] * (meet * (1.0 if seen else 0.0))


@numba.njit(cache=True, _nrt=False)
def _node_weights(
    r_std: float,
    pm_a: float,
    pm_c: float,
    prec_xyz: tuple[float, float, float],
    k: np.ndarray,
    nodes: np.ndarray,
    wk: np.ndarray,
) -> None:
    """``_node_weights`` into the rows W, B, PREC of ``wk`` (the nodes in ALONG, ACROSS, DS)."""
    la, lb, ld = prec_xyz
    m = nodes.shape[1]
    top = -np.inf
    for j in range(m):
        dx, dy = wk[_ALONG, j] - pm_a, wk[_ACROSS, j] - pm_c
        gx = la * dx + lb * dy
        gy = lb * dx + ld * dy
        var_n = max(r_std * r_std * nodes[COS2, j], 1e-18)
        prec = la * nodes[UAA, j] + lb * nodes[UAC2, j] + ld * nodes[UCC, j] + 1.0 / var_n
        b = nodes[U_A, j] * gx + nodes[U_C, j] * gy
        expo = b * b / prec - (dx * gx + dy * gy)
        wk[_W, j], wk[_B, j], wk[_PREC, j], wk[_T, j] = expo, b, prec, var_n
        top = max(top, expo)
    for j in range(m):
        scale = nodes[COS_PHI, j] * wk[_DS, j] / math.sqrt(wk[_T, j] * wk[_PREC, j])
        wk[_W, j] = math.exp((wk[_W, j] - top) * 0.5) * scale


@numba.njit(cache=True, _nrt=False)
def _weighted_moments(
    k: np.ndarray, nodes: np.ndarray, wk: np.ndarray
) -> tuple[float, float, float, float, float]:
    """``_weighted_moments`` from the normalized weights in ``wk``: (m_a, m_c, c00, c01, c11)."""
    m = nodes.shape[1]
    for j in range(m):
        shift = (-wk[_B, j]) / wk[_PREC, j]
        wk[_ALONG, j] = wk[_ALONG, j] + shift * nodes[U_A, j]
        wk[_ACROSS, j] = wk[_ACROSS, j] + shift * nodes[U_C, j]
    for j in range(m):
        wk[_F, j] = wk[_W, j] * wk[_ALONG, j]
        wk[_T, j] = wk[_W, j] * wk[_ACROSS, j]
    mean_a, mean_c = pairwise_sum(wk[_F, :m]), pairwise_sum(wk[_T, :m])
    out0 = out1 = out2 = 0.0
    for c in range(3):
        for j in range(m):
            da, dc = wk[_ALONG, j] - mean_a, wk[_ACROSS, j] - mean_c
            k_u = 1.0 / wk[_PREC, j]
            k_t = wk[_DS, j] * wk[_DS, j] / 12.0
            if c == 0:
                t = da * da + k_u * nodes[UAA, j] + k_t * nodes[UCC, j]
            elif c == 1:
                t = dc * dc + k_u * nodes[UCC, j] + k_t * nodes[UAA, j]
            else:
                t = da * dc + (k_u - k_t) * nodes[UAC, j]
            wk[_F, j] = t * wk[_W, j]
        if c == 0:
            out0 = pairwise_sum(wk[_F, :m])
        elif c == 1:
            out1 = pairwise_sum(wk[_F, :m])
        else:
            out2 = pairwise_sum(wk[_F, :m])
    return mean_a, mean_c, out0, out2, out1


@numba.njit(cache=True, _nrt=False)
def locus_posterior(
    own: int,
    G: np.ndarray,
    fired: np.ndarray,
    prior: tuple[float, float, float, float, float, float],
    fold: bool,
    k: np.ndarray,
    nodes: np.ndarray,
    wk: np.ndarray,
    sil: np.ndarray,
    on: np.ndarray,
) -> tuple[float, float, float, float, float]:
    """World-frame posterior (m0, m1, c00, c01, c11) of a disc centre from the echo of ``own``.

    ``prior`` is (mean along, mean across, Λ_aa, Λ_ac, Λ_cc, spread) in the echo's frame
    (Λ = 0 and spread inf without a prior); the silences enter where ``fold``.
    """
    g = G[own]
    r, r_std = g[5], g[6]
    rho = r + k[R]
    m = nodes.shape[1]
    for j in range(m):
        wk[_ALONG, j] = rho * nodes[A_RHO, j] + r * nodes[A_R, j] + nodes[A_0, j]
        wk[_ACROSS, j] = rho * nodes[C_RHO, j] + r * nodes[C_R, j] + nodes[C_0, j]
        wk[_DS, j] = (r + k[R]) * nodes[DS_RHO, j] + nodes[DS_0, j]
    _node_weights(r_std, prior[0], prior[1], (prior[2], prior[3], prior[4]), k, nodes, wk)
    if fold and silences(own, G, fired, prior[0], prior[1], prior[5], k, sil, on) > 0:
        for j in range(m):
            f = np.nan
            for s in range(G.shape[0]):
                if on[s]:
                    fs = _silence_factor(wk[_ALONG, j], wk[_ACROSS, j], sil, s, k)
                    f = fs if math.isnan(f) else f * fs
            if not math.isnan(f):
                wk[_W, j] = wk[_W, j] * f
    total = max(pairwise_sum(wk[_W, :m]), 1e-300)
    for j in range(m):
        wk[_W, j] = wk[_W, j] / total
    ma, mc, c00, c01, c11 = _weighted_moments(k, nodes, wk)
    ux, uy = g[3], g[4]
    w00, w01, w11 = rotate_abd(c00, c01, c11, ux, uy, False)
    return g[0] + ma * ux - mc * uy, g[1] + ma * uy + mc * ux, w00, w01, w11
