"""The priority planner's kernel with its state packed: two blocks in, four arrays written.

:func:`plan_packed` is :func:`mecanav.planning.avoidance.priority_kernels.plan_batch` with the
planner state's float fields in one (N, NF) block and its choice and order in one (N, 2) int64
block, read and returned so: the worlds go through the same ``_plan_span`` on the same array
types (the state's columns are copied into contiguous arrays first), so the numbers are
``plan_batch``'s bit for bit. The new state and the tick's outputs are written into four
arrays the caller hands over (so that no array is boxed for Python on return, about a
microsecond apiece); the new state's fields are then views of those blocks (columns below),
which the next tick hands back as they are. The planner's ten constant arrays come in two
blocks made once (:func:`constant_blocks`; each argument costs its dispatch every call), of
which the kernel takes C-contiguous views of the types ``plan_batch`` is handed. Numba keys
a kernel's disk cache on its own file only: a change to the code ``_plan_span`` runs (in
``priority_kernels.py``, ``priority_rollouts.py`` or the reference sampler) leaves
:func:`plan_packed`'s cache as it was until this file changes too.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mecanav.planning.avoidance.priority_kernels import _outputs, _plan_span

# Columns of the float block: progress, rate, offset, lateral speed, hold time, the reference
# pose, velocity (also the state's reference velocity) and acceleration, the path direction.
PROGRESS, RATE, OFFSET, LATERAL, HELD, POSE, VEL, ACC, U = 0, 1, 2, 3, 4, 5, 8, 11, 14
NF = 16
CHOICE, ORDER = 0, 1
"""Columns of the int64 block."""
H_REF, H_POINTS, H_TS, H_SENSORS, H_CAND, H_ORDERS, H_ORDER_LEN, H_PRM, H_FLAGS = range(9)
N_HEAD = 9
"""Entries of the head of the constants' int64 block: the lengths of the arrays in them."""


def constant_blocks(
    ref: np.ndarray, points: np.ndarray, ts: np.ndarray, mount: np.ndarray,
    pointing: np.ndarray, cand_rate: np.ndarray, cand_lat: np.ndarray, orders: np.ndarray,
    prm: np.ndarray, flg: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The planner's constants (as ``plan_batch`` takes them) as (float64 block: ``ref``,
    ``points`` (P, 2), ``ts``, ``mount``, ``pointing`` (S,), ``cand_rate``, ``cand_lat`` (C,),
    ``prm``, flattened one after another; int64 block: the head of lengths, ``flg``, then
    ``orders`` (R, L) flattened)."""
    cf = np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in (
        ref, points, ts, mount, pointing, cand_rate, cand_lat, prm)])  # fmt: skip
    head = np.zeros(N_HEAD, dtype=np.int64)
    head[H_REF], head[H_POINTS], head[H_TS] = len(ref), len(points), len(ts)
    head[H_SENSORS], head[H_CAND] = len(mount), len(cand_rate)
    head[H_ORDERS], head[H_ORDER_LEN] = orders.shape
    head[H_PRM], head[H_FLAGS] = len(prm), len(flg)
    ci = np.concatenate([head, np.asarray(flg, np.int64), np.asarray(orders, np.int64).ravel()])
    return np.ascontiguousarray(cf), np.ascontiguousarray(ci)


@njit(cache=True)
def _constants(cf, ci):  # fmt: skip
    """The views (ref, points, ts, mount, pointing, cand_rate, cand_lat, orders, prm, flg)
    of the two blocks of :func:`constant_blocks`."""
    a = 0
    ref = cf[a : a + ci[H_REF]]
    a += ci[H_REF]
    points = cf[a : a + 2 * ci[H_POINTS]].reshape((ci[H_POINTS], 2))
    a += 2 * ci[H_POINTS]
    ts = cf[a : a + ci[H_TS]]
    a += ci[H_TS]
    mount = cf[a : a + ci[H_SENSORS]]
    a += ci[H_SENSORS]
    pointing = cf[a : a + ci[H_SENSORS]]
    a += ci[H_SENSORS]
    cand_rate = cf[a : a + ci[H_CAND]]
    a += ci[H_CAND]
    cand_lat = cf[a : a + ci[H_CAND]]
    a += ci[H_CAND]
    prm = cf[a : a + ci[H_PRM]]
    b = N_HEAD + ci[H_FLAGS]
    flg = ci[N_HEAD:b]
    orders = ci[b : b + ci[H_ORDERS] * ci[H_ORDER_LEN]].reshape((ci[H_ORDERS], ci[H_ORDER_LEN]))
    return ref, points, ts, mount, pointing, cand_rate, cand_lat, orders, prm, flg


@njit(cache=True)
def plan_packed(fstate, istate, mode, cf, ci, pose, track_id, n_readings, position, velocity,
                cov, age, extra, ranges, fblock, iblock, out_mode, out_hold):  # fmt: skip
    """One tick of N worlds from the packed state (fstate (N, NF), istate (N, 2) int64, mode
    (N,) int8), the planner's constants ``cf``, ``ci`` (:func:`constant_blocks`) and this
    tick's arrays (as ``plan_batch`` takes them), written into the float block (N, NF), the
    int64 block (N, 2), the mode (N,) int8 and the hold flag (N,) bool of the new state and
    this tick's reference (none of them an input array).
    """
    n = fstate.shape[0]
    ref, points, ts, mount, pointing, cand_rate, cand_lat, orders, prm, flg = _constants(cf, ci)
    outs = _outputs(n)
    _plan_span(
        0, n, fstate[:, PROGRESS].copy(), fstate[:, RATE].copy(), fstate[:, OFFSET].copy(),
        fstate[:, LATERAL].copy(), np.ascontiguousarray(fstate[:, VEL : VEL + 3]), mode,
        istate[:, CHOICE].copy(), istate[:, ORDER].copy(), fstate[:, HELD].copy(), ref, points,
        ts, pose, track_id, n_readings, position, velocity, cov, age, extra, ranges, mount,
        pointing, cand_rate, cand_lat, orders, prm, flg, outs,
    )  # fmt: skip
    out_f, new_mode, out_choice, out_order, out_held, new_hold, out_ref, out_u = outs
    for w in range(n):
        out_mode[w], out_hold[w] = new_mode[w], new_hold[w]
        for j in range(4):
            fblock[w, j] = out_f[w, j]
        fblock[w, HELD] = out_held[w]
        for j in range(9):
            fblock[w, POSE + j] = out_ref[w, j]
        fblock[w, U], fblock[w, U + 1] = out_u[w, 0], out_u[w, 1]
        iblock[w, CHOICE], iblock[w, ORDER] = out_choice[w], out_order[w]
