"""numba kernel of one tick's actuation: control law, wheel monitor and RK4 in one call.

:func:`act_kernel` runs, world after world, the same row functions as the three separate
kernels — the backstepping law's :func:`mecanav.control.compiled._torque_row`, the wheel
monitor's :func:`mecanav.control.reallocation_compiled.observe_world` and the dynamics'
:func:`mecanav.model.compiled._rk4_row` — on the same numbers in the same order, so its results
are theirs bit for bit; only the dispatch from Python happens once instead of three times.
The wheel monitor's state between ticks is one float block per world (columns below) and its
evidence count; the kernel writes the new block, counts and states into arrays the caller
hands it (no array is then boxed for Python on return, about a microsecond apiece) and never
changes the ones it reads.
The loops over worlds (:func:`_act_rows`) and the row functions they call are compiled
without numba's reference counting: with it, each world's row views and calls counted about
twenty arrays up and down (atomic operations), about a fifth of the kernel's time
at N = 1024.
:func:`act_kernel_threads` is the same kernel with the worlds cut into contiguous spans run on
numba's threads (:mod:`mecanav.threads`), bit for bit the serial kernel's results.
It is imported on first use, so importing the package does not load numba.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit, prange

from mecanav.control.compiled import _torque_row
from mecanav.control.reallocation_compiled import observe_world
from mecanav.model.compiled import _rk4_row
from mecanav.threads import MIN_WORLDS, spans

# Columns of the block (N, W): the state the torques were computed from (the monitor's
# previous state at the next tick), the torques, then the monitor's arrays.
STATE, TAU, ETA, GG, GD, DD, QQ, DET = 0, 6, 10, 14, 18, 22, 23, 24
W = 28

OK, REALLOCATE, NOT_FINITE = 0, 1, 2
"""The kernel's status: integrated and finite; a wheel is believed degraded (the torques must
be reallocated and the state is not integrated); integrated, some world not finite."""

C_PERIOD, C_DECAY, C_B2, C_MASS, C_DT, C_NG, C_NOPTS, C_NK = range(8)
C_HEAD = 8
"""Entries of the head of the constants' block (:func:`constant_block`)."""


def constant_block(
    g: np.ndarray, period: float, decay: float, b2: float, mass: float, opts: np.ndarray,
    k: np.ndarray, dt: float,
) -> np.ndarray:  # fmt: skip
    """The kernel's constants in one float64 array (made once per actuation: each argument
    of a kernel costs its dispatch every call): the monitor's period [s], decay, |b_i|², m̄
    [kg], the RK4 step [s], the lengths of ``g``, ``opts`` and ``k``, then those three."""
    head = [period, decay, b2, mass, dt, len(g), len(opts), len(k)]
    return np.ascontiguousarray(np.concatenate([head, g, opts, k]), dtype=np.float64)


@njit(cache=True)
def _constants(c):  # fmt: skip
    """(g, opts, k) of the block of :func:`constant_block`, as views."""
    ng, no, nk = int(c[C_NG]), int(c[C_NOPTS]), int(c[C_NK])
    a = C_HEAD
    return c[a : a + ng], c[a + ng : a + ng + no], c[a + ng + no : a + ng + no + nk]


@njit(cache=True)
def act_kernel(
    state: np.ndarray, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray, old: np.ndarray,
    old_samples: np.ndarray, observe: bool, monitor: bool, t_s: float, c: np.ndarray,
    substeps: int, block: np.ndarray, samples: np.ndarray, nxt: np.ndarray,
) -> int:  # fmt: skip
    """Torques, the monitor's observation and the next state of every world, written into
    ``block``, ``samples`` and ``nxt`` (none of them an input array).

    Args:
        state: (N, 6) states now.
        pose: (N, 3) reference pose; vel, acc: its velocity and acceleration (N, 3) each.
        old: (N, W) the block of the previous tick (read only).
        old_samples: (N,) int64 the monitor's ticks of evidence at the previous tick.
        observe: Whether the monitor observes (False at its first tick).
        monitor: Whether there is a monitor (False: only the torques and the state).
        t_s: Time now [s].
        c: The constants (:func:`constant_block`): the control law's
            (:func:`mecanav.control.compiled.controller_constants`), the monitor's
            (:meth:`mecanav.control.reallocation.WheelMonitor.fused`), the robot's
            (:func:`mecanav.model.compiled.constants`) and the RK4 step [s].
        substeps: RK4 steps per tick.
        block: (N, W) the new block; samples: (N,) int64 the new evidence counts; nxt: (N, 6)
            the next states (the states now where the status is :data:`REALLOCATE`).

    Returns:
        The status: :data:`OK`, :data:`REALLOCATE` or :data:`NOT_FINITE`.
    """
    g, opts, k = _constants(c)
    scratch = (np.empty(3), np.empty(4), np.empty(3), np.empty(4), np.empty(4), np.empty(4))
    return _act_rows(
        state, pose, vel, acc, old, old_samples, observe, monitor, t_s, c, substeps, block,
        samples, nxt, g, opts, k, *scratch,
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _act_rows(
    state, pose, vel, acc, old, old_samples, observe, monitor, t_s, c, substeps, block, samples,
    nxt, g, opts, k, body, delivered, command, fit, change, eff,
):  # fmt: skip
    """The loops of :func:`act_kernel` (its arguments, then the constants' three parts and six
    scratch arrays), without reference counting: they allocate nothing (arrays are copied
    element by element, a slice assignment may allocate), and the row views and the calls
    of every world then count no array up and down."""
    n = state.shape[0]
    low = _act_span(
        0, n, state, pose, vel, acc, old, old_samples, observe, monitor, t_s, c, block,
        samples, nxt, g, opts, k, body, delivered, command, fit, change, eff,
    )  # fmt: skip
    if low:
        return REALLOCATE
    return OK if _rk4_span(0, n, c, substeps, block, nxt, k) else NOT_FINITE


@njit(cache=True, _nrt=False)
def _act_span(
    lo, hi, state, pose, vel, acc, old, old_samples, observe, monitor, t_s, c, block, samples,
    nxt, g, opts, k, body, delivered, command, fit, change, eff,
):  # fmt: skip
    """Worlds lo..hi-1 of :func:`_act_rows` up to the integration: their monitor blocks,
    evidence counts and torques, and ``nxt`` = their states now; returns whether a wheel of
    one of them is believed degraded. Each world reads and writes only its own rows."""
    period, decay, b2, mass = c[C_PERIOD], c[C_DECAY], c[C_B2], c[C_MASS]
    for i in range(lo, hi):
        samples[i] = old_samples[i]
    low = False
    prev_state, prev_tau = old[:, STATE:TAU], old[:, TAU:ETA]
    eta, s_gg, s_gd, s_dd, s_qq = (
        block[:, ETA:GG], block[:, GG:GD], block[:, GD:DD], block[:, DD], block[:, QQ]
    )  # fmt: skip
    detected = block[:, DET:W]
    for i in range(lo, hi):
        row = block[i]
        for j in range(W):
            row[j] = old[i, j]
        if monitor and observe:
            observe_world(
                i, prev_state, state, prev_tau, eta, s_gg, s_gd, s_dd, s_qq, samples, detected,
                t_s, period, decay, b2, mass, opts, k, body, delivered, command, fit, change,
                eff,
            )  # fmt: skip
        _torque_row(state[i], pose[i], vel[i], acc[i], g, row[TAU:ETA])
        for j in range(6):
            row[STATE + j] = state[i, j]
        if monitor:
            for j in range(4):
                low = low or row[ETA + j] < 1.0
    for i in range(lo, hi):
        for j in range(6):
            nxt[i, j] = state[i, j]
    return low


@njit(cache=True, _nrt=False)
def _rk4_span(lo, hi, c, substeps, block, nxt, k):  # fmt: skip
    """RK4 of worlds lo..hi-1 from ``nxt`` (their states now) under their torques of
    ``block``, in place; returns whether their new states are all finite."""
    dt = c[C_DT]
    finite = True
    for i in range(lo, hi):
        srow = nxt[i]
        torque = block[i, TAU:ETA]
        for _ in range(substeps):
            _rk4_row(srow, torque, dt, k)
        for j in range(6):
            finite = finite and math.isfinite(srow[j])
    return finite


@njit(cache=True, parallel=True)
def act_kernel_threads(
    state: np.ndarray, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray, old: np.ndarray,
    old_samples: np.ndarray, observe: bool, monitor: bool, t_s: float, c: np.ndarray,
    substeps: int, block: np.ndarray, samples: np.ndarray, nxt: np.ndarray, n_spans: int,
) -> int:  # fmt: skip
    """:func:`act_kernel` with the worlds cut into ``n_spans`` contiguous spans run on numba's
    threads (one region: each span its monitor blocks, torques and RK4, with its own scratch).

    Every world runs the same code on the same inputs as in the serial loop and writes only
    its own rows, so the results are the serial ones bit for bit, whatever the spans. Where a
    wheel of some world is believed degraded (:data:`REALLOCATE`) no state is integrated in
    the serial kernel; the spans integrate before they know, so ``nxt`` is then set back to
    the states now, as the serial kernel leaves it.
    """
    g, opts, k = _constants(c)
    n = state.shape[0]
    lows = np.zeros(n_spans, dtype=np.bool_)
    finite = np.ones(n_spans, dtype=np.bool_)
    for b in prange(n_spans):
        lo, hi = b * n // n_spans, (b + 1) * n // n_spans
        low = _act_span(
            lo, hi, state, pose, vel, acc, old, old_samples, observe, monitor, t_s, c, block,
            samples, nxt, g, opts, k, np.empty(3), np.empty(4), np.empty(3), np.empty(4),
            np.empty(4), np.empty(4),
        )  # fmt: skip
        lows[b] = low
        if not low:
            finite[b] = _rk4_span(lo, hi, c, substeps, block, nxt, k)
    for b in range(n_spans):
        if lows[b]:
            for i in range(n):
                for j in range(6):
                    nxt[i, j] = state[i, j]
            return REALLOCATE
    for b in range(n_spans):
        if not finite[b]:
            return NOT_FINITE
    return OK


def warm() -> float:
    """Compile (or load from the disk cache) the kernel; returns the seconds it took."""
    from mecanav.control.backstepping import BacksteppingGains
    from mecanav.control.compiled import controller_constants
    from mecanav.control.reallocation import ReallocationOptions, WheelMonitor
    from mecanav.model import compiled as dyn
    from mecanav.model.params import RobotParams

    t0 = time.perf_counter()
    params = RobotParams()
    period, decay, b2, mass, opts = WheelMonitor(ReallocationOptions(), params, 0.02).fused()
    z = np.zeros((1, 3))
    old = np.zeros((1, W))
    old[:, ETA:GG] = 1.0
    c = constant_block(
        controller_constants(BacksteppingGains(), params), period, decay, b2, mass, opts,
        dyn.constants(params), 0.02,
    )  # fmt: skip
    args = (
        np.zeros((1, 6)), z, z.copy(), z.copy(), old, np.zeros(1, dtype=np.int64), True, True,
        0.0, c, 1, np.empty((1, W)), np.empty(1, dtype=np.int64), np.empty((1, 6)),
    )  # fmt: skip
    act_kernel(*args)
    if spans(MIN_WORLDS) > 1:  # the threaded kernel too, when large batches will use it
        act_kernel_threads(*args, 2)
    return time.perf_counter() - t0
