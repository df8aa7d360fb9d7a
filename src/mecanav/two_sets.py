"""Output arrays of a compiled stage used in two sets in turn.

A stage whose kernel writes into arrays handed to it (the Kalman tracker's packed tick, the
packed priority planner, the fused actuation) keeps two sets of them: a tick that continues
from the state the last tick wrote is handed the set the tick before that wrote, so that a
state's arrays hold until the next-but-one tick; any other tick (a state built otherwise, an
older one) gets a new set, and the tick after it continues from that one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class TwoSets(Generic[T]):
    """The set the last tick wrote and the one before it (see the module docstring)."""

    def __init__(self) -> None:
        """No set written yet."""
        self.written: T | None = None
        """The set the last tick was handed (None: none yet)."""
        self._spare: T | None = None
        """The set the tick before it was handed, while the ticks continue."""

    def take(
        self, going_on: bool, new: Callable[[], T], fits: Callable[[T], bool] | None = None
    ) -> T:
        """The set this tick writes: the spare one where ``going_on`` (this tick continues
        from :attr:`written`) and, if given, ``fits`` accepts it; else ``new()``."""
        spare = self._spare if going_on else None
        self._spare = self.written if going_on else None
        out = spare if spare is not None and (fits is None or fits(spare)) else new()
        self.written = out
        return out
