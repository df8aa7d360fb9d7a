"""Sensor-frame transforms and the small 2 x 2 algebra the Kalman tracker's steps share.

A reading row (:mod:`mecanav.perception.kalman.readings`) carries its sensor's apex and unit
axis; "along" is the coordinate along the axis, "across" the one to its left. Covariances
of positions are often passed as their entries (a, b, d) of [[a, b], [b, d]].
"""

from __future__ import annotations

import numpy as np


def nonzero2(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of a 2-D mask (row-major order), by way of the flat indices (faster)."""
    flat = np.flatnonzero(mask)
    rows = flat // mask.shape[1]
    return rows, flat - rows * mask.shape[1]


def quad2(g: np.ndarray, P: np.ndarray) -> np.ndarray:
    """gᵀ P g for position vectors g (..., 2) and the position block of P (..., 4, 4)."""
    g0, g1 = g[..., 0], g[..., 1]
    return g0 * g0 * P[..., 0, 0] + 2.0 * g0 * g1 * P[..., 0, 1] + g1 * g1 * P[..., 1, 1]


def rotate_cov(C: np.ndarray, ux: np.ndarray, uy: np.ndarray, inverse: bool) -> np.ndarray:
    """Rot C Rotᵀ for Rot = [[ux, -uy], [uy, ux]] (sensor to world), or Rotᵀ C Rot if inverse."""
    return rotate_abd(C[:, 0, 0], C[:, 0, 1], C[:, 1, 1], ux, uy, inverse)


def rotate_abd(
    a: np.ndarray, b: np.ndarray, d: np.ndarray, ux: np.ndarray, uy: np.ndarray, inverse: bool
) -> np.ndarray:
    """:func:`rotate_cov` of C = [[a, b], [b, d]] given by its entries (k,) each."""
    s = -uy if inverse else uy
    out = np.empty((a.shape[0], 2, 2))
    out[:, 0, 0] = ux * ux * a - 2.0 * ux * s * b + s * s * d
    out[:, 1, 1] = s * s * a + 2.0 * ux * s * b + ux * ux * d
    out[:, 0, 1] = out[:, 1, 0] = ux * s * (a - d) + (ux * ux - s * s) * b
    return out


def to_echo_frame(g: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, across): positions (k, 2) in the frames of the sensors of reading rows g (k, 9)."""
    ux, uy = g[:, 3], g[:, 4]
    rx, ry = pos[:, 0] - g[:, 0], pos[:, 1] - g[:, 1]
    return rx * ux + ry * uy, ry * ux - rx * uy


def from_echo_frame(
    g: np.ndarray, mean_s: np.ndarray, cov_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World mean (k, 2) and covariance (k, 2, 2) from the frames of reading rows g (k, 9)."""
    ux, uy = g[:, 3], g[:, 4]
    mean = np.empty_like(mean_s)
    mean[:, 0] = g[:, 0] + mean_s[:, 0] * ux - mean_s[:, 1] * uy
    mean[:, 1] = g[:, 1] + mean_s[:, 0] * uy + mean_s[:, 1] * ux
    return mean, rotate_cov(cov_s, ux, uy, inverse=False)


def inverse2(C: np.ndarray) -> np.ndarray:
    """(k, 3) inverse of symmetric 2 x 2 matrices C (k, 2, 2) as (a, b, d) of [[a, b], [b, d]]."""
    a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
    inv_det = 1.0 / np.maximum(a * d - b * b, 1e-30)
    return np.stack([d * inv_det, -b * inv_det, a * inv_det], axis=1)
