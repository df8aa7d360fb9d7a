"""numba-compiled backstepping law, one world at a time, for any batch size N.

:func:`mecanav.control.backstepping.backstepping_torque` is the reference: this kernel repeats
its arithmetic operation for operation, so the two agree to the last bit except through
``tanh`` in the wheel friction (numpy's vectorized ``tanh`` and the C library's differ by at
most one unit in the last place). Rows are computed one after another, so world i's torques
never depend on N. The row function is compiled without numba's reference counting
(``_nrt=False``: it allocates nothing), so a call does not count its six arrays up and down.
"""

from __future__ import annotations

import numba
import numpy as np

from mecanav.control.backstepping import BacksteppingGains
from mecanav.model.compiled import kernel_array
from mecanav.model.params import RobotParams
from mecanav.types import Reference

TWO_PI = 2 * np.pi

# Layout of the constants vector the kernel reads (see controller_constants()). The kernel
# reads only this module's names, so its disk cache is renewed whenever this file changes.
K1, K2 = 0, 3
MBAR, IBAR, SATURATE, TLIMIT, TSCALE = 6, 7, 8, 9, 10
INV_R, LEVER, BV, TC, INV_EPS, INV_L2 = 11, 12, 13, 14, 15, 16
MP, HX, HY, OFFSET = 17, 18, 19, 20
N_CONSTANTS = 21


def controller_constants(gains: BacksteppingGains, params: RobotParams) -> np.ndarray:
    """Gains and robot constants as the float vector (21,) the kernel reads."""
    r = params.wheel_radius_m
    offset = bool(params.com_offset_x_m or params.com_offset_y_m)
    g = np.array(
        [
            *gains.k1,
            *gains.k2,
            params.mass_bar_kg,
            params.inertia_bar_kg_m2,
            1.0 if gains.saturate else 0.0,
            params.max_wheel_torque_nm,
            0.25 * r * r,
            1.0 / r,
            params.lever_m,
            params.viscous_friction_nm_s,
            params.coulomb_friction_nm,
            1.0 / params.coulomb_smoothing_rad_s,
            1.0 / params.lever_m**2,
            params.platform_mass_kg,
            params.com_offset_x_m,
            params.com_offset_y_m,
            1.0 if offset else 0.0,
        ]
    )
    g.setflags(write=False)
    return g


@numba.njit(cache=True, _nrt=False)
def _friction(w: float, g: np.ndarray) -> float:
    """b_v w + tau_c tanh(w / epsilon) at one wheel [N m]."""
    return g[BV] * w + g[TC] * np.tanh(w * g[INV_EPS])


@numba.njit(cache=True, _nrt=False)
def _torque_row(
    st: np.ndarray,
    pose: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    g: np.ndarray,
    out: np.ndarray,
) -> None:
    """Wheel torques of one world into ``out`` (4,), as ``backstepping_torque`` computes them."""
    th, xd, yd, thd = st[2], st[3], st[4], st[5]
    c, s = np.cos(th), np.sin(th)
    e0 = st[0] - pose[0]
    e1 = st[1] - pose[1]
    e2 = np.pi - ((np.pi - (st[2] - pose[2])) % TWO_PI)
    al0 = vel[0] - g[K1] * e0
    al1 = vel[1] - g[K1 + 1] * e1
    al2 = vel[2] - g[K1 + 2] * e2
    z0, z1, z2 = xd - al0, yd - al1, thd - al2
    ad0 = acc[0] - g[K1] * (xd - vel[0])
    ad1 = acc[1] - g[K1 + 1] * (yd - vel[1])
    ad2 = acc[2] - g[K1 + 2] * (thd - vel[2])
    m0, m1, m2 = ad0 * g[MBAR], ad1 * g[MBAR], ad2 * g[IBAR]
    offset = g[OFFSET] != 0.0
    mp, hx, hy = g[MP], g[HX], g[HY]
    if offset:
        m13 = -mp * (hx * s + hy * c)
        m23 = mp * (hx * c - hy * s)
        m0 = m0 + m13 * ad2
        m1 = m1 + m23 * ad2
        m2 = m2 + (m13 * ad0 + m23 * ad1)
    q0 = (m0 - e0) - g[K2] * z0
    q1 = (m1 - e1) - g[K2 + 1] * z1
    q2 = (m2 - e2) - g[K2 + 2] * z2
    # friction at the wheels, as a generalized force
    inv_r, lever = g[INV_R], g[LEVER]
    b0 = c * xd + s * yd
    b1 = c * yd - s * xd
    a, b, lw = b0 - b1, b0 + b1, lever * thd
    f0 = _friction((a - lw) * inv_r, g)
    f1 = _friction((b + lw) * inv_r, g)
    f2 = _friction((b - lw) * inv_r, g)
    f3 = _friction((a + lw) * inv_r, g)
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
    b2 = q2 * g[INV_L2]
    a, b, lw = b0 - b1, b0 + b1, lever * b2
    scale = g[TSCALE]
    t0 = ((a - lw) * inv_r) * scale
    t1 = ((b + lw) * inv_r) * scale
    t2 = ((b - lw) * inv_r) * scale
    t3 = ((a + lw) * inv_r) * scale
    if g[SATURATE] != 0.0:
        peak = max(max(abs(t0), abs(t1)), max(abs(t2), abs(t3)))
        f = min(1.0, g[TLIMIT] / max(peak, 1e-12))
        t0, t1, t2, t3 = t0 * f, t1 * f, t2 * f, t3 * f
    out[0], out[1], out[2], out[3] = t0, t1, t2, t3


@numba.njit(cache=True)
def torque_rows(
    state: np.ndarray,
    pose: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    g: np.ndarray,
) -> np.ndarray:
    """Wheel torques (N, 4) for states (N, 6) and reference rows (N, 3) each."""
    n = state.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        _torque_row(state[i], pose[i], vel[i], acc[i], g, out[i])
    return out


def _rows(x: np.ndarray, n: int) -> np.ndarray:
    """A reference array as the kernel's (N, 3) array type (broadcast rows are copied)."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (n, 3):
        x = np.broadcast_to(x, (n, 3))
    return kernel_array(x, 3)


def law_constants(gains: BacksteppingGains, params: RobotParams) -> np.ndarray:
    """:func:`controller_constants`, made once per (gains, params) and kept on ``params``."""
    last = params.__dict__.get("_backstepping_last")  # (gains, constants) of the last call
    if last is not None and last[0] is gains:  # (one `is`: hashing the gains costs more)
        return last[1]
    cache = params.__dict__.setdefault("_backstepping_constants", {})
    g = cache.get(gains)
    if g is None:
        g = cache[gains] = controller_constants(gains, params)
    params.__dict__["_backstepping_last"] = (gains, g)
    return g


def backstepping_torque_compiled(
    state: np.ndarray, ref: Reference, gains: BacksteppingGains, params: RobotParams
) -> np.ndarray:
    """Wheel torques [N m] (N, 4) that track ``ref`` from ``state`` (N, 6), compiled."""
    g = law_constants(gains, params)
    state = kernel_array(state, 6)
    n = state.shape[0]
    return torque_rows(
        state,
        _rows(ref.pose, n),
        _rows(ref.velocity, n),
        _rows(ref.acceleration, n),
        g,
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
