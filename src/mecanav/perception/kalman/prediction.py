"""Prediction of the Kalman tracker: the constant-velocity model with white-acceleration noise.

Per axis F = [[1, dt], [0, 1]], Q = q [[dt³/3, dt²/2], [dt²/2, dt]]. The valid tracks are
predicted component-major (one contiguous row per entry of x and P), which is what the
update's gather leaves and what keeps the arithmetic in long loops.
"""

from __future__ import annotations

import numpy as np

from mecanav.perception.kalman.state import Compact, Work

_EYE4 = np.eye(4)


def transition(dt_s: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity transition and white-acceleration noise of the state (x, y, vx, vy).

    Args:
        dt_s: Time step [s].
        q: Acceleration spectral density [m²/s³].

    Returns:
        (F (4, 4), Q (4, 4)).
    """
    F = _EYE4.copy()
    F[0, 2] = F[1, 3] = dt_s
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = q * dt_s**3 / 3.0
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt_s**2 / 2.0
    Q[2, 2] = Q[3, 3] = q * dt_s
    return F, Q


def predict(x: np.ndarray, P: np.ndarray, dt_s: float, q: float) -> None:
    """Propagate states and covariances with the constant-velocity model, in place.

    With P = [[A, B], [Bᵀ, C]] (position, velocity blocks), F P Fᵀ + Q is
    [[A + dt (Bᵀ + B₁) + q dt³/3, B₁ + q dt²/2], [., C + q dt]] with B₁ = B + dt C. For
    C-contiguous arrays the ten distinct entries are formed column by column on the flat
    (M, 16) view (long strided loops instead of many 4-element ones), else block-wise.

    Args:
        x: (..., 4) states (x, y, vx, vy), modified.
        P: (..., 4, 4) covariances, modified.
        dt_s: Time step [s]; nothing happens unless it is > 0.
        q: Acceleration spectral density [m²/s³].
    """
    if not dt_s > 0.0:
        return
    if not (x.flags.c_contiguous and P.flags.c_contiguous):
        _, Q = transition(dt_s, q)
        x[..., :2] += dt_s * x[..., 2:]
        P[..., :2, :] += dt_s * P[..., 2:, :]
        P[..., :, :2] += dt_s * P[..., :, 2:]
        P += Q
        return
    xf, Pf = x.reshape(-1, 4), P.reshape(-1, 16)
    x_rows, P_rows = _predict_rows(xf.T, Pf.T, dt_s, q)
    xf[...] = x_rows.T
    Pf[...] = P_rows.T


_B_ROWS = np.array([2, 3, 6, 7])
"""Rows (4 i + 2 + j) of the position-velocity block B, entries (0, 0), (0, 1), (1, 0), (1, 1)."""


_C_ROWS = np.array([10, 11, 14, 15])
"""Rows of the velocity block C, in the same order."""


_A_ROWS = np.array([0, 1, 5])
"""Rows of the distinct entries (0, 0), (0, 1), (1, 1) of the position block A."""


_BT_ROWS = np.array([2, 6, 7])
"""Rows of (Bᵀ)[i, j] = entry (j, 2 + i) for those entries of A."""


_B1_OF_A = np.array([0, 1, 3])
"""Those entries among the four of B₁."""


def _predict_rows(
    x_rows: np.ndarray, P_rows: np.ndarray, dt_s: float, q: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`predict` of k states and covariances given component-major, as new arrays.

    Args:
        x_rows: (4, k) states, one row per component.
        P_rows: (16, k) covariances, row 4 i + j holding entry (i, j).
        dt_s: Time step [s], > 0.
        q: Acceleration spectral density [m²/s³].

    Returns:
        (4, k) and (16, k) C-contiguous predictions. Every entry is formed as in the block
        formula of :func:`predict`, one operation per row group on long contiguous rows.
    """
    # Into preallocated rows (out=): one operation per row group, no temporaries.
    x_new = np.empty((4, x_rows.shape[1]))
    np.multiply(x_rows[2:], dt_s, out=x_new[:2])
    np.add(x_rows[:2], x_new[:2], out=x_new[:2])
    x_new[2:] = x_rows[2:]
    return x_new, predict_cov_rows(P_rows, dt_s, q)


def predict_cov_rows(P_rows: np.ndarray, dt_s: float, q: float) -> np.ndarray:
    """The covariance part of :func:`_predict_rows`: (16, k) from (16, k)."""
    # Into one preallocated (16, k) array; the gathered rows are updated in place (+=, *=).
    out = np.empty((16, P_rows.shape[1]))
    b1 = np.take(P_rows, _B_ROWS, axis=0)  # B₁ = B + dt C
    dc = np.take(P_rows, _C_ROWS, axis=0)
    dc *= dt_s
    b1 += dc
    a = np.take(P_rows, _BT_ROWS, axis=0)  # A + dt (Bᵀ + B₁) (+ q dt³/3 on the diagonal)
    a += np.take(b1, _B1_OF_A, axis=0)
    a *= dt_s
    np.add(np.take(P_rows, _A_ROWS, axis=0), a, out=a)
    a[0] += q * dt_s**3 / 3.0
    a[2] += q * dt_s**3 / 3.0
    out[0], out[1], out[4], out[5] = a[0], a[1], a[1], a[2]
    b1[0] += q * dt_s**2 / 2.0  # B₁ (+ q dt²/2 on the diagonal), and its transpose
    b1[3] += q * dt_s**2 / 2.0
    out[2:4], out[6:8] = b1[0:2], b1[2:4]
    out[8], out[12], out[9], out[13] = b1[0], b1[1], b1[2], b1[3]
    out[10:12], out[14:16] = P_rows[10:12], P_rows[14:16]  # C (+ q dt on the diagonal)
    out[10] += q * dt_s
    out[15] += q * dt_s
    return out


def predict_valid(
    w: Work,
    compact: Compact | None,
    dt_s: float | np.ndarray,
    q: float,
    coast: tuple[float | np.ndarray, float, float] | None = None,
) -> None:
    """:func:`predict` the valid tracks of ``w`` in place; empty slots hold NaN as they are.

    ``compact``, the gathered valid tracks of the state ``w`` copies (None to gather them),
    spares the gather. ``dt_s`` [s] may be (N,), one step per world (per-world clocks); the
    worlds whose step is not > 0 are left as they are. ``coast`` (t [s], scalar or (N,);
    after [s]; factor): the tracks last seen more than ``after`` before t are predicted with
    ``factor`` q (None, or a factor of 1: every track with q).
    """
    per_world = np.ndim(dt_s) > 0
    if not per_world and not dt_s > 0.0:
        return
    if compact is None:
        flat = np.flatnonzero(w.track_id >= 0)
        x_rows, P_rows = np.take(w.xf, flat, axis=0).T, np.take(w.P16, flat, axis=0).T
    else:
        flat, x_rows, P_rows = compact.flat, compact.x_rows, compact.P_rows
    if per_world:
        dt_rows = dt_s[flat // w.capacity]
        moved = dt_rows > 0.0
        flat, x_rows, P_rows, dt_s = flat[moved], x_rows[:, moved], P_rows[:, moved], dt_rows[moved]
    if flat.size == 0:
        return
    if coast is not None and coast[2] > 1.0:
        t_now, after_s, factor = coast
        t_rows = t_now[flat // w.capacity] if np.ndim(t_now) > 0 else t_now
        since = t_rows - w.last_seen_s.reshape(-1)[flat]
        q = np.where(since > after_s, factor * q, q)
    x_new, P_new = _predict_rows(x_rows, P_rows, dt_s, q)
    w.xf[flat] = x_new.T
    w.P16[flat] = P_new.T
