"""The moving-circle solve of queued slots side by side gives each slot the bits of its own solve.

:func:`~mecanav.perception.kalman.compiled.motion.solve_queued` runs the passes of up to
``QUEUE`` slots at once; every slot's circle and verdict must equal
:func:`~mecanav.perception.kalman.compiled.motion.solve_slot`'s on it alone, bit for bit,
whatever slots share its batch: slots with full, partly empty and empty ring buffers, echoes
inside and outside their cone, records too old to weigh anything, NaN starts and priors.
"""

from __future__ import annotations

import numpy as np

from mecanav.perception.kalman import KalmanOptions
from mecanav.perception.kalman.compiled.motion import (
    QUEUE,
    motion_params,
    motion_scratch,
    queue_scratch,
    queue_slot,
    solve_one,
    solve_queued,
    solve_slot,
)

POINTS, N_REC = 32, 6


def slots(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(records (n, 1, POINTS, N_REC), starts (n, 5), priors (n, 5)) of n random slots, read
    from sensors around the origin: every other one a moving disc's echoes, the others echoes
    anywhere ahead; some records empty, some very old, some buffers wrapped around."""
    rec = np.full((n, 1, POINTS, N_REC), np.nan)
    for i in range(n):
        m = int(rng.integers(0, POINTS + 1))
        t = np.sort(rng.uniform(-1.5, 0.0, m))
        if i % 7 == 3 and m:
            t[0] = -1e4  # a weight exp(-age / memory) of 0 exactly
        sx, sy = rng.uniform(-0.2, 0.2, m), rng.uniform(-0.2, 0.2, m)
        if i % 2:  # echoes of a disc of 0.3 m moving at (0, 0.2) m/s, its centre at (2, 0) at 0
            cx, cy = 2.0 + 0.0 * t, 0.2 * t
            axis = np.arctan2(cy - sy, cx - sx) + rng.uniform(-0.2, 0.2, m)
            r = np.hypot(cx - sx, cy - sy) - 0.3 + rng.normal(0, 0.005, m)
        else:  # echoes anywhere ahead
            axis, r = rng.uniform(-0.6, 0.6, m), rng.uniform(1.2, 2.2, m)
        rec[i, 0, :m, 0] = t
        rec[i, 0, :m, 1], rec[i, 0, :m, 2] = sx, sy
        rec[i, 0, :m, 3], rec[i, 0, :m, 4] = np.cos(axis), np.sin(axis)
        rec[i, 0, :m, 5] = r
        if i % 5 == 1:
            rec[i, 0] = np.roll(rec[i, 0], int(rng.integers(0, POINTS)), axis=0)  # a ring
    start = np.column_stack([
        rng.uniform(1.5, 2.5, n), rng.uniform(-0.5, 0.5, n), rng.normal(0, 0.3, n),
        rng.normal(0, 0.3, n), rng.uniform(0.1, 0.6, n),
    ])  # fmt: skip
    prior = start + rng.normal(0, 0.1, start.shape)
    start[::9, 2:4] = np.nan  # solve_slot starts those at 0
    prior[::11, 4] = np.nan
    return rec, start, prior


def _outputs(n: int) -> tuple[np.ndarray, ...]:
    """The queue's output arrays for n worlds of one slot each (fits, holds, moving, times,
    centres, velocities, radii, directions, standing)."""
    return (
        np.zeros((n, 1), dtype=np.bool_), np.zeros((n, 1), dtype=np.bool_),
        np.zeros((n, 1), dtype=np.bool_), np.zeros((n, 1)), np.zeros((n, 1, 2)),
        np.zeros((n, 1, 2)), np.zeros((n, 1)), np.zeros((n, 1), dtype=np.int8),
        np.ones((n, 1), dtype=np.bool_),
    )  # fmt: skip


def solved_alone(
    rec: np.ndarray, start: np.ndarray, prior: np.ndarray
) -> tuple[object, np.ndarray, np.ndarray, np.ndarray]:
    """(params, scratch, each slot's circle by ``solve_slot`` alone (n, 5), residual scratch)
    of the slots ``rec``, at time 0 along the x axis."""
    p = motion_params(KalmanOptions(), 0.05)
    scratch = motion_scratch(POINTS)
    want, res = np.empty((len(rec), 5)), np.empty(4)
    for i in range(len(rec)):
        solve_slot(rec[i, 0], 0.0, start[i], prior[i], 1.0, 0.0, p, want[i], res, scratch)
    return p, scratch, want, res


def test_queued_slots_get_the_bits_of_their_own_solve() -> None:
    """Batches of QUEUE slots and a last partial one: every slot's (centre, velocity, radius)
    and (fits, holds, moving, direction) equal ``solve_slot``'s, bit for bit."""
    rng = np.random.default_rng(11)
    n = 2 * QUEUE + 13
    rec, start, prior = slots(rng, n)
    p = motion_params(KalmanOptions(), 0.05)
    scratch = motion_scratch(POINTS)
    t_ref, pdx, pdy = 0.0, 1.0, 0.0
    want_par, want_res = np.empty((n, 5)), np.empty((n, 4))
    for i in range(n):
        solve_slot(rec[i, 0], t_ref, start[i], prior[i], pdx, pdy, p, want_par[i], want_res[i],
                   scratch)  # fmt: skip
    out = _outputs(n)
    q, par, res, lanes = (
        queue_scratch(POINTS, N_REC, QUEUE),
        np.empty(5),
        np.empty(4),
        np.empty(QUEUE),
    )
    for i in range(n):
        if queue_slot(q, i, 0, t_ref, start[i], prior[i], pdx, pdy) == QUEUE:
            solve_queued(q, rec, p, scratch, par, res, lanes, out)
    solve_queued(q, rec, p, scratch, par, res, lanes, out)
    fits, holds, moving, tref, centre, vel, radius, direction, stand = out
    got = np.column_stack([centre[:, 0, 0], centre[:, 0, 1], vel[:, 0, 0], vel[:, 0, 1],
                           radius[:, 0]])  # fmt: skip
    assert np.array_equal(got.view(np.uint64), want_par.view(np.uint64))
    assert np.array_equal(fits[:, 0], want_res[:, 0] > 0.0)
    assert np.array_equal(holds[:, 0], want_res[:, 1] > 0.0)
    assert np.array_equal(moving[:, 0], want_res[:, 2] > 0.0)
    assert np.array_equal(direction[:, 0], want_res[:, 3].astype(np.int8))
    assert np.array_equal(stand[:, 0], ~moving[:, 0])  # a moving circle withdraws the hold
    assert (tref == t_ref).all()
    # the scenes exercise both verdicts and both crossing directions
    assert fits.any() and not fits.all() and np.isfinite(want_par).all()
    assert (direction == 1).any() and (direction == -1).any()


def test_a_queue_of_one_lane_solves_each_slot_alone() -> None:
    """``solve_one`` (the queue of a few worlds' spans) gives ``solve_slot``'s bits."""
    rng = np.random.default_rng(3)
    n = 40
    rec, start, prior = slots(rng, n)
    p, scratch, want, _res = solved_alone(rec, start, prior)
    out = _outputs(n)
    q = queue_scratch(POINTS, N_REC, 1)
    for i in range(n):
        assert queue_slot(q, i, 0, 0.0, start[i], prior[i], 1.0, 0.0) == 1
        solve_one(q, rec, p, scratch, np.empty(5), np.empty(4), out)
    got = np.column_stack([out[4][:, 0, 0], out[4][:, 0, 1], out[5][:, 0, 0], out[5][:, 0, 1],
                           out[6][:, 0]])  # fmt: skip
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))


def test_a_slot_solves_the_same_in_any_batch() -> None:
    """One slot queued first, last, or alone in its batch: the same bits."""
    rng = np.random.default_rng(5)
    rec, start, prior = slots(rng, QUEUE)
    p = motion_params(KalmanOptions(), 0.05)
    scratch = motion_scratch(POINTS)
    results = []
    for order in (range(QUEUE), range(QUEUE - 1, -1, -1), [QUEUE // 2]):
        out = (
            np.zeros((QUEUE, 1), dtype=np.bool_), np.zeros((QUEUE, 1), dtype=np.bool_),
            np.zeros((QUEUE, 1), dtype=np.bool_), np.zeros((QUEUE, 1)),
            np.zeros((QUEUE, 1, 2)), np.zeros((QUEUE, 1, 2)), np.zeros((QUEUE, 1)),
            np.zeros((QUEUE, 1), dtype=np.int8), np.ones((QUEUE, 1), dtype=np.bool_),
        )  # fmt: skip
        q = queue_scratch(POINTS, N_REC, QUEUE)
        for i in order:
            queue_slot(q, i, 0, 0.0, start[i], prior[i], 0.0, 1.0)
        solve_queued(q, rec, p, scratch, np.empty(5), np.empty(4), np.empty(QUEUE), out)
        j = QUEUE // 2
        results.append(np.array([out[4][j, 0, 0], out[4][j, 0, 1], out[5][j, 0, 0],
                                 out[5][j, 0, 1], out[6][j, 0]]))  # fmt: skip
    assert all(np.array_equal(r.view(np.uint64), results[0].view(np.uint64)) for r in results)
