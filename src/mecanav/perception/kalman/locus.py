"""The cone locus: posterior of a disc centre after one echo, integrated along the locus.

A range r from a cone says the disc's centre lies on the locus of
:func:`mecanav.perception.geometry.range_locus`: the arc of radius r + R_ob about the apex
between the cone's edges, continued beyond each edge by an arc of radius R_ob about the point
at r on the edge ray. Near the sensor the posterior of the centre is integrated numerically
along it (quadrature nodes, cached per disc radius and cone angle) and analytically across.
"""

from __future__ import annotations

import numpy as np

from mecanav.perception.geometry import LocusNodes
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.kalman.silence import Silences, silence_likelihood

_LOCUS_NODES = (6, 7)
"""Quadrature nodes of :func:`locus_moments`: on the inside arc, on each edge arc."""


def locus_nodes(cfg: KalmanOptions) -> LocusNodes:
    """The quadrature nodes of :data:`_LOCUS_NODES` for the settings' disc and cone."""
    key = (*_LOCUS_NODES, cfg.obstacle_radius_m, cfg.fov_rad)
    nodes = _NODE_CACHE.get(key)
    if nodes is None:
        nodes = _NODE_CACHE[key] = LocusNodes.make(*key)
    return nodes


_NODE_CACHE: dict[tuple[int, int, float, float], LocusNodes] = {}


def _node_products(cfg: KalmanOptions) -> tuple[np.ndarray, ...]:
    """Products of the nodes' directions used by :func:`locus_moments`: u_a², 2 u_a u_c, u_c²,
    u_a u_c and cos² φ, (m,) each."""
    key = (*_LOCUS_NODES, cfg.obstacle_radius_m, cfg.fov_rad)
    out = _PRODUCT_CACHE.get(key)
    if out is None:
        nodes = locus_nodes(cfg)
        u_a, u_c = nodes.u_along, nodes.u_across
        out = _PRODUCT_CACHE[key] = (
            u_a * u_a,
            2.0 * u_a * u_c,
            u_c * u_c,
            u_a * u_c,
            nodes.cos_phi**2,
        )
    return out


_PRODUCT_CACHE: dict[tuple[int, int, float, float], tuple[np.ndarray, ...]] = {}


def locus_moments(
    r: np.ndarray,
    r_std: np.ndarray,
    prior_mean: np.ndarray,
    precision: np.ndarray,
    cfg: KalmanOptions,
    silent: Silences | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and covariance of a disc centre after one echo, in the sensor frame.

    The range r places the centre near the locus of
    :func:`mecanav.perception.geometry.range_locus`: a point at offset n along the locus'
    normal u (the range gradient, of norm 1/cos φ) has range r + n / cos φ, so the likelihood
    is a band N(n; 0, σ_n²) with σ_n = σ_r cos φ. With the Gaussian prior N(μ, Λ⁻¹) the
    posterior is integrated numerically along the locus, over the nodes c_j of
    :class:`mecanav.perception.geometry.LocusNodes` (arc elements ds_j), and analytically
    across it: on the normal line of a node the prior is Gaussian in n with precision
    a = uᵀΛu and linear term b = uᵀΛ(c_j - μ), so the band leaves N(n*, 1/π) with
    π = a + 1/σ_n², n* = -b/π, and the node the weight
    ds_j cos φ exp(-q_j/2 + b²/(2π)) / sqrt(π σ_n²), q_j = (c_j - μ)ᵀΛ(c_j - μ). A tight prior
    is thus pulled toward the locus only as far as the range noise allows, a wide one onto
    it; Λ = 0 (no prior) spreads the centre over the whole locus. The silent cones of other
    sensors (``silent``) multiply each node's weight by the probability of their silence
    there (:func:`silence_likelihood`). The covariance also holds the nodes' spacing
    (ds²/12 along the locus).

    Args:
        r: (k,) ranges [m].
        r_std: (k,) range standard deviations [m].
        prior_mean: (k, 2) prior centre (along, across) [m].
        precision: (k, 3) prior precision Λ in the sensor frame as (Λ_aa, Λ_ac, Λ_cc) [1/m²].
        cfg: Settings (obstacle radius, cone angle, silence model).
        silent: Optional silent cones of other sensors, for these rows.

    Returns:
        (mean (k, 2), covariance (k, 2, 2)).
    """
    # The node arrays are fresh (k, m) arrays, weighted and spent in place by the helpers.
    radius = cfg.obstacle_radius_m
    nodes = locus_nodes(cfg)
    along, across = nodes.points(r, radius)
    ds = (r + radius)[:, None] * nodes.ds_rho + nodes.ds_0
    w, b, prec = _node_weights(along, across, ds, r_std, prior_mean, precision, cfg)
    if silent is not None:
        w *= silence_likelihood(silent, along, across, cfg)
    w /= np.maximum(np.sum(w, axis=1, keepdims=True), 1e-300)
    return _weighted_moments(along, across, w, b, prec, ds, cfg)


def _node_weights(
    along: np.ndarray,
    across: np.ndarray,
    ds: np.ndarray,
    r_std: np.ndarray,
    prior_mean: np.ndarray,
    precision: np.ndarray,
    cfg: KalmanOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unnormalized node weights of :func:`locus_moments`, and b and π of each node (k, m).

    The nodes (along, across) and arc elements ds are (k, m); the rest as there.
    """
    # In place where the operands allow it (k x m arrays); the arithmetic is that of the
    # formulas of locus_moments, term by term.
    nodes, (uaa, uac2, ucc, _, cos2) = locus_nodes(cfg), _node_products(cfg)
    u_a, u_c, cos_phi = nodes.u_along, nodes.u_across, nodes.cos_phi
    la, lb, ld = precision[:, 0:1], precision[:, 1:2], precision[:, 2:3]
    dx, dy = along - prior_mean[:, 0:1], across - prior_mean[:, 1:2]
    gx = la * dx  # Λ (c - μ)
    gx += lb * dy
    gy = lb * dx
    gy += ld * dy
    var_n = r_std[:, None] ** 2 * cos2
    np.maximum(var_n, 1e-18, out=var_n)
    prec = la * uaa
    prec += lb * uac2
    prec += ld * ucc
    prec += 1.0 / var_n
    b = u_a * gx
    b += u_c * gy
    expo = b * b
    expo /= prec
    dx *= gx
    dy *= gy
    dx += dy
    expo -= dx
    expo -= np.max(expo, axis=1, keepdims=True)
    expo *= 0.5
    w = np.exp(expo, out=expo)
    scale = cos_phi * ds
    var_n *= prec
    scale /= np.sqrt(var_n, out=var_n)
    w *= scale
    return w, b, prec


def _weighted_moments(
    along: np.ndarray,
    across: np.ndarray,
    w: np.ndarray,
    b: np.ndarray,
    prec: np.ndarray,
    ds: np.ndarray,
    cfg: KalmanOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean (k, 2) and covariance (k, 2, 2) of :func:`locus_moments` from the normalized node
    weights w and the nodes' b and π (k, m); every (k, m) input is overwritten."""
    # In place (the k x m inputs are spent), term by term as in locus_moments.
    nodes, (uaa, _, ucc, uac, _) = locus_nodes(cfg), _node_products(cfg)
    u_a, u_c = nodes.u_along, nodes.u_across
    shift = np.negative(b, out=b)
    shift /= prec
    along += np.multiply(shift, u_a)
    across += np.multiply(shift, u_c, out=shift)
    mean_a, mean_c = np.sum(w * along, axis=1), np.sum(w * across, axis=1)
    da, dc = np.subtract(along, mean_a[:, None], out=along), across - mean_c[:, None]
    # Spread across the locus (1/π along u) and along it (node spacing, along u⊥).
    k_u = np.divide(1.0, prec, out=prec)
    k_t = np.multiply(ds, ds, out=ds)
    k_t /= 12.0
    cov = np.empty((w.shape[0], 2, 2))
    t = da * da
    t += k_u * uaa
    t += k_t * ucc
    t *= w
    cov[:, 0, 0] = np.sum(t, axis=1)
    np.multiply(dc, dc, out=t)
    t += k_u * ucc
    t += k_t * uaa
    t *= w
    cov[:, 1, 1] = np.sum(t, axis=1)
    np.multiply(da, dc, out=t)
    k_u -= k_t
    k_u *= uac
    t += k_u
    t *= w
    cov[:, 0, 1] = cov[:, 1, 0] = np.sum(t, axis=1)
    return np.stack([mean_a, mean_c], axis=1), cov
