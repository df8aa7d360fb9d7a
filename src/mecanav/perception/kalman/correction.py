"""Measurement updates of the Kalman tracker: the corrections every step is built from.

A direct position measurement, a scalar measurement of the position, the equivalent scalar
measurement of a soft inequality constraint (density truncation), and conditioning the
state on new position moments.
"""

from __future__ import annotations

import math

import numpy as np


def correct_position(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of k states with a direct position measurement z (k, 2), cov R.

    H = [I 0]: S = P_pos + R, K = P[:, :2] S⁻¹ (4 x 2), x' = x + K (z - pos),
    P' = P - K P[:2, :], symmetrized.

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        z: (k, 2) measured positions.
        R: (k, 2, 2) measurement covariances.
    """
    a, b, d = P[:, 0, 0] + R[:, 0, 0], P[:, 0, 1] + R[:, 0, 1], P[:, 1, 1] + R[:, 1, 1]
    det = a * d - b * b
    S_inv = np.stack([np.stack([d, -b], -1), np.stack([-b, a], -1)], -2) / det[:, None, None]
    PH = P[:, :, :2]
    K = PH @ S_inv
    x_new = x + (K @ (z - x[:, :2])[:, :, None])[:, :, 0]
    P_new = P - K @ np.swapaxes(PH, 1, 2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, 1, 2))


def correct_scalar(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, innov: np.ndarray, var: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of k states with one scalar measurement of the position each.

    The measurement's Jacobian is (g, 0, 0): Ph = P h = g0 P[:, 0] + g1 P[:, 1],
    s = hᵀ P h + var, x' = x + Ph innov / s and P' = P - Ph Phᵀ / s (symmetric by
    construction; equal to the Joseph form for the optimal gain).

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        g: (k, 2) gradients of the measurement w.r.t. the position.
        innov: (k,) innovations z - h(x).
        var: (k,) measurement variances.
    """
    # The covariance rows are a fresh copy, corrected in place (-=): always a copy, since for
    # k = 1 the transposed (16, 1) view is itself contiguous and would be P's own memory.
    # Component-major (one contiguous row per entry), without short broadcast loops; the states
    # come back as a transposed view.
    k = x.shape[0]
    P_rows = np.array(P.reshape(k, 16).T, order="C")
    g0, g1 = g[:, 0], g[:, 1]
    Ph = g0 * np.take(P_rows, _COL0, axis=0)
    Ph += g1 * np.take(P_rows, _COL1, axis=0)
    s = g0 * Ph[0] + g1 * Ph[1] + var
    x_new = np.ascontiguousarray(x.T) + Ph * (innov / s)
    q = Ph / s
    P_rows -= np.take(Ph, _OUTER_I, axis=0) * np.take(q, _OUTER_J, axis=0)
    return x_new.T, P_rows.T.reshape(k, 4, 4)


_COL0, _COL1 = np.array([0, 4, 8, 12]), np.array([1, 5, 9, 13])
"""Rows of the entries (i, 0) and (i, 1) of covariances stored component-major (16, k)."""


_OUTER_I, _OUTER_J = np.repeat(np.arange(4), 4), np.tile(np.arange(4), 4)
"""Factors (i, j) of entry 4 i + j of an outer product of two 4-vectors."""


TRUNCATE_MIN_ALPHA = -3.0
"""Below this α = (bound - value)/s_w the constraint holds with probability > 0.9987 and the
truncation (mean shift λ < 0.0044 s_w) is skipped. About a third of the (sensor, track) pairs
of a crowded scene lie between -4 and -3, where the truncation changes next to nothing."""


def truncate_moments(
    s2: np.ndarray, value: np.ndarray, bound: float, bound_std: float, miss_prob: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Equivalent scalar measurement (innovation, variance) of a soft constraint value >= bound.

    With m = value, s² its variance and a soft bound b ~ N(bound, bound_std²), the difference
    w = value - b ~ N(m - bound, s_w²), s_w² = s² + bound_std². The likelihood is 1 where
    w >= 0 and ``miss_prob`` where w < 0 (a constraint that fails with that probability, e.g.
    an echo the sensor missed). The posterior of w is a mixture of the two truncated normals,
    with mean shifts +s_w λ₊ and -s_w λ₋, variances s_w² (1 + α λ₊ - λ₊²) and
    s_w² (1 - α λ₋ - λ₋²), α = (bound - m)/s_w, λ₊ = φ(α)/(1 - Φ(α)), λ₋ = φ(α)/Φ(α) (Simon
    and Simon, "Constrained Kalman filtering via density function truncation", 2010), and
    weights proportional to 1 - Φ(α) and miss_prob Φ(α); it is matched by its first two
    moments. The value follows with the regression factor s²/s_w², and a Kalman correction
    with the returned innovation and variance moves it to exactly those moments (a variance
    that would grow is kept instead).
    """
    from scipy import special  # scipy.special loads only when the numpy reference runs

    sw2 = s2 + bound_std**2
    sw = np.sqrt(sw2)
    alpha = (bound - value) / sw
    z = alpha / math.sqrt(2.0)
    lam_out = math.sqrt(2.0 / math.pi) / special.erfcx(z)
    mean_w, var_w = lam_out, 1.0 + alpha * lam_out - lam_out**2  # in units of s_w around m
    if miss_prob > 0.0:
        q_out, q_in = 0.5 * special.erfc(z), 0.5 * special.erfc(-z)
        w_out = q_out / np.maximum(q_out + miss_prob * q_in, 1e-300)
        lam_in = math.sqrt(2.0 / math.pi) / special.erfcx(-z)
        var_in = 1.0 - alpha * lam_in - lam_in**2
        mean_w = w_out * lam_out - (1.0 - w_out) * lam_in
        second = w_out * (var_w + lam_out**2) + (1.0 - w_out) * (var_in + lam_in**2)
        var_w = second - mean_w**2
    gain = s2 / sw2
    keep = np.clip(1.0 - gain * (1.0 - var_w), 1e-6, 1.0 - 1e-9)
    var = s2 * keep / (1.0 - keep)
    return gain * sw * mean_w * (s2 + var) / s2, var


def condition_on_position(
    x: np.ndarray, P: np.ndarray, mean: np.ndarray, cov: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """States whose position moments become (mean, cov), the rest following the Gaussian prior.

    For a likelihood of the position alone the posterior of the other components given the
    position is the prior's conditional: with J = P[:, :2] P_pp⁻¹ (4 x 2), x' = x + J (m - x_p)
    and P' = P + J (C - P_pp) Jᵀ, which keeps P' positive semi-definite.

    Args:
        x: (k, 4) prior states.
        P: (k, 4, 4) prior covariances.
        mean: (k, 2) posterior position means [m].
        cov: (k, 2, 2) posterior position covariances [m²].
    """
    a, b, d = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
    inv_det = 1.0 / (a * d - b * b)
    inv = np.empty((x.shape[0], 2, 2))
    inv[:, 0, 0], inv[:, 1, 1] = d * inv_det, a * inv_det
    inv[:, 0, 1] = inv[:, 1, 0] = -b * inv_det
    J = P[:, :, :2] @ inv
    x_new = x + np.einsum("kij,kj->ki", J, mean - x[:, :2])
    P_new = P + J @ (cov - P[:, :2, :2]) @ np.swapaxes(J, 1, 2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, 1, 2))
