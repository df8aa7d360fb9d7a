"""The compiled Kalman update: every world in turn, each as the numpy reference does it.

:func:`kalman_update` is :func:`mecanav.perception.kalman.tracker.update_state` ("cone" model)
for N worlds with readings: the prediction of the valid tracks, the reading rows, the echoes
taken in rounds (association, update or birth, lowest sensor first), the silences, merging
and expiry. The rounds follow those of ``_assimilate`` for each world on its own, which is
what the vectorized rounds do for all worlds together, so world i's state never depends on N.
The scratch arrays are allocated once per call and reused by every world;
:func:`kalman_update_threads` spreads the worlds over threads' spans, each with its own.

Numba's disk cache checks only the file that defines a kernel; a change to a kernel this one
calls (in :mod:`~mecanav.perception.kalman.compiled.lifecycle`, say) is caught by
:mod:`mecanav.kernel_cache`, which deletes the cached kernels when any kernel source changes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mecanav.perception.kalman.compiled.constants import LOCUS_R, QV, RFRAC, RMAX, RSTD, R
from mecanav.perception.kalman.compiled.echoes import (
    AGAIN,
    BORN,
    associate,
    birth_slot,
    gate_check,
    reacquire,
)
from mecanav.perception.kalman.compiled.lifecycle import (
    clear_cones,
    merge_and_expire,
    predict_world,
)
from mecanav.perception.kalman.compiled.steps import birth_moments, start_track, update_track


@numba.njit(cache=True, _nrt=False)
def reading_rows(
    r: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    frame: np.ndarray,
    k: np.ndarray,
    G: np.ndarray,
    echo: np.ndarray,
) -> int:
    """One world's reading rows ``G`` (S, 9) and its echoes' sensors ``echo``; returns E.

    ``frame`` (5, S) holds the body-frame mount offsets (mx, my) and pointing directions
    (px, py) and angles of the sensors, as ``sensor_frame_components`` forms them.
    """
    c, s = np.cos(pose[2]), np.sin(pose[2])
    n_echo = 0
    for j in range(fired.shape[0]):
        if not fired[j]:
            continue
        mx, my, px, py = frame[0, j], frame[1, j], frame[2, j], frame[3, j]
        G[j, 0] = pose[0] + c * mx - s * my
        G[j, 1] = pose[1] + s * mx + c * my
        G[j, 2] = pose[2] + frame[4, j]
        G[j, 3] = c * px - s * py
        G[j, 4] = s * px + c * py
        has = math.isfinite(r[j])
        r0 = r[j] if has else 0.0
        sigma = k[RSTD] + k[RFRAC] * r0
        std = math.sqrt(sigma * sigma + k[QV])
        G[j, 5], G[j, 6] = r0, std
        G[j, 7] = r0 - max(5.0 * std, k[R]) if has else k[RMAX]
        G[j, 8] = 0.0
        if has:
            echo[n_echo] = j
            n_echo += 1
    return n_echo


@numba.njit(cache=True, _nrt=False)
def _round(
    n_echo: int,
    echo: np.ndarray,
    status: np.ndarray,
    slot: np.ndarray,
    G: np.ndarray,
    fired: np.ndarray,
    t_s: float,
    path: np.ndarray,
    arrays: tuple,
    touched: np.ndarray,
    k: np.ndarray,
    nodes: np.ndarray,
    scratch: tuple,
) -> None:
    """One round of ``_assimilate`` for one world.

    ``status`` (E,) is 1 for a fresh echo, 2 for one kept on the track ``slot`` it lost to a
    lower sensor, 0 for one done with; both are updated for the next round.
    """
    tid, x, P, birth, seen, nread, next_id, cleared = arrays
    d2, wk, sil, on, won, assoc, winner, it = scratch
    for e in range(n_echo):  # kept echoes on their track as it now stands, else anew
        if status[e] == 2 and not gate_check(G[echo[e]], slot[e], tid, x, P, k, nodes):
            status[e] = 1
    for e in range(n_echo):
        assoc[e] = winner[e] = False
        if status[e] == 1:
            slot[e], assoc[e] = associate(G[echo[e]], tid, x, P, k, nodes, d2)
        elif status[e] == 2:
            assoc[e] = True
    won[:] = False
    tries = -1
    for e in range(n_echo):
        if status[e] == 0:
            continue
        if assoc[e]:
            if not won[slot[e]]:
                won[slot[e]] = winner[e] = True
        elif tries < 0:
            tries = e
    kind, b_slot = 0, 0
    if tries >= 0:
        kind, b_slot = birth_slot(G[echo[tries]], t_s, tid, x, seen, k)
        if kind == AGAIN and not won[b_slot]:
            reacquire(G[echo[tries]], P[b_slot], k)
    for e in range(n_echo):
        if winner[e] or (e == tries and kind == AGAIN and not won[b_slot]):
            t = slot[e] if winner[e] else b_slot
            update_track(echo[e], G, fired, x, P, cleared, t, k, nodes, wk, sil, on, it)
    for e in range(n_echo):
        if winner[e] or (e == tries and kind == AGAIN and not won[b_slot]):
            t = slot[e] if winner[e] else b_slot
            seen[t] = t_s
            nread[t] += 1
            touched[echo[e], t] = True
    if kind == BORN:
        moments = birth_moments(echo[tries], G, fired, k, nodes, wk, sil, on)
        if G[echo[tries], 5] < k[LOCUS_R]:  # near births clear their slot
            cleared[b_slot] = True
        start_track(b_slot, moments, t_s, path, tid, x, P, birth, seen, nread, next_id, k)
        touched[echo[tries], b_slot] = True
    for e in range(n_echo):  # losers wait on their track; unassociated echoes try again
        if status[e] == 0:
            continue
        if assoc[e]:
            status[e] = 0 if winner[e] else 2
        elif e == tries:
            status[e] = 1 if (kind == AGAIN and won[b_slot]) else 0
        else:
            status[e] = 1


@numba.njit(cache=True)
def kalman_update(
    tid0: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    birth0: np.ndarray,
    seen0: np.ndarray,
    nread0: np.ndarray,
    next0: np.ndarray,
    ranges: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    path: np.ndarray,
    t_s: float,
    dt_pred: float,
    q: np.ndarray,
    k: np.ndarray,
    nodes: np.ndarray,
    frame: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The new state arrays (track_id, x, P, birth_s, last_seen_s, n_readings, next_id).

    Args:
        tid0, x0, P0, birth0, seen0, nread0, next0: The previous state's arrays (not
            modified): (N, T), (N, T, 4), (N, T, 4, 4), (N, T) twice, (N, T), (N,).
        ranges: (N, S) ranges [m], NaN for no echo.
        fired: (N, S) bool, the sensors that fired.
        pose: (N, 3) poses the readings are placed with.
        path: (N, 2) unit path directions (the newborns' velocity prior).
        t_s: Time of the readings [s].
        dt_pred: Time since the state's prediction [s] (the valid tracks are predicted if > 0).
        q: (q dt³/3, q dt²/2, q dt) of that prediction, then the same for the coasting
            tracks' noise (``coast_noise_factor`` q).
        k: Constants of :func:`mecanav.perception.kalman.compiled.constants.kalman_constants`.
        nodes: The locus nodes (:func:`mecanav.perception.kalman.compiled.constants.node_table`).
        frame: (5, S) body-frame sensor geometry (see :func:`reading_rows`).
    """
    tid, x, P = tid0.copy(), x0.copy(), P0.copy()
    birth, seen, nread, next_id = birth0.copy(), seen0.copy(), nread0.copy(), next0.copy()
    state = (tid, x, P, birth, seen, nread, next_id)
    _update_span(0, tid.shape[0], state, ranges, fired, pose, path, t_s, dt_pred, q, k, nodes,
                 frame)  # fmt: skip
    return tid, x, P, birth, seen, nread, next_id


@numba.njit(cache=True, parallel=True)
def kalman_update_threads(tid0, x0, P0, birth0, seen0, nread0, next0, ranges, fired, pose, path,
                          t_s, dt_pred, q, k, nodes, frame, n_spans):  # fmt: skip
    """:func:`kalman_update` with the worlds cut into n_spans contiguous spans run on numba's
    threads, each span with its own scratch: every world runs the same code on the same
    inputs and writes only its own rows, so the results are the serial ones bit for bit."""
    tid, x, P = tid0.copy(), x0.copy(), P0.copy()
    birth, seen, nread, next_id = birth0.copy(), seen0.copy(), nread0.copy(), next0.copy()
    state = (tid, x, P, birth, seen, nread, next_id)
    n = tid.shape[0]
    for b in numba.prange(n_spans):
        _update_span(b * n // n_spans, (b + 1) * n // n_spans, state, ranges, fired, pose, path,
                     t_s, dt_pred, q, k, nodes, frame)  # fmt: skip
    return tid, x, P, birth, seen, nread, next_id


@numba.njit(cache=True)
def _update_span(lo, hi, state, ranges, fired, pose, path, t_s, dt_pred, q, k, nodes, frame):
    """Worlds lo..hi-1 of :func:`kalman_update` updated in place in the state's copies, with a
    scratch of their own (allocated once and reused by each of these worlds)."""
    tid = state[0]
    cap, n_s = tid.shape[1], fired.shape[1]
    G = np.zeros((n_s, 9))
    echo = np.zeros(n_s, dtype=np.int64)
    status = np.zeros(n_s, dtype=np.int64)
    slot = np.zeros(n_s, dtype=np.int64)
    touched = np.zeros((n_s, cap), dtype=np.bool_)
    touched_any = np.zeros(cap, dtype=np.bool_)
    cleared = np.zeros(cap, dtype=np.bool_)
    drop = np.zeros(cap, dtype=np.bool_)
    meas = np.zeros((n_s, 4))
    scratch = (
        np.zeros(cap),
        np.zeros((8, nodes.shape[1])),
        np.zeros((5, n_s)),
        np.zeros(n_s, dtype=np.bool_),
        np.zeros(cap, dtype=np.bool_),
        np.zeros(n_s, dtype=np.bool_),
        np.zeros(n_s, dtype=np.bool_),
        np.zeros((6, 4)),
    )
    rows = (G, echo, status, slot, touched, touched_any, cleared, drop, meas)
    for i in range(lo, hi):
        _update_world(i, state, ranges, fired, pose, path, t_s, dt_pred, q, k, nodes, frame, rows,
                      scratch)  # fmt: skip


@numba.njit(cache=True, _nrt=False)
def _update_world(i, state, ranges, fired, pose, path, t_s, dt_pred, q, k, nodes, frame, rows,
                  scratch):  # fmt: skip
    """World i of :func:`kalman_update` updated in place in the state's copies (``rows`` and
    ``scratch`` the span's scratch arrays; compiled without reference counting: it allocates
    nothing)."""
    tid, x, P, birth, seen, nread, next_id = state
    G, echo, status, slot, touched, touched_any, cleared, drop, meas = rows
    cap = tid.shape[1]
    predict_world(tid[i], x[i], P[i], dt_pred, q, seen[i], t_s, k)
    n_echo = reading_rows(ranges[i], fired[i], pose[i], frame, k, G, echo)
    touched[:, :] = False
    cleared[:] = False
    arrays = (tid[i], x[i], P[i], birth[i], seen[i], nread[i], next_id[i : i + 1], cleared)
    status[:n_echo] = 1
    while _pending(status, n_echo):
        _round(n_echo, echo, status, slot, G, fired[i], t_s, path[i], arrays, touched, k,
               nodes, scratch)  # fmt: skip
    clear_cones(G, fired[i], touched, cleared, tid[i], x[i], P[i], k, meas)
    for t in range(cap):
        touched_any[t] = False
        for e in range(touched.shape[0]):
            if touched[e, t]:
                touched_any[t] = True
                break
    merge_and_expire(touched_any, t_s, tid[i], x[i], P[i], birth[i], seen[i], nread[i], k,
                     drop)  # fmt: skip


@numba.njit(cache=True, _nrt=False)
def _pending(status: np.ndarray, n_echo: int) -> bool:
    """Whether any of the first n_echo echoes is not done with (status not 0)."""
    for e in range(n_echo):  # noqa: SIM110 (a loop numba compiles without a generator)
        if status[e] != 0:
            return True
    return False
