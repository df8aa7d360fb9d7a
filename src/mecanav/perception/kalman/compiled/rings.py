"""The moving fits' echo ring buffers of the compiled tracker, kept between updates.

Every update of the moving-circle fit returns the ring buffers (N, T, K, N_REC) of all track
slots, of which it changes only a few slots: those given an echo and those whose track ended.
Copying the whole buffer into a fresh array at every update (12.6 MB at N = 1024) cost more than
the rest of the update's bookkeeping, so :class:`RingStore` keeps two buffers and writes the
new state into the one the previous-but-one state used, once nothing else can see it:

* a buffer is reused only when no array but the store's own refers to it (the state of two
  updates ago, and every view of its records, is gone); else a fresh buffer is taken;
* it then holds the state the update starts from after copying only the entries the last
  update changed (the kernel logs each echo it writes and each slot it empties), when the
  update starts from the newest state and the buffer holds that state's parent; else (an
  update from an older state, a state from elsewhere, another shape) the whole buffer is
  copied, as before.

So a state's records never change once it is returned (the tracker's updates stay pure), and
the records are the same numbers as a copy would give. Small batches (fewer than
:data:`RING_MIN_WORLDS` worlds) copy as before: the bookkeeping costs more than their copy.
The store is not meant for two threads updating one tracker at once.
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit

RING_MIN_WORLDS = 16
"""Batches of at least this many worlds write their ring buffers in place (:class:`RingStore`)."""


@njit(cache=True)
def copy_logged(src, dst, log):
    """The entries of ``src`` (N, T, K, N_REC) the log names (see
    :func:`~mecanav.perception.kalman.compiled.extent.extent_update`) copied to ``dst``."""
    for w in range(log.shape[0]):
        for i in range(log[w, -1, 0]):
            t, k = log[w, i, 1], log[w, i, 2]
            lo, hi = (0, src.shape[2]) if k < 0 else (k, k + 1)
            for r in range(lo, hi):
                for j in range(src.shape[3]):
                    dst[w, t, r, j] = src[w, t, r, j]


def log_array(n_worlds: int, n_sensors: int, capacity: int) -> np.ndarray:
    """A log of an update's changed ring-buffer entries, by world: at most one per echo and
    one per slot, and the world's count in its last row."""
    return np.zeros((n_worlds, n_sensors + capacity + 1, 3), dtype=np.int64)


def _free(bufs: list[np.ndarray | None], j: int) -> bool:
    """Whether nothing but the list ``bufs`` refers to its buffer j (no state's records, no
    view of them: a view of a view refers to the buffer itself)."""
    return sys.getrefcount(bufs[j]) <= 2  # the list's entry and the call's argument


class RingStore:
    """Two ring buffers written in place by turns (see the module docstring)."""

    def __init__(self) -> None:
        """No buffers yet."""
        self._bufs: list[np.ndarray | None] = [None, None]
        self._version = [-1, -1]
        """The update whose records each buffer holds (-1: none known)."""
        self._log: np.ndarray | None = None
        """The newest update's log of the entries it changed (:func:`log_array`)."""
        self._gen = 0
        """The number of the newest update."""
        self._parent = -1
        """The update the newest one started from (-1: a state from elsewhere)."""

    def prepare(self, records: np.ndarray, n_sensors: int) -> tuple[np.ndarray, np.ndarray]:
        """(buffer, log) for the update from a state of ``records`` with ``n_sensors``
        sensors: a writable buffer holding the same numbers as ``records`` and the log the
        kernel writes the entries it changes to."""
        src = self._find(records)
        j = (1 - src) if src is not None else int(self._version[0] > self._version[1])
        old = self._bufs[j]
        fits = old is not None and old.shape == records.shape
        del old  # (a reference of its own would keep it from looking free)
        if not (fits and _free(self._bufs, j)):
            self._bufs[j] = np.empty(records.shape)
            self._version[j] = -1
        buf = self._bufs[j]
        n, cap = records.shape[:2]
        if self._log is None or self._log.shape != (n, n_sensors + cap + 1, 3):
            self._log = log_array(n, n_sensors, cap)
            self._version = [-1, -1]
        v = self._version[src] if src is not None else -1
        if v >= 0 and v == self._gen and self._version[j] == self._parent >= 0:
            copy_logged(records, buf, self._log)
        else:
            np.copyto(buf, records)
        self._gen += 1
        self._parent, self._version[j] = v, self._gen
        return buf, self._log

    def _find(self, records: np.ndarray) -> int | None:
        """The buffer ``records`` is the whole of (a state this store made), if any."""
        for i, buf in enumerate(self._bufs):
            if (
                buf is not None
                and records.base is buf
                and records.shape == buf.shape
                and records.strides == buf.strides
                and records.__array_interface__["data"][0] == buf.__array_interface__["data"][0]
            ):
                return i
        return None


def records_view(buf: np.ndarray) -> np.ndarray:
    """A read-only view of a store's buffer (the records a state holds)."""
    out = buf.view()
    out.flags.writeable = False
    return out
