"""Scalar kernels of the compiled Kalman tracker: cone geometry, corrections, truncations.

Each function is the one-track (or one-echo) form of a numpy function of
:mod:`mecanav.perception.geometry` or :mod:`mecanav.perception.kalman.correction`, written with
the same operations in the same order. A track is its state ``x`` (4,) and covariance ``P``
(4, 4); a reading row ``g`` (9,) is the one of :mod:`mecanav.perception.kalman.readings`.

``erfcx`` and ``erfc`` are not scipy's (numba cannot call them and still cache its code): erfc
is the C library's, and erfcx(z) = exp(z²) erfc(z) for 0 <= z < 10 with z² split exactly into
two doubles, a continued fraction beyond, scipy's reflection below 0; both agree with scipy's to
a few units in the last place.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.constants import (
    CC,
    CH,
    E2,
    EDGE_STD,
    FE_K,
    FN_SA,
    FOV,
    H_MINUS,
    H_PLUS,
    HALF_PI,
    K2CS,
    M2R,
    MIN_DEPTH,
    R2,
    SEE_C,
    SEN_C,
    SEN_R2,
    SH,
    SNN_CA,
    SNN_SA,
    SQRT2,
    SQRT_2_PI,
    SS,
    R,
)

_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)


@numba.njit(cache=True, _nrt=False)
def pairwise_sum(a: np.ndarray) -> float:
    """Sum of a 1-D array in numpy's order (eight partial sums for 8 to 128 terms)."""
    n = a.shape[0]
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
    r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True, _nrt=False)
def erfcx(z: float) -> float:
    """Scaled complementary error function exp(z²) erfc(z).

    For z < 0 as scipy forms it, 2 exp(z²) - erfcx(-z) (inf below -26.7), so that the two
    agree to the last bits there too.
    """
    if z < 0.0:
        if z < -26.7:
            return np.inf
        if z < -6.1:
            return 2.0 * math.exp(z * z)
        return 2.0 * math.exp(z * z) - erfcx(-z)
    if z < 10.0:
        hi = z * z
        c = 134217729.0 * z  # Veltkamp split: z = zh + zl exactly, z² = hi + lo
        zh = c - (c - z)
        zl = z - zh
        lo = ((zh * zh - hi) + 2.0 * zh * zl) + zl * zl
        return math.exp(hi) * (1.0 + lo) * math.erfc(z)
    f = z
    for n in range(40, 0, -1):  # Laplace's continued fraction
        f = z + (0.5 * n) / f
    return _INV_SQRT_PI / f


@numba.njit(cache=True, _nrt=False)
def echo_frame(g: np.ndarray, px: float, py: float) -> tuple[float, float]:
    """(along, across) of a point in the frame of reading row g (``to_echo_frame``)."""
    ux, uy = g[3], g[4]
    rx, ry = px - g[0], py - g[1]
    return rx * ux + ry * uy, ry * ux - rx * uy


@numba.njit(cache=True, _nrt=False)
def edge_offset(g: np.ndarray, px: float, py: float, k: np.ndarray) -> tuple[float, float, float]:
    """``cone_edge_offset`` of a point for the sensor of row g: (offset, normal x, normal y)."""
    along, across = echo_frame(g, px, py)
    ux, uy = g[3], g[4]
    ch, sh = k[CH], k[SH]
    offset = abs(across) * ch - along * sh
    side_ch = math.copysign(ch, across)
    return offset, (-sh) * ux - side_ch * uy, (-sh) * uy + side_ch * ux


@numba.njit(cache=True, _nrt=False)
def cone_range(g: np.ndarray, px: float, py: float, k: np.ndarray) -> tuple[float, float, float]:
    """``cone_range`` of a disc centre for the sensor of row g: (range, grad x, grad y), NaN
    where the disc misses the cone."""
    along, across = echo_frame(g, px, py)
    ux, uy = g[3], g[4]
    radius, ch, sh = k[R], k[CH], k[SH]
    side = math.copysign(1.0, across)
    lateral = abs(across)
    d = max(math.hypot(along, across), 1e-12)
    inside = lateral * ch <= along * sh
    b = along * ch + lateral * sh
    q2 = b * b - d * d + k[R2]
    overlap = d <= radius
    if not (inside or overlap or (q2 >= 0.0 and b > 0.0)):
        return np.nan, np.nan, np.nan
    q = math.sqrt(max(q2, 0.0))
    inv_q = 1.0 / max(q, k[MIN_DEPTH])
    if inside:
        g_along, g_across = along / d, side * (lateral / d)
    else:
        g_along = ch - (b * ch - along) * inv_q
        g_across = side * (sh - (b * sh - lateral) * inv_q)
    if overlap:
        rng = 0.0
    elif inside:
        rng = d - radius
    else:
        rng = b - q
    return rng, g_along * ux - g_across * uy, g_along * uy + g_across * ux


@numba.njit(cache=True, _nrt=False)
def _locus_geometry(along: float, across: float, r: float, k: np.ndarray) -> tuple:
    """The nearest points of the range locus to one point (as ``range_locus_distance``
    finds them): the inner arc's (within the cone, its unit normal in_x, in_y, the offset
    ix, iy and its length d_in) and the edge's (on its span, the unit normal b1, b2, the
    offset ex, ey and its length d_edge)."""
    radius, ch, sh = k[R], k[CH], k[SH]
    y = abs(across)
    x = along
    dist_c = max(math.sqrt(x * x + y * y), 1e-12)
    within = y * ch <= x * sh
    in_x = x / dist_c if within else ch
    in_y = y / dist_c if within else sh
    rho = r + radius
    ix, iy = x - rho * in_x, y - rho * in_y
    d_in = math.sqrt(ix * ix + iy * iy)
    vx, vy = x - r * ch, y - r * sh
    a1 = vx * ch + vy * sh
    a2 = vy * ch - vx * sh
    norm_v = max(math.sqrt(a1 * a1 + a2 * a2), 1e-12)
    span = a1 >= 0.0 and a2 >= 0.0
    head_on = (not span) and a2 < 0.0 and a1 > a2
    if span:
        b1, b2 = a1 / norm_v, a2 / norm_v
    else:
        b1 = 1.0 if head_on else 0.0
        b2 = 0.0 if head_on else 1.0
    ex, ey = a1 - radius * b1, a2 - radius * b2
    d_edge = math.sqrt(ex * ex + ey * ey)
    return within, in_x, in_y, ix, iy, d_in, span, b1, b2, ex, ey, d_edge


@numba.njit(cache=True, _nrt=False)
def locus_distance(
    along: float, across: float, r: float, k: np.ndarray
) -> tuple[float, float, float]:
    """``range_locus_distance`` of one point: (distance, normal along, normal across)."""
    ch, sh = k[CH], k[SH]
    _, in_x, in_y, _, _, d_in, _, b1, b2, _, _, d_edge = _locus_geometry(along, across, r, k)
    if d_edge < d_in:
        return d_edge, b1 * ch - b2 * sh, math.copysign(b1 * sh + b2 * ch, across)
    return d_in, in_x, math.copysign(in_y, across)


@numba.njit(cache=True, _nrt=False)
def locus_offset(
    along: float, across: float, r: float, k: np.ndarray
) -> tuple[float, float, float]:
    """``locus_offset`` of one point: (distance, unit direction along, across)."""
    ch, sh = k[CH], k[SH]
    geometry = _locus_geometry(along, across, r, k)
    within, in_x, in_y, ix, iy, d_in, span, b1, b2, ex, ey, d_edge = geometry
    side = math.copysign(1.0, across)
    if d_edge < d_in:
        if span or d_edge < 1e-12:
            return d_edge, b1 * ch - b2 * sh, math.copysign(b1 * sh + b2 * ch, across)
        return d_edge, (ex * ch - ey * sh) / d_edge, side * (ex * sh + ey * ch) / d_edge
    if within or d_in < 1e-12:
        return d_in, in_x, math.copysign(in_y, across)
    return d_in, ix / d_in, side * iy / d_in


@numba.njit(cache=True, _nrt=False)
def quad2(nx: float, ny: float, P: np.ndarray) -> float:
    """nᵀ P n over the position block of P (``quad2``)."""
    return nx * nx * P[0, 0] + 2.0 * nx * ny * P[0, 1] + ny * ny * P[1, 1]


@numba.njit(cache=True, _nrt=False)
def correct_scalar(
    x: np.ndarray, P: np.ndarray, g0: float, g1: float, innov: float, var: float
) -> None:
    """``correct_scalar`` of one track, in place: a scalar measurement of the position."""
    ph0 = g0 * P[0, 0] + g1 * P[0, 1]
    ph1 = g0 * P[1, 0] + g1 * P[1, 1]
    ph2 = g0 * P[2, 0] + g1 * P[2, 1]
    ph3 = g0 * P[3, 0] + g1 * P[3, 1]
    s = g0 * ph0 + g1 * ph1 + var
    f = innov / s
    x[0] = x[0] + ph0 * f
    x[1] = x[1] + ph1 * f
    x[2] = x[2] + ph2 * f
    x[3] = x[3] + ph3 * f
    q0, q1, q2, q3 = ph0 / s, ph1 / s, ph2 / s, ph3 / s
    for i, ph in enumerate((ph0, ph1, ph2, ph3)):
        P[i, 0] = P[i, 0] - ph * q0
        P[i, 1] = P[i, 1] - ph * q1
        P[i, 2] = P[i, 2] - ph * q2
        P[i, 3] = P[i, 3] - ph * q3


@numba.njit(cache=True, _nrt=False)
def truncate_moments(
    s2: float, value: float, bound: float, k: np.ndarray, miss_prob: float
) -> tuple[float, float]:
    """``truncate_moments`` of one soft constraint value >= bound: (innovation, variance)."""
    sw2 = s2 + k[E2]
    sw = math.sqrt(sw2)
    alpha = (bound - value) / sw
    z = alpha / k[SQRT2]
    lam_out = k[SQRT_2_PI] / erfcx(z)
    mean_w, var_w = lam_out, 1.0 + alpha * lam_out - lam_out * lam_out
    if miss_prob > 0.0:
        q_out, q_in = 0.5 * math.erfc(z), 0.5 * math.erfc(-z)
        w_out = q_out / max(q_out + miss_prob * q_in, 1e-300)
        lam_in = k[SQRT_2_PI] / erfcx(-z)
        var_in = 1.0 - alpha * lam_in - lam_in * lam_in
        mean_w = w_out * lam_out - (1.0 - w_out) * lam_in
        second = w_out * (var_w + lam_out * lam_out) + (1.0 - w_out) * (var_in + lam_in * lam_in)
        var_w = second - mean_w * mean_w
    gain = s2 / sw2
    keep = min(max(1.0 - gain * (1.0 - var_w), 1e-6), 1.0 - 1e-9)
    var = s2 * keep / (1.0 - keep)
    return gain * sw * mean_w * (s2 + var) / s2, var


@numba.njit(cache=True, _nrt=False)
def condition_on_position(
    x: np.ndarray, P: np.ndarray, m0: float, m1: float, c00: float, c01: float, c11: float
) -> None:
    """``condition_on_position`` of one track, in place: new position moments (m, C)."""
    a, b, d = P[0, 0], P[0, 1], P[1, 1]
    inv_det = 1.0 / (a * d - b * b)
    i00, i11, i01 = d * inv_det, a * inv_det, -b * inv_det
    J = (
        (P[0, 0] * i00 + P[0, 1] * i01, P[0, 0] * i01 + P[0, 1] * i11),
        (P[1, 0] * i00 + P[1, 1] * i01, P[1, 0] * i01 + P[1, 1] * i11),
        (P[2, 0] * i00 + P[2, 1] * i01, P[2, 0] * i01 + P[2, 1] * i11),
        (P[3, 0] * i00 + P[3, 1] * i01, P[3, 0] * i01 + P[3, 1] * i11),
    )
    dm0, dm1 = m0 - x[0], m1 - x[1]
    D00, D01, D10, D11 = c00 - P[0, 0], c01 - P[0, 1], c01 - P[1, 0], c11 - P[1, 1]
    for i in range(4):
        x[i] = x[i] + (J[i][0] * dm0 + J[i][1] * dm1)
    JD = (
        (J[0][0] * D00 + J[0][1] * D10, J[0][0] * D01 + J[0][1] * D11),
        (J[1][0] * D00 + J[1][1] * D10, J[1][0] * D01 + J[1][1] * D11),
        (J[2][0] * D00 + J[2][1] * D10, J[2][0] * D01 + J[2][1] * D11),
        (J[3][0] * D00 + J[3][1] * D10, J[3][0] * D01 + J[3][1] * D11),
    )
    # new = P + JD Jᵀ, symmetrised; each pair (i, j), (j, i) from the P it started from
    for i in range(4):
        for j in range(i, 4):
            n_ij = P[i, j] + (JD[i][0] * J[j][0] + JD[i][1] * J[j][1])
            n_ji = P[j, i] + (JD[j][0] * J[i][0] + JD[j][1] * J[i][1])
            P[i, j] = 0.5 * (n_ij + n_ji)
            P[j, i] = 0.5 * (n_ji + n_ij)


@numba.njit(cache=True, _nrt=False)
def locus_moments_closed(r: float, k: np.ndarray) -> tuple[float, float, float]:
    """``range_locus_moments`` of one range: (mean along, variance along, variance across)."""
    radius, ca, sa = k[R], k[CH], k[SH]
    rho = r + radius
    mass = k[FOV] * rho + k[M2R]
    fe = radius * (r + k[FE_K])
    see = radius * (r * r + k[HALF_PI] * r * radius + k[SEE_C])
    sen = k[SEN_R2] * (0.5 * r + k[SEN_C])
    first_x = 2.0 * (rho * rho) * sa + 2.0 * (fe * ca - k[FN_SA])
    rho3 = rho * rho * rho
    sxx = rho3 * k[H_PLUS] + 2.0 * (k[CC] * see - k[K2CS] * sen + k[SNN_SA])
    syy = rho3 * k[H_MINUS] + 2.0 * (k[SS] * see + k[K2CS] * sen + k[SNN_CA])
    mean = first_x / mass
    return mean, max(sxx / mass - mean * mean, 0.0), syy / mass


@numba.njit(cache=True, _nrt=False)
def beam_cov(ux: float, uy: float, va: float, vc: float) -> tuple[float, float, float]:
    """``beam_covariance`` of one beam: (c00, c01, c11)."""
    return ux * ux * va + uy * uy * vc, ux * uy * (va - vc), uy * uy * va + ux * ux * vc


@numba.njit(cache=True, _nrt=False)
def rotate_abd(
    a: float, b: float, d: float, ux: float, uy: float, inverse: bool
) -> tuple[float, float, float]:
    """``rotate_abd`` of one covariance [[a, b], [b, d]]: (c00, c01, c11)."""
    s = -uy if inverse else uy
    c00 = ux * ux * a - 2.0 * ux * s * b + s * s * d
    c11 = s * s * a + 2.0 * ux * s * b + ux * ux * d
    c01 = ux * s * (a - d) + (ux * ux - s * s) * b
    return c00, c01, c11


@numba.njit(cache=True, _nrt=False)
def edge_std(k: np.ndarray) -> float:
    """Standard deviation of the cone-edge pseudo-measurements [m]."""
    return k[EDGE_STD]
