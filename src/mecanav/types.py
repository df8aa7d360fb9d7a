"""Types that several layers share: the reference a controller tracks and the planner modes.

This module depends on nothing but numpy, so the controller, planning, the simulator, metrics
and export can all use it without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")


def built(cls: type[T], **fields: Any) -> T:
    """An instance of the frozen dataclass ``cls`` with these fields, made without its
    ``__init__``, which sets each field through ``object.__setattr__`` (a microsecond or more
    per instance, which a one-world tick building several notices). Only for classes without
    ``__post_init__`` or slots; a field left out reads its class default."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


MODES = ("tracking", "avoiding", "returning", "stopped", "stalled")
"""Planner mode names; a recorded mode is stored as its index into this tuple (int8)."""
TRACKING, AVOIDING, RETURNING, STOPPED, STALLED = range(5)


@dataclass(frozen=True)
class Reference:
    """Desired pose, velocity and acceleration for N worlds, each (N, 3), world frame.

    Units: pose [m, m, rad], velocity [m/s, m/s, rad/s], acceleration [m/s², m/s², rad/s²].
    """

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
