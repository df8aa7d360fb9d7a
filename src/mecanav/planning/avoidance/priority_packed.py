"""The priority planner's kernel with its state packed: two blocks in, four arrays written.

:func:`plan_packed` is :func:`mecanav.planning.avoidance.priority_kernels.plan_batch` with the
planner state's float fields in one (N, NF) block and its choice and order in one (N, 2) int64
block, read and returned so: the worlds go through the same ``_plan_span`` on the same array
types (the state's columns are copied into contiguous arrays first), so the numbers are
``plan_batch``'s bit for bit. The new state and the tick's outputs are written into four
arrays the caller hands over (so that no array is boxed for Python on return, about a
microsecond apiece); the new state's fields are then views of those blocks (columns below),
which the next tick hands back as they are.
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


@njit(cache=True)
def plan_packed(fstate, istate, mode, ref, points, ts, pose, track_id, n_readings, position,
                velocity, cov, age, extra, ranges, mount, pointing, cand_rate, cand_lat, orders,
                prm, flg, fblock, iblock, out_mode, out_hold):  # fmt: skip
    """One tick of N worlds from the packed state (fstate (N, NF), istate (N, 2) int64, mode
    (N,) int8; the arguments up to ``flg`` as ``plan_batch`` takes them), written into the
    float block (N, NF), the int64 block (N, 2), the mode (N,) int8 and the hold flag (N,)
    bool of the new state and this tick's reference (none of them an input array).
    """
    n = fstate.shape[0]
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
