"""Taking the worlds that have reached their goal out of a running batch.

A batch runs until its last world arrives or time runs out. Worlds that arrived earlier have
nothing left to compute: their metrics are cut at their arrival tick. The simulator therefore
steps only the worlds still on their way once enough of them have arrived
(:data:`DROP_FRACTION`): every per-world array of the run's state keeps the rows of the worlds
still running, and the record holds the other worlds' channels at their last recorded values
(see :class:`mecanav.sim.recording.Recorder`). Since no world's numbers depend on another's,
each running world computes exactly what it would have computed in the whole batch.

:func:`take_rows` takes rows of any state the run holds: an array whose leading axis is the
batch's, a dataclass of such arrays (nested), or None and scalars (kept). A dataclass that
holds the world axis elsewhere registers its own taker in :data:`TAKERS`; anything else with
no world axis in front raises :class:`NotCompactableError`, and the run then steps every world to
the end as before, rather than guess.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

DROP_FRACTION = 0.75
"""Take the arrived worlds out once the worlds still running are at most this fraction of the
rows stepped [-] (each compaction copies every per-world array once, so it is done only when it
saves a good share of the tick)."""


class NotCompactableError(ValueError):
    """A state of the run holds arrays whose world axis is not known."""


TAKERS: dict[type, Callable[[Any, np.ndarray, int], Any]] = {}
"""Row takers of the state types whose world axis is not the leading one of every array."""


def take_rows(value: Any, rows: np.ndarray, n_worlds: int) -> Any:
    """``value`` restricted to the worlds ``rows`` (indices) of an ``n_worlds``-world batch.

    Arrays keep their writeability (a read-only array gives a read-only copy). Frozen and
    mutable dataclasses are rebuilt with their fields taken; fields excluded from comparison
    (``compare=False``: caches derived from the others) are dropped (set to None).

    Raises:
        NotCompactableError: for an array without the world axis in front, or an object of a type
            this function does not know.
    """
    if value is None or isinstance(value, bool | int | float | str | np.generic):
        return value
    if isinstance(value, np.ndarray):
        return _take_array(value, rows, n_worlds)
    taker = TAKERS.get(type(value))
    if taker is not None:
        return taker(value, rows, n_worlds)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {}
        for f in dataclasses.fields(value):
            if not f.init:
                continue
            if not f.compare:
                changes[f.name] = None
                continue
            changes[f.name] = take_rows(getattr(value, f.name), rows, n_worlds)
        return dataclasses.replace(value, **changes)
    raise NotCompactableError(f"cannot take world rows of a {type(value).__name__}")


def _take_array(a: np.ndarray, rows: np.ndarray, n_worlds: int) -> np.ndarray:
    """Rows of an array with the world axis in front (a 0-d array is kept)."""
    if a.ndim == 0:
        return a
    if a.shape[0] != n_worlds:
        raise NotCompactableError(f"an array of shape {a.shape} has no axis of {n_worlds} worlds")
    out = a[rows]
    if not a.flags.writeable:
        out.flags.writeable = False
    return out


def take_axis(a: np.ndarray, rows: np.ndarray, n_worlds: int, axis: int) -> np.ndarray:
    """Rows of an array whose world axis is ``axis`` (for :data:`TAKERS`)."""
    if a.ndim <= axis or a.shape[axis] != n_worlds:
        raise NotCompactableError(f"an array of shape {a.shape} has no axis of {n_worlds} worlds")
    out = np.take(a, rows, axis=axis)
    if not a.flags.writeable:
        out.flags.writeable = False
    return out


def should_drop(n_running: int, n_rows: int) -> bool:
    """Whether to take the arrived worlds out: some arrived and the running ones are at most
    :data:`DROP_FRACTION` of the ``n_rows`` stepped (none at all: the run ends instead)."""
    return 0 < n_running <= DROP_FRACTION * n_rows


def _health(state: Any, rows: np.ndarray, n_worlds: int) -> Any:
    """The sensor health monitor's state: its counters hold the world axis second."""
    return dataclasses.replace(
        state,
        counts=take_axis(state.counts, rows, n_worlds, 1),
        same_range_m=_take_array(state.same_range_m, rows, n_worlds),
        same_from_m=_take_array(state.same_from_m, rows, n_worlds),
        reason=_take_array(state.reason, rows, n_worlds),
    )


def _register() -> None:
    from mecanav.perception.health import HealthState

    TAKERS[HealthState] = _health


_register()
