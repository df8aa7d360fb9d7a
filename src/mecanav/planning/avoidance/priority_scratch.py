"""The priority planner kernel's arrays: the per-world scratch, the batch's result arrays and
the returned tuple (:func:`mecanav.planning.avoidance.priority_kernels.plan_batch`'s allocations,
kept apart from the per-world functions, which allocate nothing)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _work(n_tracks, n_sensors, n_options, n_samples):
    """Per-world scratch arrays, allocated once per call and reused by every world."""
    n_obj = n_tracks + n_sensors
    return (
        np.zeros((n_obj, 6)),
        np.zeros(n_tracks),
        np.zeros((n_options, 2)),
        np.zeros((n_options, n_obj)),
        np.zeros((n_options, n_obj)),
        np.zeros((n_options, n_samples, 2)),
        np.zeros((n_options, n_samples, 4)),
        np.zeros(n_options),
        np.zeros(n_options - 2, dtype=np.bool_),
        np.zeros(n_options - 2),
        np.zeros(n_obj),
        (np.zeros(n_tracks), np.zeros(n_tracks)),
        np.zeros((4, 5)),
        np.zeros((n_samples, 4)),
        np.zeros(n_options, dtype=np.bool_),
        np.zeros(n_options, dtype=np.bool_),
        np.zeros(n_obj, dtype=np.int64),
    )


@njit(cache=True)
def _outputs(n):
    """The batch's result arrays: floats (N, 4), mode, choice, order, held time, hold flag
    (N,) each, reference (N, 9) and path direction (N, 2)."""
    return (
        np.empty((n, 4)), np.empty(n, dtype=np.int8), np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=np.bool_),
        np.empty((n, 9)), np.empty((n, 2)),
    )  # fmt: skip


@njit(cache=True)
def _results(outs):
    """The returned tuple of :func:`plan_batch` from the result arrays."""
    out_f, out_mode, out_choice, out_order, out_held, out_hold, out_ref, out_u = outs
    floats = (out_f[:, 0].copy(), out_f[:, 1].copy(), out_f[:, 2].copy(), out_f[:, 3].copy())
    pose, vel, acc = out_ref[:, 0:3].copy(), out_ref[:, 3:6].copy(), out_ref[:, 6:9].copy()
    return floats, out_mode, out_choice, out_order, out_held, out_hold, pose, vel, acc, out_u
