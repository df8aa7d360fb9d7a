"""numba-compiled backstepping law, one world at a time, for any batch size N.

:func:`mecanav.control.backstepping.backstepping_torque` is the reference: this kernel repeats
its arithmetic operation for operation, so the two agree to the last bit except through
``tanh`` in the wheel friction (numpy's vectorized ``tanh`` and the C library's differ by at
most one unit in the last place). Rows are computed one after another, so world i's torques
never depend on N.
"""

from __future__ import annotations

import numba
import numpy as np

from mecanav.control.backstepping import BacksteppingGains
from mecanav.model.compiled import (
    BV,
    HX,
    HY,
    INV_EPS,
    INV_L2,
    INV_R,
    LEVER,
    MP,
    OFFSET,
    TC,
    constants,
)
from mecanav.model.params import RobotParams
from mecanav.types import Reference

TWO_PI = 2 * np.pi


def gain_vector(gains: BacksteppingGains, params: RobotParams) -> np.ndarray:
    """K1 (3), K2 (3), mass m̄, yaw inertia Ī, saturate flag and torque limit as one vector."""
    return np.array(
        [
            *gains.k1,
            *gains.k2,
            params.mass_bar_kg,
            params.inertia_bar_kg_m2,
            1.0 if gains.saturate else 0.0,
            params.max_wheel_torque_nm,
            0.25 * params.wheel_radius_m * params.wheel_radius_m,
        ]
    )


@numba.njit(cache=True)
def _friction(w: float, k: np.ndarray) -> float:
    """b_v w + tau_c tanh(w / epsilon) at one wheel [N m]."""
    return k[BV] * w + k[TC] * np.tanh(w * k[INV_EPS])


@numba.njit(cache=True)
def _torque_row(
    st: np.ndarray,
    pose: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    g: np.ndarray,
    k: np.ndarray,
    out: np.ndarray,
) -> None:
    """Wheel torques of one world into ``out`` (4,), as ``backstepping_torque`` computes them."""
    th, xd, yd, thd = st[2], st[3], st[4], st[5]
    c, s = np.cos(th), np.sin(th)
    e0 = st[0] - pose[0]
    e1 = st[1] - pose[1]
    e2 = np.pi - ((np.pi - (st[2] - pose[2])) % TWO_PI)
    al0 = vel[0] - g[0] * e0
    al1 = vel[1] - g[1] * e1
    al2 = vel[2] - g[2] * e2
    z0, z1, z2 = xd - al0, yd - al1, thd - al2
    ad0 = acc[0] - g[0] * (xd - vel[0])
    ad1 = acc[1] - g[1] * (yd - vel[1])
    ad2 = acc[2] - g[2] * (thd - vel[2])
    m0, m1, m2 = ad0 * g[6], ad1 * g[6], ad2 * g[7]
    offset = k[OFFSET] != 0.0
    mp, hx, hy = k[MP], k[HX], k[HY]
    if offset:
        m13 = -mp * (hx * s + hy * c)
        m23 = mp * (hx * c - hy * s)
        m0 = m0 + m13 * ad2
        m1 = m1 + m23 * ad2
        m2 = m2 + (m13 * ad0 + m23 * ad1)
    q0 = (m0 - e0) - g[3] * z0
    q1 = (m1 - e1) - g[4] * z1
    q2 = (m2 - e2) - g[5] * z2
    # friction at the wheels, as a generalized force
    inv_r, lever = k[INV_R], k[LEVER]
    b0 = c * xd + s * yd
    b1 = c * yd - s * xd
    a, b, lw = b0 - b1, b0 + b1, lever * thd
    f0 = _friction((a - lw) * inv_r, k)
    f1 = _friction((b + lw) * inv_r, k)
    f2 = _friction((b - lw) * inv_r, k)
    f3 = _friction((a + lw) * inv_r, k)
    s14, s23 = f0 + f3, f1 + f2
    o0 = (s14 + s23) * inv_r
    o1 = (s23 - s14) * inv_r
    o2 = (lever * ((f1 + f3) - (f0 + f2))) * inv_r
    q0 = q0 + (c * o0 - s * o1)
    q1 = q1 + (s * o0 + c * o1)
    q2 = q2 + o2
    if offset:
        w = mp * thd * al2
        q0 = q0 + (-w) * (hx * c - hy * s)
        q1 = q1 + (-w) * (hx * s + hy * c)
        q2 = q2 + 0.0
    # minimum-norm wheel torques
    b0 = c * q0 + s * q1
    b1 = c * q1 - s * q0
    b2 = q2 * k[INV_L2]
    a, b, lw = b0 - b1, b0 + b1, lever * b2
    scale = g[10]
    t0 = ((a - lw) * inv_r) * scale
    t1 = ((b + lw) * inv_r) * scale
    t2 = ((b - lw) * inv_r) * scale
    t3 = ((a + lw) * inv_r) * scale
    if g[8] != 0.0:
        peak = max(max(abs(t0), abs(t1)), max(abs(t2), abs(t3)))
        f = min(1.0, g[9] / max(peak, 1e-12))
        t0, t1, t2, t3 = t0 * f, t1 * f, t2 * f, t3 * f
    out[0], out[1], out[2], out[3] = t0, t1, t2, t3


@numba.njit(cache=True)
def torque_rows(
    state: np.ndarray,
    pose: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    g: np.ndarray,
    k: np.ndarray,
) -> np.ndarray:
    """Wheel torques (N, 4) for states (N, 6) and reference rows (N, 3) each."""
    n = state.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        _torque_row(state[i], pose[i], vel[i], acc[i], g, k, out[i])
    return out


def _rows(x: np.ndarray, n: int) -> np.ndarray:
    """A reference array as a C-contiguous float (N, 3) array (broadcast rows are copied)."""
    return np.ascontiguousarray(np.broadcast_to(x, (n, 3)), dtype=np.float64)


def backstepping_torque_compiled(
    state: np.ndarray, ref: Reference, gains: BacksteppingGains, params: RobotParams
) -> np.ndarray:
    """Wheel torques [N m] (N, 4) that track ``ref`` from ``state`` (N, 6), compiled."""
    g = params.__dict__.get("_backstepping_gains")
    if g is None or g[0] is not gains:
        g = (gains, gain_vector(gains, params))
        params.__dict__["_backstepping_gains"] = g
    state = np.ascontiguousarray(state, dtype=np.float64)
    n = state.shape[0]
    return torque_rows(
        state,
        _rows(ref.pose, n),
        _rows(ref.velocity, n),
        _rows(ref.acceleration, n),
        g[1],
        constants(params),
    )


def warm() -> float:
    """Compile (or load from the disk cache) the controller kernel; returns the seconds it took."""
    import time

    t0 = time.perf_counter()
    z = np.zeros((1, 3))
    backstepping_torque_compiled(
        np.zeros((1, 6)), Reference(z, z, z), BacksteppingGains(), RobotParams()
    )
    return time.perf_counter() - t0
