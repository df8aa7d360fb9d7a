"""A recorded batch run: every control tick of every world, as arrays with a time axis first."""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mecanav.sim.pages import PagesAhead
from mecanav.threads import kernel_threads


@dataclass
class Recording:
    """Channels of shape (T, N, ...) sampled at every control tick, plus per-world facts.

    Standard channels: ``state`` (T, N, 6) x, y, theta, xdot, ydot, thetadot (world frame);
    ``ref`` (T, N, 3) desired pose; ``wheel_speed`` (T, N, 4) [rad/s]; ``torque`` (T, N, 4)
    [N m], the torque applied from that tick on; ``obstacles`` (T, N, K, 2) centres [m].
    """

    t: np.ndarray
    """Tick times (T,) [s]."""
    channels: dict[str, np.ndarray]
    reached_goal: np.ndarray
    """(N,) bool: the world came within the goal tolerance."""
    arrival_index: np.ndarray
    """(N,) index of the tick of arrival (T - 1 when the goal was not reached)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Run facts: reference path, radii, dt, steps, wall time, ..."""

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.reached_goal.shape[0])

    def world(self, i: int) -> Recording:
        """World i alone, as a recording with N = 1, cut at its arrival."""
        end = int(self.arrival_index[i]) + 1
        chans = {k: v[:end, i : i + 1] for k, v in self.channels.items()}
        meta = {
            k: (v[i : i + 1] if _per_world(v, self.n_worlds) else v) for k, v in self.meta.items()
        }
        return Recording(
            t=self.t[:end],
            channels=chans,
            reached_goal=self.reached_goal[i : i + 1],
            arrival_index=np.array([end - 1]),
            meta=meta,
        )


def _per_world(value: Any, n: int) -> bool:
    """Whether a meta value holds one entry per world (an array or list of length N)."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1 and value.shape[0] == n and n > 1
    return isinstance(value, list) and len(value) == n and n > 1


BUFFER_MIN_WORLDS = 64
"""A channel of at least this many worlds is written into one preallocated (ticks, N, ...)
array as it is recorded (when the recorder knows its number of ticks); smaller ones are kept
as lists of ticks and stacked at the end, which costs less for small arrays."""


class Recorder:
    """Collects per-tick arrays; ``finish`` stacks them into a :class:`Recording`.

    With ``capacity`` (the most ticks a run records), a channel of at least
    :data:`BUFFER_MIN_WORLDS` worlds, and a channel named in ``slots`` at any size, is copied
    at each tick into a preallocated array of ``capacity`` ticks (the tick's arrays are then
    still in the cache, and the end has no stacking to do); a tick whose shape or dtype
    differs from the first tick's turns the channel back into a list. The other channels are
    kept as they are handed over, in lists of ticks. Either way ``finish`` gives what
    ``np.stack`` of the ticks gives.
    """

    def __init__(self, capacity: int | None = None, slots: Collection[str] = ()) -> None:
        """Start empty; ``capacity``: the most ticks that will be added (None: unknown);
        ``slots``: the channels copied into their preallocated arrays whatever their size
        (with a capacity), as a channel whose arrays the caller writes again later must be."""
        self._t: list[float] = []
        self._rows: dict[str, list[np.ndarray]] = {}
        self._buffers: dict[str, list] = {}
        """Preallocated channels: name -> [array (capacity, N, ...), ticks written, a tick's
        shape, dtype, whether it has at least :data:`BUFFER_MIN_WORLDS` worlds]."""
        self._capacity = capacity
        self._slots = frozenset(slots)
        self._copies: set[str] = set()
        """The channels of ``slots`` kept in lists (no capacity, or a tick that did not fit
        the preallocated array): each tick is copied into its list."""
        self._pages = PagesAhead(background=kernel_threads() == 1)
        """The preallocated arrays' memory pages, made ahead of the ticks written: on a
        thread of their own while the kernels run on one thread (the second core is then
        free), else in this thread (:mod:`mecanav.sim.pages`)."""

    @property
    def n_ticks(self) -> int:
        """Ticks recorded so far."""
        return len(self._t)

    def add(self, t: float, world_rows: np.ndarray | None = None, **arrays: np.ndarray) -> None:
        """Append one tick of every channel (arrays with a leading world axis).

        ``world_rows``: the worlds (indices into the first tick's rows) the arrays hold, the
        other worlds keeping their previous tick's values (None: every world).
        """
        self.add_all(t, world_rows, arrays)

    def add_all(
        self, t: float, world_rows: np.ndarray | None, arrays: dict[str, np.ndarray]
    ) -> None:
        """:meth:`add` of the channels of the dictionary ``arrays`` (not kept: it may be the
        caller's), without the cost of keyword arguments."""
        if world_rows is not None:
            arrays = self._held(arrays, world_rows)
        self._t.append(t)
        if len(self._t) == 1:
            self._add_each(arrays)
            self._pages.reached(1)
            return
        self._pages.reached(len(self._t))
        rows, buffers, capacity = self._rows, self._buffers, self._capacity
        for key, value in arrays.items():
            kept = buffers.get(key) if buffers else None
            if kept is not None:
                buf, k, shape, dtype, wide = kept
                d = value.dtype
                if value.shape == shape and (d is dtype or d == dtype) and k < capacity:
                    if wide and not value.flags.c_contiguous:
                        copy_rows(buf[k], value)
                    else:
                        buf[k] = value
                    kept[1] = k + 1
                    continue
                del buffers[key]  # back to a list of ticks: those written, then this one
                rows[key].extend(buf[:k])
                if key in self._slots:
                    self._copies.add(key)
            if key in self._copies:
                value = np.array(value)
            listed = rows.get(key)
            if listed is None:
                rows[key] = [value]
            else:
                listed.append(value)

    def _add_each(self, arrays: dict[str, np.ndarray]) -> None:
        """The first tick of every channel: into a preallocated array for the channels of at
        least :data:`BUFFER_MIN_WORLDS` worlds or named in ``slots``, else into a list."""
        for key, value in arrays.items():
            rows = self._rows.setdefault(key, [])
            if (
                self._capacity
                and isinstance(value, np.ndarray)
                and value.ndim
                and (len(value) >= BUFFER_MIN_WORLDS or key in self._slots)
            ):
                buf = self._pages.empty((self._capacity, *value.shape), value.dtype)
                buf[0] = value
                wide = len(value) >= BUFFER_MIN_WORLDS
                self._buffers[key] = [buf, 1, value.shape, value.dtype, wide]
            elif key in self._slots:
                self._copies.add(key)
                rows.append(np.array(value))
            else:
                rows.append(value)

    def _held(self, arrays: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, np.ndarray]:
        """Whole ticks of every channel: the previous tick's, with ``rows`` replaced by
        ``arrays`` (written straight into a preallocated channel's next tick)."""
        whole = {}
        for key, value in arrays.items():
            kept = self._buffers.get(key)
            if kept is not None and kept[1] < len(kept[0]):
                buf, k = kept[0], kept[1]
                if value.shape[1:] == buf.shape[2:] and value.dtype == buf.dtype:
                    buf[k] = buf[k - 1]
                    buf[k, rows] = value
                    whole[key] = buf[k]
                    continue
                prev = buf[k - 1]
            else:
                prev = self._rows[key][-1]
            out = np.array(prev, dtype=np.result_type(prev, value))
            out[rows] = value
            whole[key] = out
        return whole

    def finish(self, reached: np.ndarray, arrival: np.ndarray, meta: dict[str, Any]) -> Recording:
        """Stack the collected ticks (``np.array`` of the list: what ``np.stack`` gives, at a
        third of its time for hundreds of small arrays; arrays of unequal shapes raise)."""
        self._pages.close()
        chans = {}
        for k, v in self._rows.items():
            kept = self._buffers.get(k)
            chans[k] = kept[0][: kept[1]] if kept is not None else _stack(v)
        return Recording(np.asarray(self._t), chans, reached, arrival, meta)


_ROW_BYTES = (2, 4, 8, 16)
"""Widths of a last-axis row [bytes] that :func:`copy_rows` copies as one item: those numpy
has a copy loop of its own for (a row of another width, 32 bytes say, is copied item by item
with a call of ``memcpy`` each, slower than numpy's copy of the floats)."""


def copy_rows(dst: np.ndarray, src: np.ndarray) -> None:
    """``dst[...] = src`` (the same bytes) for a C-contiguous ``dst`` and a strided ``src``
    of its shape and dtype, at memory speed where the last axis of ``src`` is contiguous.

    numpy copies a strided array one run of its innermost axis at a time: for the track
    table's (N, M, 2) velocities, a slice of (N, M, 4) rows, that is N M runs of two floats,
    and for the (N, M, 2, 2) covariance blocks of (N, M, 4, 4) matrices 2 N M. Here each
    last-axis row is one item of a raw byte type as wide as the row (``V16`` for two
    float64), so the copy moves N M items in one run; the axis before it is taken one index
    at a time when its stride keeps it from running on with the axes before it (the
    covariance blocks: two copies of N M items). Bytes are copied as they are (NaN payloads
    and the sign of zero too). Rows of other widths (:data:`_ROW_BYTES`) and other layouts
    are copied by numpy as they are.
    """
    width = src.shape[-1] * src.itemsize if src.ndim else 0
    if (
        src.ndim < 2 or src.strides[-1] != src.itemsize or width not in _ROW_BYTES
        or width == src.itemsize or src.dtype.hasobject
    ):  # fmt: skip
        dst[...] = src
        return
    row = np.dtype(f"V{width}")
    s, d = src.view(row)[..., 0], dst.view(row)[..., 0]
    if s.ndim >= 2 and s.shape[-1] <= 4 and s.strides[-2] != s.shape[-1] * s.strides[-1]:
        for j in range(s.shape[-1]):
            d[..., j] = s[..., j]
    else:
        d[...] = s


def _stack(rows: list[np.ndarray]) -> np.ndarray:
    """``np.stack(rows)`` for arrays of one shape and dtype, by ``np.array``."""
    out = np.array(rows)
    if out.dtype == object or out.shape[1:] != np.shape(rows[0]):
        return np.stack(rows)  # (the error, or whatever np.stack makes of such rows)
    return out
