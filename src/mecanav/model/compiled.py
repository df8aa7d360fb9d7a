"""numba-compiled RK4 kernels of the dynamics, one world at a time, for any batch size N.

:mod:`mecanav.model.dynamics` is the reference: these kernels repeat its arithmetic operation
for operation (same operands, same order, no fused multiply-add, no fast-math), one row after
another, so world i's result never depends on N. The only difference from the reference is
``tanh``: numpy's vectorized ``tanh`` and the C library's differ by at most one unit in the last
place, so the two paths agree to about 1e-16 per step, not bit for bit.

The row functions (a world's step and what it calls) are compiled without numba's reference
counting (``_nrt=False``): they allocate nothing, and with it every call counted its array
arguments up and down, atomic operations that cost a tick of a thousand worlds more than the
arithmetic of some of the calls (see :mod:`mecanav.control.actuation_compiled`).

The kernels are compiled on first call and cached on disk (``cache=True``, in the package's
``__pycache__`` or numba's user cache folder); :func:`warm` compiles or loads them ahead of time.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from mecanav.model.params import RobotParams

# Layout of the constants vector that the kernels read (see constants()).
R, INV_R, LEVER, INV_M, INV_I, INERTIA_I = 0, 1, 2, 3, 4, 5
BV, TC, INV_EPS, TMAX, TSLOPE = 6, 7, 8, 9, 10
MP, HX, HY, OFFSET, INV_L2 = 11, 12, 13, 14, 15
N_CONSTANTS = 16


def constants(params: RobotParams) -> np.ndarray:
    """The robot's constants as the float vector (16,) the kernels read, kept on ``params``."""
    k = params.__dict__.get("_kernel_constants")
    if k is None:
        k = np.zeros(N_CONSTANTS)
        r = params.wheel_radius_m
        k[R], k[INV_R], k[LEVER] = r, 1.0 / r, params.lever_m
        k[INV_M], k[INV_I] = 1.0 / params.mass_bar_kg, 1.0 / params.inertia_bar_kg_m2
        k[INERTIA_I] = params.inertia_bar_kg_m2
        k[BV], k[TC] = params.viscous_friction_nm_s, params.coulomb_friction_nm
        k[INV_EPS] = 1.0 / params.coulomb_smoothing_rad_s
        k[TMAX] = params.max_wheel_torque_nm
        k[TSLOPE] = params.max_wheel_torque_nm * (1.0 / params.max_wheel_speed_rad_s)
        k[MP], k[HX], k[HY] = (
            params.platform_mass_kg,
            params.com_offset_x_m,
            params.com_offset_y_m,
        )
        k[OFFSET] = 1.0 if (params.com_offset_x_m or params.com_offset_y_m) else 0.0
        k[INV_L2] = 1.0 / params.lever_m**2
        k.setflags(write=False)
        params.__dict__["_kernel_constants"] = k
    return k


@numba.njit(cache=True, _nrt=False)
def envelope(w: float, tau: float, k: np.ndarray) -> float:
    """The motor's torque-speed envelope applied to ``tau`` at wheel speed ``w`` [N m]."""
    tmax = k[TMAX]
    tr = w * k[TSLOPE]
    upper = min(max(tmax - tr, 0.0), tmax)
    lower = max(min(-tmax - tr, 0.0), -tmax)
    return min(max(tau, lower), upper)


@numba.njit(cache=True, _nrt=False)
def _net_torque(w: float, tau: float, k: np.ndarray) -> float:
    """Motor envelope applied to ``tau`` at wheel speed ``w``, minus wheel friction [N m]."""
    return envelope(w, tau, k) - (k[BV] * w + k[TC] * np.tanh(w * k[INV_EPS]))


@numba.njit(cache=True, _nrt=False)
def _accelerations(
    th: float, xd: float, yd: float, thd: float, tau: np.ndarray, k: np.ndarray
) -> tuple[float, float, float]:
    """q̈ of one world, as ``dynamics.accelerations`` computes it."""
    c, s = np.cos(th), np.sin(th)
    cp, cm = c + s, c - s
    lw = k[LEVER] * thd
    p = cp * xd - cm * yd
    q = cm * xd + cp * yd
    inv_r = k[INV_R]
    n0 = _net_torque((p - lw) * inv_r, tau[0], k)
    n1 = _net_torque((q + lw) * inv_r, tau[1], k)
    n2 = _net_torque((q - lw) * inv_r, tau[2], k)
    n3 = _net_torque((p + lw) * inv_r, tau[3], k)
    a14 = n0 + n3
    a23 = n1 + n2
    r0 = (cp * a14 + cm * a23) * inv_r
    r1 = (cp * a23 - cm * a14) * inv_r
    r2 = (k[LEVER] * ((n1 + n3) - (n0 + n2))) * inv_r
    inv_m = k[INV_M]
    if k[OFFSET] == 0.0:
        return r0 * inv_m, r1 * inv_m, r2 * k[INV_I]
    mp, hx, hy = k[MP], k[HX], k[HY]
    w2 = mp * (thd * thd)
    r0 = r0 - (-w2) * (hx * c - hy * s)
    r1 = r1 - (-w2) * (hx * s + hy * c)
    m13 = -mp * (hx * s + hy * c)
    m23 = mp * (hx * c - hy * s)
    schur = k[INERTIA_I] - (m13 * m13 + m23 * m23) * inv_m
    acc_th = (r2 - (m13 * r0 + m23 * r1) * inv_m) / schur
    return (r0 - m13 * acc_th) * inv_m, (r1 - m23 * acc_th) * inv_m, acc_th


@numba.njit(cache=True, _nrt=False)
def _rk4_row(s: np.ndarray, tau: np.ndarray, dt: float, k: np.ndarray) -> None:
    """One classic RK4 step of one world's state ``s`` (6,), in place."""
    h = 0.5 * dt
    a1 = _accelerations(s[2], s[3], s[4], s[5], tau, k)
    v1 = (s[3], s[4], s[5])
    a2 = _accelerations(
        s[2] + h * v1[2], s[3] + h * a1[0], s[4] + h * a1[1], s[5] + h * a1[2], tau, k
    )
    v2 = (s[3] + h * a1[0], s[4] + h * a1[1], s[5] + h * a1[2])
    a3 = _accelerations(
        s[2] + h * v2[2], s[3] + h * a2[0], s[4] + h * a2[1], s[5] + h * a2[2], tau, k
    )
    v3 = (s[3] + h * a2[0], s[4] + h * a2[1], s[5] + h * a2[2])
    a4 = _accelerations(
        s[2] + dt * v3[2], s[3] + dt * a3[0], s[4] + dt * a3[1], s[5] + dt * a3[2], tau, k
    )
    v4 = (s[3] + dt * a3[0], s[4] + dt * a3[1], s[5] + dt * a3[2])
    w = dt / 6.0
    d0 = v1[0] + 2.0 * (v2[0] + v3[0]) + v4[0]
    d1 = v1[1] + 2.0 * (v2[1] + v3[1]) + v4[1]
    d2 = v1[2] + 2.0 * (v2[2] + v3[2]) + v4[2]
    d3 = a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0]
    d4 = a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1]
    d5 = a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2]
    s[0] = s[0] + w * d0
    s[1] = s[1] + w * d1
    s[2] = s[2] + w * d2
    s[3] = s[3] + w * d3
    s[4] = s[4] + w * d4
    s[5] = s[5] + w * d5


@numba.njit(cache=True)
def rk4_steps(
    state: np.ndarray, tau: np.ndarray, dt: float, substeps: int, k: np.ndarray
) -> np.ndarray:
    """``substeps`` RK4 steps of dt [s] for every world, torques ``tau`` (N, 4) held.

    Args:
        state: States (N, 6), C-contiguous float64.
        tau: Commanded wheel torques (N, 4) [N m], C-contiguous float64.
        dt: Step [s].
        substeps: Number of steps.
        k: The robot's constants, from :func:`constants`.

    Returns:
        The new states (N, 6); ``state`` is left unchanged.
    """
    out = state.copy()
    for i in range(out.shape[0]):
        row = out[i]
        torque = tau[i]
        for _ in range(substeps):
            _rk4_row(row, torque, dt, k)
    return out


def kernel_array(x: np.ndarray, width: int) -> np.ndarray:
    """``x`` as a writable C-contiguous float64 (N, width) array, copied only when it is not one.

    The kernels are compiled for exactly this array type, so that no other input layout
    (strided, read-only, broadcast) triggers a second compilation.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 2 and x.shape[1] == width and x.flags.c_contiguous and x.flags.writeable:
        return x
    out = np.empty((x.shape[0] if x.ndim == 2 else 1, width))
    out[...] = x
    return out


def advance(
    state: np.ndarray, tau: np.ndarray, dt: float, substeps: int, params: RobotParams
) -> np.ndarray:
    """``substeps`` RK4 steps of dt [s] with the compiled kernel; shapes (N, 6) and (N, 4)."""
    return rk4_steps(
        kernel_array(state, 6),
        kernel_array(tau, 4),
        float(dt),
        int(substeps),
        constants(params),
    )


def warm() -> float:
    """Compile (or load from the disk cache) the dynamics kernels; returns the seconds it took."""
    t0 = time.perf_counter()
    advance(np.zeros((1, 6)), np.zeros((1, 4)), 0.02, 1, RobotParams())
    return time.perf_counter() - t0
