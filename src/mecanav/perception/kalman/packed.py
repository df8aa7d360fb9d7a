"""The Kalman tracker's packed state: its arrays and its table as views of four blocks.

For batches of fewer than :data:`PACKED_MAX_WORLDS` worlds the compiled tracker keeps its
state in the four flat blocks (float64, int64, bool, int8) of
:mod:`mecanav.perception.kalman.compiled.packed`, which one kernel call per tick reads and
returns anew with the new state's track table in them. A :class:`PackedState` holds the
blocks; it is a :class:`~mecanav.perception.kalman.state.KalmanState` whose array fields
(the filter's, the fits') are made — read-only views of the blocks — only when first read,
and :func:`packed_table` hands out the table as views of the same blocks. The next tick
takes the blocks as they are; a state of any other origin (a fresh one, one rebuilt with
:func:`dataclasses.replace`) is packed from its fields first (:func:`pack`). For a caller
whose input says ``reuse`` the tick writes into two block sets in turn: a packed state's
arrays then hold until the update of its successor writes its successor's successor over them.

This module holds no kernel (it imports no numba): the layout is
:func:`mecanav.perception.kalman.compiled.packed.offsets`'s, repeated here in plain numpy.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from mecanav.perception.kalman.extent import N_SUMS, Extent, Fit
from mecanav.perception.kalman.motion import N_REC, Motion
from mecanav.perception.kalman.state import KalmanState
from mecanav.perception.tracks import Tracks
from mecanav.types import built

PACKED_MAX_WORLDS = 16
"""Batches of fewer worlds than this take the packed tick. At 16 worlds and more the moving
fits' ring buffers are written in place between updates
(:data:`~mecanav.perception.kalman.compiled.rings.RING_MIN_WORLDS`), which the packed tick,
copying the whole block every tick, would undo."""

# The segments of the blocks, as compiled.packed numbers them (a test checks they agree).
(F_TIME, F_X, F_P, F_BIRTH, F_SEEN, F_PATH, F_ORIGIN, F_SUMS, F_TLAST, F_DRIFT, F_CENTRE,
 F_RADIUS, F_RECORDS, F_TREF, F_MCENTRE, F_MVEL, F_MRAD, F_TPOS, F_TVEL, F_TCOV, F_TAGE,
 F_TRAD) = range(22)  # fmt: skip
I_FLAGS, I_TID, I_NREAD, I_NEXT, I_FITID, I_COUNT = range(6)
B_HOLDS, B_FITS, B_MFITS, B_MHOLDS, B_MMOVING = range(5)
D_MDIR, D_TDIR = range(2)
C_CAP, C_PTS, C_NODE_ROWS, C_STARTS, C_OFF = 0, 1, 2, 3, 11
"""Entries of the int64 constant block (:func:`constant_blocks`)."""

_OFFSETS: dict[tuple[int, int, int], np.ndarray] = {}


def offsets(n_worlds: int, capacity: int, points: int) -> np.ndarray:
    """(4, 23) int64 segment starts of the four blocks (the last entry of a row its length)
    for ``n_worlds`` worlds of ``capacity`` slots whose moving fits keep ``points`` echoes
    (made once per shape)."""
    key = (n_worlds, capacity, points)
    out = _OFFSETS.get(key)
    if out is None:
        n, nc = n_worlds, n_worlds * capacity
        sizes = (
            (2, 4 * nc, 16 * nc, nc, nc, 2 * n, 2 * nc, N_SUMS * nc, nc, 2 * nc, 2 * nc, nc,
             points * N_REC * nc, nc, 2 * nc, 2 * nc, nc, 2 * nc, 2 * nc, 16 * nc, nc, nc),
            (2, nc, nc, n, nc, nc),
            (nc, nc, nc, nc, nc),
            (nc, nc),
        )  # fmt: skip
        out = np.zeros((4, 23), dtype=np.int64)
        for b, s in enumerate(sizes):
            out[b, 1 : len(s) + 1] = np.cumsum(s)
            out[b, len(s) + 1 :] = out[b, len(s)]
        out.flags.writeable = False
        _OFFSETS[key] = out
    return out


def constant_blocks(
    shape: tuple[int, int, int], timeout_s: float, radius_m: float, mount_radius_m: float,
    arrays: tuple[np.ndarray, ...],
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The packed tick's (float, int64) constant blocks for states of ``shape``.

    Args:
        shape: (worlds, slots, echoes per moving fit).
        timeout_s, radius_m, mount_radius_m: The track timeout [s], the assumed obstacle
            radius [m], the sensors' mount radius [m].
        arrays: The filter's constants, its locus nodes (rows, m), its sensor frame (5, S),
            the fits' and the moving fits' parameter vectors, the sensors' mount bearings and
            axis headings (S,) [rad].

    Returns:
        The float block: the three numbers, then the arrays flattened one after another; the
        int64 block: slots, echoes, the node table's rows, the float block's eight array
        starts (and its length), then :func:`offsets` (4 x 23).
    """
    parts = [np.array([timeout_s, radius_m, mount_radius_m]), *(a.ravel() for a in arrays)]
    cf = np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)
    head = [shape[1], shape[2], arrays[1].shape[0], *np.cumsum([a.size for a in parts])]
    ci = np.concatenate([np.array(head, dtype=np.int64), offsets(*shape).ravel()])
    return cf, ci


class _Lazy:
    """A state field read from the blocks on first access (then kept in the instance)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return getattr(KalmanState, self.name, None)
        d = obj.__dict__
        packed = d.get("_packed")
        if packed is None:  # built by the dataclass' __init__ (replace): the field is set
            raise AttributeError(self.name)
        d.update(_state_views(packed, d["_shape"]))
        return d[self.name]


class PackedState(KalmanState):
    """A :class:`KalmanState` held as the packed tick's blocks (see the module docstring).

    Its time fields are set; its arrays are views of the blocks, made when first read. Built
    by :meth:`of`; one built by the dataclass' ``__init__`` (as ``dataclasses.replace``
    builds it) is an ordinary state. Pickled (and copied) as a :class:`KalmanState`.
    """

    track_id = _Lazy()
    x = _Lazy()
    P = _Lazy()
    birth_s = _Lazy()
    last_seen_s = _Lazy()
    n_readings = _Lazy()
    next_id = _Lazy()
    path_dir = _Lazy()
    extent = _Lazy()

    @classmethod
    def of(
        cls, blocks: tuple, shape: tuple[int, int, int], t_s: float, t_pred_s: float, owner: Any
    ) -> PackedState:
        """The state of the (read-only) ``blocks`` of ``shape`` (worlds, slots, echoes per
        moving fit), made by the tracker whose kernel data is ``owner``."""
        s = object.__new__(cls)
        s.__dict__.update(
            t_s=t_s, t_pred_s=t_pred_s, compact=None, _packed=blocks, _shape=shape, _owner=owner
        )
        return s

    def __reduce__(self) -> tuple:
        return KalmanState, tuple(getattr(self, f.name) for f in fields(KalmanState))


def blocks_of(state: KalmanState, owner: Any) -> tuple[tuple, tuple[int, int, int]] | None:
    """(blocks, shape) of a packed state made by the tracker of kernel data ``owner``, else
    None."""
    d = state.__dict__
    if d.get("_owner") is not owner or "_packed" not in d:
        return None
    return d["_packed"], d["_shape"]


def packable(state: KalmanState, max_worlds: int) -> bool:
    """Whether a state can be packed: one time for every world, fewer than ``max_worlds``
    worlds, size fits with moving circles."""
    e = state.extent
    return (
        np.ndim(state.t_s) == 0
        and np.ndim(state.t_pred_s) == 0
        and state.track_id.shape[0] < max_worlds
        and e is not None
        and e.motion is not None
    )


def pack(state: KalmanState) -> tuple[tuple, tuple[int, int, int]]:
    """(blocks, shape) of a state's fields (see :func:`packable`); its table segments are
    zeros (the kernel never reads them)."""
    n, cap = state.track_id.shape
    e, m = state.extent, state.extent.motion
    shape = (n, cap, m.records.shape[2])
    o = offsets(*shape)
    tab_f, tab_d = o[0, -1] - o[0, F_TPOS], o[3, -1] - o[3, D_TDIR]

    def cat(parts: list, dtype: type) -> np.ndarray:
        out = np.concatenate([np.asarray(a, dtype=dtype).ravel() for a in parts])
        out.flags.writeable = False
        return out

    f = cat([
        [state.t_s, state.t_pred_s], state.x, state.P, state.birth_s, state.last_seen_s,
        state.path_dir, e.origin_m, e.sums, e.t_last_s, e.drift_m_s, e.fit.centre_m,
        e.fit.radius_m, m.records, m.t_ref_s, m.centre_m, m.velocity_m_s, m.radius_m,
        np.zeros(tab_f),
    ], np.float64)  # fmt: skip
    i = cat([
        [int(e.any_held), 0], state.track_id, state.n_readings, state.next_id, e.track_id,
        m.count,
    ], np.int64)  # fmt: skip
    b = cat([e.fit.holds, e.fit.fits, m.fits, m.holds, m.moving], np.bool_)
    d = cat([m.direction, np.zeros(tab_d)], np.int8)
    return (f, i, b, d), shape


def _views(blocks: tuple, shape: tuple[int, int, int]) -> Any:
    """A function (block, segment, trailing shape) -> the segment's view."""
    o, n, cap = offsets(*shape), shape[0], shape[1]

    def view(b: int, j: int, tail: tuple = ()) -> np.ndarray:
        return blocks[b][o[b, j] : o[b, j + 1]].reshape((n, cap, *tail))

    return view


def _state_views(blocks: tuple, shape: tuple[int, int, int]) -> dict[str, Any]:
    """The array fields of the state of ``blocks`` (read-only views)."""
    v, f, i = _views(blocks, shape), blocks[0], blocks[1]
    o, n = offsets(*shape), shape[0]
    tid = v(1, I_TID)
    extent = Extent(
        tid if i[1] else v(1, I_FITID), v(0, F_ORIGIN, (2,)), v(0, F_SUMS, (N_SUMS,)),
        v(0, F_TLAST), v(0, F_DRIFT, (2,)),
        Fit(v(2, B_HOLDS), v(2, B_FITS), v(0, F_CENTRE, (2,)), v(0, F_RADIUS)),
        Motion(
            v(0, F_RECORDS, (shape[2], N_REC)), v(1, I_COUNT), v(2, B_MFITS), v(2, B_MHOLDS),
            v(2, B_MMOVING), v(0, F_TREF), v(0, F_MCENTRE, (2,)), v(0, F_MVEL, (2,)),
            v(0, F_MRAD), v(3, D_MDIR),
        ),
        bool(i[0]),
    )  # fmt: skip
    return {
        "track_id": tid, "x": v(0, F_X, (4,)), "P": v(0, F_P, (4, 4)),
        "birth_s": v(0, F_BIRTH), "last_seen_s": v(0, F_SEEN), "n_readings": v(1, I_NREAD),
        "next_id": i[o[1, I_NEXT] : o[1, I_NEXT + 1]],
        "path_dir": f[o[0, F_PATH] : o[0, F_PATH + 1]].reshape(n, 2), "extent": extent,
    }  # fmt: skip


_TABLE: dict[tuple[int, int, int], list[tuple[int, int, int, tuple[int, ...]]]] = {}


def _table_spec(shape: tuple[int, int, int]) -> list[tuple[int, int, int, tuple[int, ...]]]:
    """(block, start, end, shape) of the table's nine columns, in the order of
    :class:`~mecanav.perception.tracks.Tracks` (made once per shape)."""
    out = _TABLE.get(shape)
    if out is None:
        o, nc = offsets(*shape), shape[:2]
        cols = ((1, I_TID, ()), (0, F_TPOS, (2,)), (0, F_TVEL, (2,)), (0, F_TCOV, (4, 4)),
                (0, F_TAGE, ()), (1, I_NREAD, ()), (0, F_SEEN, ()), (3, D_TDIR, ()),
                (0, F_TRAD, ()))  # fmt: skip
        out = _TABLE[shape] = [(b, o[b, j], o[b, j + 1], (*nc, *t)) for b, j, t in cols]
    return out


_COLUMNS: dict[int, tuple[tuple, list[np.ndarray]]] = {}
"""The table's column views by (the id of) the blocks they view: (blocks, views), kept for
the few block sets the packed ticks write in turn."""


def packed_table(state: PackedState) -> Tracks:
    """The track table of a packed state (read-only views of its blocks, new objects at
    every call: a view of a block the ticks write again is not the same array later)."""
    d = state.__dict__
    blocks = d["_packed"]
    kept = _COLUMNS.get(id(blocks))
    if kept is None or kept[0] is not blocks:
        if len(_COLUMNS) >= 8:
            _COLUMNS.clear()
        spec = _table_spec(d["_shape"])
        kept = _COLUMNS[id(blocks)] = (
            blocks, [blocks[b][lo:hi].reshape(sh) for b, lo, hi, sh in spec]
        )  # fmt: skip
    c = kept[1]
    return built(
        Tracks, track_id=c[0].view(), position_m=c[1].view(), velocity_m_s=c[2].view(),
        covariance=c[3].view(), age_s=c[4].view(), n_readings=c[5].view(),
        last_seen_s=c[6].view(), direction=c[7].view(), radius_m=c[8].view(),
    )  # fmt: skip
