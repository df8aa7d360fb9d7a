"""numba kernel of the wheel monitor's observation step (one loop over worlds).

:meth:`mecanav.control.reallocation.WheelMonitor._observe` is the reference: the kernel repeats
its arithmetic for one world at a time — the residual at the state midway, the windowed sums,
the per-wheel least-squares fit and the correction — in the same order, so the two agree to the
last place but for ``cos``/``sin``/``tanh``, which the C library may round differently from
numpy. It is imported on a monitor's first compiled step, so importing the package does not
load numba; the kernel is cached on disk (``cache=True``) and :func:`warm` compiles or loads it.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from mecanav.model import compiled as dyn

# Layout of the options vector the kernel reads (WheelMonitor.kernel_options).
O_MIN_SAMPLES, O_MIN_CHANGE, O_MIN_FIT, O_MIN_RESIDUAL, O_FLOOR, O_DEAD = range(6)


@njit(cache=True, _nrt=False)
def _residual_row(
    s0: np.ndarray, s1: np.ndarray, tau: np.ndarray, eta: np.ndarray, period: float,
    mass: float, k: np.ndarray, body: np.ndarray, delivered: np.ndarray, command: np.ndarray,
    eff: np.ndarray,
) -> None:  # fmt: skip
    """One world's body-frame force residual (3,), nominal delivered torques (4,) and commanded
    body force (3,), written into body, delivered and command; eff (4,) is scratch."""
    th = 0.5 * (s0[2] + s1[2])
    xd, yd, thd = 0.5 * (s0[3] + s1[3]), 0.5 * (s0[4] + s1[4]), 0.5 * (s0[5] + s1[5])
    for j in range(4):
        eff[j] = eta[j] * tau[j]
    a0, a1, a2 = dyn._accelerations(th, xd, yd, thd, eff, k)
    m0 = (s1[3] - s0[3]) / period - a0
    m1 = (s1[4] - s0[4]) / period - a1
    m2 = (s1[5] - s0[5]) / period - a2
    c, s = math.cos(th), math.sin(th)
    f0, f1, f2 = m0 * mass, m1 * mass, m2 * k[dyn.INERTIA_I]
    if k[dyn.OFFSET] != 0.0:
        mp, hx, hy = k[dyn.MP], k[dyn.HX], k[dyn.HY]
        m13, m23 = -mp * (hx * s + hy * c), mp * (hx * c - hy * s)
        f0, f1, f2 = f0 + m13 * m2, f1 + m23 * m2, f2 + (m13 * m0 + m23 * m1)
    body[0], body[1], body[2] = c * f0 + s * f1, c * f1 - s * f0, f2
    # wheel speeds (1/r) J0 Rᵀ q̇ at the midpoint, then the envelope
    bx, by = c * xd + s * yd, c * yd - s * xd
    lw = k[dyn.LEVER] * thd
    inv_r, lever = k[dyn.INV_R], k[dyn.LEVER] / k[dyn.R]
    speeds = ((bx - by - lw) * inv_r, (bx + by + lw) * inv_r,
              (bx + by - lw) * inv_r, (bx - by + lw) * inv_r)  # fmt: skip
    for j in range(4):
        delivered[j] = dyn.envelope(speeds[j], tau[j], k)
    e0, e1, e2, e3 = (eta[0] * delivered[0], eta[1] * delivered[1],
                      eta[2] * delivered[2], eta[3] * delivered[3])  # fmt: skip
    command[0] = ((e0 * inv_r + e1 * inv_r) + e2 * inv_r) + e3 * inv_r
    command[1] = ((e0 * -inv_r + e1 * inv_r) + e2 * inv_r) + e3 * -inv_r
    command[2] = ((e0 * -lever + e1 * lever) + e2 * -lever) + e3 * lever


@njit(cache=True)
def observe_kernel(
    prev_state: np.ndarray, state: np.ndarray, prev_tau: np.ndarray, eta: np.ndarray,
    s_gg: np.ndarray, s_gd: np.ndarray, s_dd: np.ndarray, s_qq: np.ndarray,
    samples: np.ndarray, detected: np.ndarray, t_s: float, period: float, decay: float,
    b2: float, mass: float, opts: np.ndarray, k: np.ndarray,
) -> None:  # fmt: skip
    """The monitor's observation of every world, updating the state arrays in place.

    Args:
        prev_state: (N, 6) state at the previous tick.
        state: (N, 6) state now.
        prev_tau: (N, 4) torques commanded at the previous tick [N m].
        eta: (N, 4) believed effectiveness (updated).
        s_gg: (N, 4) windowed sum of p_i² (updated).
        s_gd: (N, 4) windowed sum of p_i b_i·residual (updated).
        s_dd: (N,) windowed sum of |residual|² (updated).
        s_qq: (N,) windowed sum of |commanded force|² (updated).
        samples: (N,) int64 ticks since the last correction (updated).
        detected: (N, 4) time of each wheel's first correction [s], NaN never (updated).
        t_s: Time now [s].
        period: Control period [s].
        decay: The window's factor per tick.
        b2: |b_i|², the same for every wheel.
        mass: The platform's total mass m̄ [kg].
        opts: The thresholds, :attr:`mecanav.control.reallocation.WheelMonitor.kernel_options`.
        k: The robot's constants (:func:`mecanav.model.compiled.constants`).
    """
    body, delivered, command = np.empty(3), np.empty(4), np.empty(3)
    fit, change, eff = np.empty(4), np.empty(4), np.empty(4)
    for n in range(state.shape[0]):
        observe_world(n, prev_state, state, prev_tau, eta, s_gg, s_gd, s_dd, s_qq, samples,
                      detected, t_s, period, decay, b2, mass, opts, k, body, delivered,
                      command, fit, change, eff)  # fmt: skip


@njit(cache=True, _nrt=False)
def observe_world(
    n: int, prev_state: np.ndarray, state: np.ndarray, prev_tau: np.ndarray, eta: np.ndarray,
    s_gg: np.ndarray, s_gd: np.ndarray, s_dd: np.ndarray, s_qq: np.ndarray,
    samples: np.ndarray, detected: np.ndarray, t_s: float, period: float, decay: float,
    b2: float, mass: float, opts: np.ndarray, k: np.ndarray, body: np.ndarray,
    delivered: np.ndarray, command: np.ndarray, fit: np.ndarray, change: np.ndarray,
    eff: np.ndarray,
) -> None:  # fmt: skip
    """World n of :func:`observe_kernel` (its arguments, then six scratch arrays: body (3,),
    delivered (4,), command (3,), fit (4,), change (4,) and eff (4,)); compiled without
    reference counting (``_nrt=False``: it allocates nothing)."""
    inv_r, lever = k[dyn.INV_R], k[dyn.LEVER] / k[dyn.R]
    _residual_row(prev_state[n], state[n], prev_tau[n], eta[n], period, mass, k, body,
                  delivered, command, eff)  # fmt: skip
    proj = ((body[0] * inv_r + body[1] * -inv_r) + body[2] * -lever,
            (body[0] * inv_r + body[1] * inv_r) + body[2] * lever,
            (body[0] * inv_r + body[1] * inv_r) + body[2] * -lever,
            (body[0] * inv_r + body[1] * -inv_r) + body[2] * lever)  # fmt: skip
    dd = decay * s_dd[n] + ((body[0] * body[0] + body[1] * body[1]) + body[2] * body[2])
    qq = decay * s_qq[n] + (
        (command[0] * command[0] + command[1] * command[1]) + command[2] * command[2]
    )
    s_dd[n], s_qq[n] = dd, qq
    samples[n] += 1
    for j in range(4):
        s_gg[n, j] = decay * s_gg[n, j] + delivered[j] * delivered[j]
        s_gd[n, j] = decay * s_gd[n, j] + delivered[j] * proj[j]
        energy = b2 * s_gg[n, j]
        change[j] = s_gd[n, j] / (b2 * s_gg[n, j]) if energy > 0 else 0.0
        ok = energy > 0 and dd > 0
        fit[j] = s_gd[n, j] * s_gd[n, j] / max(energy * dd, 1e-300) if ok else 0.0
    best = 0
    for j in range(1, 4):
        if fit[j] > fit[best]:
            best = j
    floor = opts[O_FLOOR] ** 2 * (1 - decay ** samples[n]) / (1 - decay)
    act = (
        samples[n] >= opts[O_MIN_SAMPLES]
        and dd > opts[O_MIN_RESIDUAL] ** 2 * qq
        and dd > floor
        and fit[best] >= opts[O_MIN_FIT]
        and abs(change[best]) >= opts[O_MIN_CHANGE]
        and eta[n, best] > 0.0
    )
    if not act:
        return
    new = min(max(eta[n, best] + change[best], 0.0), 1.0)
    eta[n, best] = 0.0 if new < opts[O_DEAD] else new
    if math.isnan(detected[n, best]):
        detected[n, best] = t_s
    for j in range(4):
        s_gg[n, j], s_gd[n, j] = 0.0, 0.0
    s_dd[n], s_qq[n], samples[n] = 0.0, 0.0, 0


def warm() -> float:
    """Compile (or load from the disk cache) the kernel; returns the seconds it took."""
    from mecanav.control.reallocation import ReallocationOptions, WheelMonitor
    from mecanav.model.params import RobotParams

    t0 = time.perf_counter()
    z4, z1 = np.zeros((1, 4)), np.zeros(1)
    observe_kernel(
        np.zeros((1, 6)), np.zeros((1, 6)), z4.copy(), np.ones((1, 4)), z4.copy(), z4.copy(),
        z1.copy(), z1.copy(), np.zeros(1, dtype=np.int64), np.full((1, 4), np.nan), 0.0, 0.02,
        0.8, 1.0, 1.0, WheelMonitor(ReallocationOptions(), RobotParams(), 0.02).kernel_options,
        dyn.constants(RobotParams()),
    )  # fmt: skip
    return time.perf_counter() - t0
