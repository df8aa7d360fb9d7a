"""Large preallocated arrays whose memory pages are made ahead of the writes.

A record of a thousand worlds grows by about a megabyte a tick. An array from ``np.empty``
owns no memory pages yet: each 4 KiB page is made (and zeroed) by the operating system when
it is first written, one trap at a time, inside the tick that writes it; on a machine where
numpy asks for huge pages (Linux's transparent huge pages "madvise" mode) the kernel may stop
the writer to compact memory for each 2 MiB page instead. Measured on this project's 2-core
machine: 275 MB written tick by tick in 190 ms with 4 KiB pages made on first write, 35 ms or
550–990 ms with huge pages (depending on the state of the machine's memory), 15 ms when the
pages were made beforehand.

:class:`PagesAhead` gives arrays of at least :data:`AHEAD_MIN_BYTES` their own private
anonymous memory mapping (no huge-page request) and, as the writer reaches tick k, asks the
operating system to make the pages of the next ticks in one call per array
(``madvise(MADV_POPULATE_WRITE)``, Linux 5.14 and later), on a background thread or in the
writer's own: the writer then finds them made.
Making a page writes nothing into it that a reader could see (a new page reads as zeros and
the writer's values are written after or over it, whichever comes first), so the arrays hold
exactly what is written into them, whatever the thread's progress. Where the call is not
available (another system, an older kernel) the arrays are plain ``np.empty`` ones.
"""

from __future__ import annotations

import ctypes
import mmap
import queue
import sys
import threading
from collections.abc import Callable

import numpy as np

AHEAD_MIN_BYTES = 4 << 20
"""Smallest array [bytes] that gets its own mapping and its pages made ahead."""
AHEAD_TICKS = 16
"""Ticks of every array whose pages are asked for at once (the next batch is asked for when
the writer reaches the middle of the last one)."""
IDLE_S = 1.0
"""Seconds the thread waits for the next range before it ends."""
_MADV_POPULATE_WRITE = 23
"""Linux's ``madvise`` advice that makes a range's pages, writable, without writing them."""
_PAGE = mmap.PAGESIZE


def _madvise() -> Callable[[int, int, int], int] | None:
    """libc's ``madvise`` (ctypes releases the interpreter lock during the call), if this is
    Linux and the call accepts ``MADV_POPULATE_WRITE``; else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        f = libc.madvise
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    f.restype = ctypes.c_int
    probe = mmap.mmap(-1, _PAGE, flags=mmap.MAP_PRIVATE)
    try:
        address = ctypes.addressof(ctypes.c_char.from_buffer(probe))
        ok = f(address, _PAGE, _MADV_POPULATE_WRITE) == 0
    finally:
        probe.close()
    return f if ok else None


_CALL: list = []
"""[madvise or None], once probed."""


def _populate_call() -> Callable[[int, int, int], int] | None:
    if not _CALL:
        _CALL.append(_madvise())
    return _CALL[0]


class PagesAhead:
    """Arrays with a leading tick axis whose pages are made ahead of the writer."""

    def __init__(self, background: bool = True) -> None:
        """``background``: make the pages on a thread of their own (else in the writer's
        thread, all of the next ticks' pages in one call: cheaper than a trap a page, and no
        second thread to take a core from the kernels' threads)."""
        self._background = background
        self._arrays: list[np.ndarray] = []
        self._asked = 0
        """Ticks of every array whose pages have been asked for."""
        self._thread: threading.Thread | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        """Ranges of ticks asked for, in order ((-1, -1): stop)."""

    def empty(self, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
        """An uninitialised array of ``shape`` (ticks first) and ``dtype``: ``np.empty``'s,
        or for at least :data:`AHEAD_MIN_BYTES` one of its own mapping, its pages made ahead
        as :meth:`reached` is told the ticks written."""
        dtype = np.dtype(dtype)
        count = int(np.prod(shape, dtype=np.int64))
        nbytes = count * dtype.itemsize
        if nbytes < AHEAD_MIN_BYTES or dtype.hasobject or _populate_call() is None:
            return np.empty(shape, dtype=dtype)
        # private: a forked child's writes are its own, as with np.empty's memory
        mapping = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE)
        out = np.frombuffer(mapping, dtype=dtype, count=count).reshape(shape)
        self._arrays.append(out)
        return out

    def reached(self, tick: int) -> None:
        """The writer is at ``tick``: ask for the pages of the next :data:`AHEAD_TICKS`
        ticks of every array once it passes the middle of those asked for."""
        if not self._arrays or tick + AHEAD_TICKS // 2 < self._asked:
            return
        lo = self._asked
        self._asked = hi = max(lo, tick) + AHEAD_TICKS
        if not self._background:
            madvise = _populate_call()
            for a in self._arrays:
                _populate(madvise, a, lo, hi)
            return
        self._queue.put((lo, hi))  # (no lock: the thread may be in a call of its own)
        thread = self._thread
        if thread is None or not thread.is_alive():  # (none yet, or it ended when idle)
            self._thread = threading.Thread(target=self._work, name="mecanav-pages", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Let the thread end; the arrays stay as they are, and no more pages are made
        ahead (ranges still asked for are dropped: a page not made is made on first write)."""
        self._arrays = []
        thread, self._thread = self._thread, None
        if thread is not None:
            self._queue.put((-1, -1))
            thread.join()

    def _work(self) -> None:
        """The thread: make the pages of each range of ticks asked for, in order; it ends
        when closed or after :data:`IDLE_S` with nothing asked (a writer that stopped
        without closing), so that it never holds the arrays for longer."""
        madvise = _populate_call()
        while True:
            try:
                lo, hi = self._queue.get(timeout=IDLE_S)
            except queue.Empty:
                return
            if lo < 0:
                return
            for a in list(self._arrays):
                _populate(madvise, a, lo, hi)


def _populate(madvise: Callable[[int, int, int], int], a: np.ndarray, lo: int, hi: int) -> None:
    """Make the whole pages of ticks [lo, hi) of ``a`` (a C-contiguous array of its own
    mapping); a failure leaves them to be made on first write."""
    row = a.strides[0]
    end_tick = min(hi, a.shape[0])
    if lo >= end_tick:
        return
    base = a.ctypes.data
    start = base + lo * row
    start -= (start - base) % _PAGE  # (the mapping starts on a page: align down within it)
    end = base + end_tick * row
    if end > start:
        madvise(start, end - start, _MADV_POPULATE_WRITE)
