"""The Kalman tracker's whole tick in one kernel call, its state packed in four blocks.

:func:`tick` is one update of the tracker ("cone" model, size fits with moving circles) and
the track table of the new state, done by the kernels the tracker calls one after another
otherwise — :func:`~mecanav.perception.kalman.compiled.update.kalman_update` (or, without
readings, the expiry of stale tracks), the fits'
:func:`~mecanav.perception.kalman.compiled.extent.extent_update` where an echo was heard or a
slot changed track, :func:`~mecanav.perception.kalman.compiled.table.directions` or
:func:`~mecanav.perception.kalman.compiled.table.predicted_table` and the fits'
:func:`~mecanav.perception.kalman.compiled.table.merge_table` — on the same values, so that its
numbers are theirs bit for bit.

The state is four flat blocks, one per type (float64, int64, bool, int8): each field is one
contiguous segment of its block, at the offsets
:func:`mecanav.perception.kalman.packed.offsets` gives (the segment numbers below, which that
module repeats), so a field is a C-contiguous view of its block. The kernel reads the previous blocks
(read-only) and writes the new state and its table into four blocks the caller hands it (of the
lengths :func:`mecanav.perception.kalman.packed.offsets` gives, none of them a previous block),
returning nothing but the new prediction time: arrays a kernel returns are each boxed for
Python, at about a microsecond apiece, which one world's tick notices.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mecanav.perception.kalman.compiled.extent import extent_update
from mecanav.perception.kalman.compiled.table import (
    any_stale,
    directions,
    merge_table,
    predicted_table,
)
from mecanav.perception.kalman.compiled.update import kalman_update
from mecanav.perception.kalman.motion import N_REC

FLOAT, INT, BOOL, INT8 = 0, 1, 2, 3
"""The blocks, in the order the kernel takes and returns them."""

# Segments of the float block: the state's time and prediction time, the filter's arrays, the
# path direction, the fits' arrays, the moving fits' arrays, the table's columns.
(F_TIME, F_X, F_P, F_BIRTH, F_SEEN, F_PATH, F_ORIGIN, F_SUMS, F_TLAST, F_DRIFT, F_CENTRE,
 F_RADIUS, F_RECORDS, F_TREF, F_MCENTRE, F_MVEL, F_MRAD, F_TPOS, F_TVEL, F_TCOV, F_TAGE,
 F_TRAD) = range(22)  # fmt: skip
# Segments of the int64 block: flags (the fits hold somewhere; their ids are the filter's),
# the filter's ids, reading counts and next ids, the fits' ids and echo counts.
I_FLAGS, I_TID, I_NREAD, I_NEXT, I_FITID, I_COUNT = range(6)
# Segments of the bool block: the standing fits' holds and fits, the moving fits' fits, holds
# and moving flags.
B_HOLDS, B_FITS, B_MFITS, B_MHOLDS, B_MMOVING = range(5)
# Segments of the int8 block: the moving fits' directions, the table's directions.
D_MDIR, D_TDIR = range(2)
# Entries of the int64 constant block: slots, echoes per moving fit, rows of the node table,
# the starts of the float constant block's arrays (8), the blocks' offsets (4 x 23).
C_CAP, C_PTS, C_NODE_ROWS, C_STARTS, C_OFF = 0, 1, 2, 3, 11


@njit(cache=True)
def _seg(block, off, b, j):
    """Segment j of block b (1-db)."""
    return block[off[b, j] : off[b, j + 1]]


@njit(cache=True)
def _filter(fb0, ib0, off, n, cap, ranges, fired, pose, path, t_s, dt, q, timeout, k, nodes,
            frame):  # fmt: skip
    """The filter's new (track_id, x, P, birth, seen, n_readings, next_id) and whether any
    sensor fired: the update where one did, else the previous arrays with the stale tracks
    emptied (as ``_coast``: id -1, NaN values, 0 readings)."""
    tid0 = _seg(ib0, off, INT, I_TID).reshape((n, cap))
    x0 = _seg(fb0, off, FLOAT, F_X).reshape((n, cap, 4))
    P0 = _seg(fb0, off, FLOAT, F_P).reshape((n, cap, 4, 4))
    birth0 = _seg(fb0, off, FLOAT, F_BIRTH).reshape((n, cap))
    seen0 = _seg(fb0, off, FLOAT, F_SEEN).reshape((n, cap))
    nread0 = _seg(ib0, off, INT, I_NREAD).reshape((n, cap))
    next0 = _seg(ib0, off, INT, I_NEXT)
    if fired.any():
        out = kalman_update(tid0, x0, P0, birth0, seen0, nread0, next0, ranges, fired, pose,
                            path, t_s, dt, q, k, nodes, frame)  # fmt: skip
        return out, True
    tid, x, P = tid0.copy(), x0.copy(), P0.copy()
    birth, seen, nread, next_id = birth0.copy(), seen0.copy(), nread0.copy(), next0.copy()
    if any_stale(tid0, seen0, t_s, timeout):
        for i in range(n):
            for t in range(cap):
                if tid[i, t] >= 0 and t_s - seen[i, t] > timeout:
                    tid[i, t], birth[i, t], seen[i, t], nread[i, t] = -1, np.nan, np.nan, 0
                    x[i, t, :] = np.nan
                    P[i, t, :, :] = np.nan
    return (tid, x, P, birth, seen, nread, next_id), False


@njit(cache=True)
def _fits(fb0, ib0, bb0, db0, fb, ib, bb, db, off, n, cap, pts, tid, x, ranges, fired, pose, path,
          t_s, p, pm, mount, pointing, mount_radius):  # fmt: skip
    """The fits' new arrays written to their segments of fb, ib, bb, db: the previous ones where
    no echo was heard and every slot holds the track it held, else ``extent_update``'s."""
    fid0 = _seg(ib0, off, INT, I_FITID).reshape((n, cap))
    echo, same = False, True
    for i in range(n):
        for s in range(fired.shape[1]):
            if fired[i, s] and ranges[i, s] == ranges[i, s]:
                echo = True
        for t in range(cap):
            if fid0[i, t] != (tid[i, t] if tid[i, t] >= 0 else -1):
                same = False
    if same and not echo:  # the fits as they are
        for j in range(F_ORIGIN, F_MRAD + 1):
            _seg(fb, off, FLOAT, j)[:] = _seg(fb0, off, FLOAT, j)
        for j in (I_FITID, I_COUNT):
            _seg(ib, off, INT, j)[:] = _seg(ib0, off, INT, j)
        bb[:] = bb0
        _seg(db, off, INT8, D_MDIR)[:] = _seg(db0, off, INT8, D_MDIR)
        return ib0[0] != 0
    nc = (n, cap)
    n_sums = (off[FLOAT, F_SUMS + 1] - off[FLOAT, F_SUMS]) // (n * cap)  # (the fits' N_SUMS)
    records0 = _seg(fb0, off, FLOAT, F_RECORDS).reshape((n, cap, pts, N_REC))
    m_in = (
        records0, _seg(ib0, off, INT, I_COUNT).reshape(nc),
        _seg(bb0, off, BOOL, B_MFITS).reshape(nc), _seg(bb0, off, BOOL, B_MHOLDS).reshape(nc),
        _seg(bb0, off, BOOL, B_MMOVING).reshape(nc), _seg(fb0, off, FLOAT, F_TREF).reshape(nc),
        _seg(fb0, off, FLOAT, F_MCENTRE).reshape((n, cap, 2)),
        _seg(fb0, off, FLOAT, F_MVEL).reshape((n, cap, 2)), _seg(fb0, off, FLOAT, F_MRAD).reshape(nc),
        _seg(db0, off, INT8, D_MDIR).reshape(nc),
    )  # fmt: skip
    log = np.zeros((n, fired.shape[1] + cap + 1, 3), dtype=np.int64)
    fits, m_out = extent_update(
        fid0, _seg(fb0, off, FLOAT, F_ORIGIN).reshape((n, cap, 2)),
        _seg(fb0, off, FLOAT, F_SUMS).reshape((n, cap, n_sums)),
        _seg(fb0, off, FLOAT, F_TLAST).reshape(nc), _seg(fb0, off, FLOAT, F_DRIFT).reshape((n, cap, 2)),
        _seg(bb0, off, BOOL, B_HOLDS).reshape(nc), _seg(bb0, off, BOOL, B_FITS).reshape(nc),
        _seg(fb0, off, FLOAT, F_CENTRE).reshape((n, cap, 2)), _seg(fb0, off, FLOAT, F_RADIUS).reshape(nc),
        tid, np.ascontiguousarray(x[:, :, :2]), np.full(n, t_s), pose, mount, pointing,
        mount_radius, ranges, fired, p, m_in, np.ascontiguousarray(x[:, :, 2:]), path, pm, True,
        records0.copy(), log,
    )  # fmt: skip
    new_id, origin, sums, t_last, drift, holds, fits_ok, centre, radius = fits
    for j, a in ((F_ORIGIN, origin.ravel()), (F_SUMS, sums.ravel()), (F_TLAST, t_last.ravel()),
                 (F_DRIFT, drift.ravel()), (F_CENTRE, centre.ravel()), (F_RADIUS, radius.ravel()),
                 (F_RECORDS, m_out[0].ravel()), (F_TREF, m_out[5].ravel()),
                 (F_MCENTRE, m_out[6].ravel()), (F_MVEL, m_out[7].ravel()),
                 (F_MRAD, m_out[8].ravel())):  # fmt: skip
        _seg(fb, off, FLOAT, j)[:] = a
    _seg(ib, off, INT, I_FITID)[:] = new_id.ravel()
    _seg(ib, off, INT, I_COUNT)[:] = m_out[1].ravel()
    for j, a in ((B_HOLDS, holds), (B_FITS, fits_ok), (B_MFITS, m_out[2]), (B_MHOLDS, m_out[3]),
                 (B_MMOVING, m_out[4])):  # fmt: skip
        _seg(bb, off, BOOL, j)[:] = a.ravel()
    _seg(db, off, INT8, D_MDIR)[:] = m_out[9].ravel()
    return holds.any() or m_out[3].any()


@njit(cache=True)
def _table(fb, ib, bb, db, off, n, cap, tid, x, P, birth, path, t_s, dt, q, predicted, held, r0, k,
           p):  # fmt: skip
    """The new state's track table written to its segments of fb and db: the lazy prediction
    over ``dt`` where ``predicted`` (no sensor fired and dt > 0), the directions, the age, the assumed
    radius, and where a fit holds (``held``) the fitted circles merged in."""
    if predicted:
        pos, cov, dirn = predicted_table(tid, x, P, path, dt, q, k)
    else:
        pos, cov = np.ascontiguousarray(x[:, :, :2]), P
        dirn = directions(tid, x, P, path, k)
    vel = np.ascontiguousarray(x[:, :, 2:])
    rad = np.where(tid >= 0, r0, np.nan)
    if held:
        nc = (n, cap)
        m_in = (
            _seg(bb, off, BOOL, B_MHOLDS).reshape(nc), _seg(fb, off, FLOAT, F_TREF).reshape(nc),
            _seg(fb, off, FLOAT, F_MCENTRE).reshape((n, cap, 2)),
            _seg(fb, off, FLOAT, F_MVEL).reshape((n, cap, 2)),
            _seg(fb, off, FLOAT, F_MRAD).reshape(nc), _seg(db, off, INT8, D_MDIR).reshape(nc),
        )  # fmt: skip
        pos, vel, dirn, rad = merge_table(
            tid, pos, vel, dirn, _seg(ib, off, INT, I_FITID).reshape(nc),
            _seg(bb, off, BOOL, B_HOLDS).reshape(nc),
            _seg(fb, off, FLOAT, F_CENTRE).reshape((n, cap, 2)),
            _seg(fb, off, FLOAT, F_RADIUS).reshape(nc), r0, m_in, np.full(n, t_s), p,
        )  # fmt: skip
    _seg(fb, off, FLOAT, F_TPOS)[:] = pos.ravel()
    _seg(fb, off, FLOAT, F_TVEL)[:] = vel.ravel()
    _seg(fb, off, FLOAT, F_TCOV)[:] = cov.ravel()
    _seg(fb, off, FLOAT, F_TAGE)[:] = (t_s - birth).ravel()
    _seg(fb, off, FLOAT, F_TRAD)[:] = rad.ravel()
    _seg(db, off, INT8, D_TDIR)[:] = dirn.ravel()


@njit(cache=True)
def _constants(cf, ci):
    """The tick's constants unpacked from its float and int64 constant blocks (``cf``,
    ``ci``, laid out as :func:`mecanav.perception.kalman.packed.constant_blocks` writes them):
    (offsets, slots, echoes per moving fit, timeout, assumed radius, mount radius, k, nodes,
    frame, p, pm, mount, pointing)."""
    c = ci[C_STARTS : C_STARTS + 8]
    off = ci[C_OFF : C_OFF + 92].reshape((4, 23))
    nodes = cf[c[1] : c[2]].reshape((ci[C_NODE_ROWS], (c[2] - c[1]) // ci[C_NODE_ROWS]))
    frame = cf[c[2] : c[3]].reshape((5, (c[3] - c[2]) // 5))
    return (off, ci[C_CAP], ci[C_PTS], cf[0], cf[1], cf[2], cf[c[0] : c[1]], nodes, frame,
            cf[c[3] : c[4]], cf[c[4] : c[5]], cf[c[5] : c[6]], cf[c[6] : c[7]])  # fmt: skip


@njit(cache=True)
def tick(fb0, ib0, bb0, db0, fb, ib, bb, db, cf, ci, ranges, fired, pose, path, t_s, dt, q):
    """One tick of N worlds from the packed state (fb0, ib0, bb0, db0, read only), written
    into fb, ib, bb, db (whatever they held before is overwritten).

    Args:
        fb0, ib0, bb0, db0: The state's blocks.
        fb, ib, bb, db: The new state's blocks (float64, int64, bool, int8), as long as the
            state's and none of them one of its blocks.
        cf, ci: The tracker's constants for this layout and shape (:func:`_constants`): the
            blocks' offsets, the track timeout [s], the assumed obstacle radius [m], the
            filter's constants, locus nodes and sensor frame, the fits' and the moving fits'
            parameter vectors, the sensors' mount bearings and axis headings [rad] and their
            mount radius [m].
        ranges, fired, pose, path: The tick's (N, S) ranges [m] and fired sensors, (N, 3)
            poses the readings are placed with, (N, 2) path directions.
        t_s: The tick's time [s]; dt: the time since the state's prediction [s] (0 for none)
            and q its process noise terms (``_q``).

    Returns:
        The new state's prediction time [s] (its time, or the previous prediction's where no
        sensor fired); the new state and its table are in fb, ib, bb, db.
    """
    off, cap, pts, timeout, r0, mount_radius, k, nodes, frame, p, pm, mount, pointing = _constants(
        cf, ci
    )
    n = ranges.shape[0]
    ib[:], bb[:], db[:] = 0, False, 0  # (as the fresh blocks of zeros they once were)
    arrays, fired_any = _filter(fb0, ib0, off, n, cap, ranges, fired, pose, path, t_s, dt, q,
                                timeout, k, nodes, frame)  # fmt: skip
    tid, x, P, birth, seen, nread, next_id = arrays
    fb[0], fb[1] = t_s, t_s if fired_any else fb0[1]
    for j, a in ((F_X, x.ravel()), (F_P, P.ravel()), (F_BIRTH, birth.ravel()),
                 (F_SEEN, seen.ravel()), (F_PATH, path.ravel())):  # fmt: skip
        _seg(fb, off, FLOAT, j)[:] = a
    _seg(ib, off, INT, I_TID)[:] = tid.ravel()
    _seg(ib, off, INT, I_NREAD)[:] = nread.ravel()
    _seg(ib, off, INT, I_NEXT)[:] = next_id
    held = _fits(fb0, ib0, bb0, db0, fb, ib, bb, db, off, n, cap, pts, tid, x, ranges, fired, pose, path,
                 t_s, p, pm, mount, pointing, mount_radius)  # fmt: skip
    ib[0] = 1 if held else 0
    ib[1] = 1 if (_seg(ib, off, INT, I_FITID) == _seg(ib, off, INT, I_TID)).all() else 0
    predicted = not fired_any and dt > 0.0  # (after an update the prediction is current)
    _table(fb, ib, bb, db, off, n, cap, tid, x, P, birth, path, t_s, dt, q, predicted, held, r0, k,
           p)  # fmt: skip
    return fb[1]
