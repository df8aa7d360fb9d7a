"""Output arrays of a compiled kernel kept between calls and reused once nobody holds them.

At N = 1024 the size fit's kernel returns 18 arrays (about 1.9 MB) a call, which it made anew
and filled at every call. :class:`FreeSets` keeps the last few sets a kernel wrote and hands
one back for writing only when no array but the store's own refers to any of its arrays: no
state, no table and no view of them is left (every view a caller gets is a view of the
store's array, so it counts). A set still held is never written; a new one is made instead.
So a state's arrays never change once returned, and the kernel writes the same numbers into
a reused set as into a new one (it writes every entry).

The store is not meant for two threads calling one tracker at once.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Hashable

import numpy as np

KEEP = 3
"""Sets kept at most: a caller holding the state it updates and the one before it leaves
the third one free."""


def _free(arrays: tuple[np.ndarray, ...]) -> bool:
    """Whether nothing but the tuple ``arrays`` refers to any of its arrays."""
    # the tuple's reference, getrefcount's argument and the loop's variable
    return all(sys.getrefcount(a) <= 3 for a in arrays)


class FreeSets:
    """The last :data:`KEEP` output sets of a kernel (see the module docstring)."""

    def __init__(self) -> None:
        """No sets yet."""
        self._sets: list[tuple[Hashable, tuple[np.ndarray, ...]]] = []
        self._next = 0
        """The entry a new set replaces once :data:`KEEP` are kept."""

    def take(self, key: Hashable, new: Callable[[], tuple[np.ndarray, ...]]) -> tuple:
        """A writable set for ``key`` (the shapes it stands for) that nobody else holds: a
        kept one, or ``new()`` (then kept in place of the oldest)."""
        for k, arrays in self._sets:
            if k == key and _free(arrays):
                return arrays
        arrays = new()
        if len(self._sets) < KEEP:
            self._sets.append((key, arrays))
        else:
            self._sets[self._next] = (key, arrays)
            self._next = (self._next + 1) % KEEP
        return arrays


def view_of(a: np.ndarray) -> np.ndarray:
    """A read-only view of a store's array (what a state holds of it)."""
    out = a.view()
    out.flags.writeable = False
    return out
