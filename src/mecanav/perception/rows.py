"""Tracker states on per-world clocks: some worlds' rows taken out, put back, or reset.

The simulator updates a tracker for all N worlds at one time. An environment for learning
steps each world on its own episode clock and restarts one world while the others go on
(:mod:`mecanav.sim.stepper`); its tracker state keeps each world's time as an (N,) array
(:func:`per_world_clock`), every tracker accepting an (N,) time in its input, and these
functions work on the rows of chosen worlds of any registered tracker's state:

* every array whose leading axis has length N is a per-world array and is sliced by rows;
* nested dataclasses (a state's table) are treated the same way;
* fields excluded from comparison (``compare=False``) are caches derived from the arrays
  (the Kalman tracker's gathered valid tracks): they are dropped, and the tracker derives
  them anew;
* where the rows put back have more or fewer slots than the state (the oracle's obstacle
  slots grow with the snapshot), the missing slots are filled as empty ones: -1 for ids, 0
  for other integers, False for flags, NaN for values.

World i's rows depend on world i alone, which the trackers guarantee (the conformance checks
of :mod:`mecanav.perception.checks`), so updating the taken rows gives the rows the whole
update would give them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mecanav.perception.base import Tracker
from mecanav.perception.tracks import readonly

_CLOCKS = ("t_s", "t_pred_s")
"""Names of the scalar times of a state, made (N,) by :func:`per_world_clock`."""


def per_world_clock(state: Any, n_worlds: int) -> Any:
    """``state`` with its times (``t_s``, ``t_pred_s``) as (N,) arrays, one per world."""
    changes = {
        name: readonly(np.full(n_worlds, float(getattr(state, name))))
        for name in _CLOCKS
        if hasattr(state, name) and np.ndim(getattr(state, name)) == 0
    }
    return dataclasses.replace(state, **changes)


def take_rows(state: Any, rows: np.ndarray, n_worlds: int) -> Any:
    """The state of the worlds ``rows`` (indices) of an N-world state."""
    changes = {}
    for f in dataclasses.fields(state):
        value = getattr(state, f.name)
        if not f.compare:
            changes[f.name] = None
        elif dataclasses.is_dataclass(value):
            changes[f.name] = take_rows(value, rows, n_worlds)
        elif _per_world(value, n_worlds):
            changes[f.name] = readonly(value[rows])
    return dataclasses.replace(state, **changes)


def put_rows(state: Any, rows: np.ndarray, part: Any, n_worlds: int) -> Any:
    """An N-world state whose worlds ``rows`` hold the R-world state ``part``."""
    changes = {}
    for f in dataclasses.fields(state):
        value, new = getattr(state, f.name), getattr(part, f.name)
        if not f.compare:
            changes[f.name] = None
        elif dataclasses.is_dataclass(value):
            changes[f.name] = put_rows(value, rows, new, n_worlds)
        elif _per_world(value, n_worlds):
            changes[f.name] = readonly(_spliced(f.name, value, rows, np.asarray(new)))
    return dataclasses.replace(state, **changes)


def reset_rows(tracker: Tracker, state: Any, rows: np.ndarray, n_worlds: int) -> Any:
    """The state with the worlds ``rows`` back to the tracker's empty state (time NaN)."""
    fresh = per_world_clock(tracker.init(len(rows)), len(rows))
    return put_rows(state, rows, fresh, n_worlds)


def _per_world(value: Any, n_worlds: int) -> bool:
    return isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n_worlds


def _spliced(name: str, whole: np.ndarray, rows: np.ndarray, part: np.ndarray) -> np.ndarray:
    """A copy of ``whole`` with ``part`` in ``rows``, both padded to the wider slot shape."""
    shape = tuple(max(a, b) for a, b in zip(whole.shape[1:], part.shape[1:], strict=True))
    out = _padded(name, whole, shape)
    out[rows] = _padded(name, part, shape)
    return out


def _padded(name: str, a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """A writable copy of ``a`` (N, ...) padded to (N, *shape) with empty-slot values."""
    if a.shape[1:] == shape:
        return a.copy()
    if a.dtype == bool:
        fill: Any = False
    elif np.issubdtype(a.dtype, np.integer):
        fill = -1 if name.endswith("_id") else 0
    else:
        fill = np.nan
    out = np.full((a.shape[0], *shape), fill, dtype=a.dtype)
    out[tuple(slice(0, k) for k in a.shape)] = a
    return out
