"""Common interface of the obstacle trackers: their input, their context, the wrapper class.

A tracker turns what the robot senses into a fixed-capacity table of obstacle tracks per
world (:class:`mecanav.perception.tracks.Tracks`). Every array has a leading batch axis of N
independent worlds. A tracker is a thin object around pure functions: ``init`` returns a
state, ``update`` returns a new state, ``tracks`` reads the table out of a state.

The contract (checked for every registered tracker by :mod:`mecanav.perception.checks`):

- ``update`` never modifies its inputs: neither the previous state nor the arrays of the
  :class:`TrackerInput`;
- the arrays of a state, and of the table ``tracks`` hands out, are read-only (successive
  states share the arrays an update did not change; tables are views of states);
- world i's state depends on world i's input only, bit for bit, and the same input gives the
  same state.

A tracker receives, at every control tick, the sensor's readings and the same world snapshot
the sensor was given (:class:`TrackerInput`): trackers of echoes read the readings, a tracker
of the truth (the oracle) reads the snapshot. Trackers are registered by name on
:data:`mecanav.perception.config.TRACKERS` with their options dataclass and built with
:func:`make_tracker`; importing :mod:`mecanav.perception` registers the built-in ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from mecanav.model.params import RobotParams
from mecanav.numerics import is_scalar
from mecanav.perception.config import TRACKERS, PerceptionConfig
from mecanav.perception.tracks import (
    Tracks,
    crossing_direction,
    readonly,
    world_column,
    world_time,
)
from mecanav.sensing.base import Readings, Sensor, WorldSnapshot

__all__ = [
    "PerceptionConfig",
    "Tracker",
    "TrackerBase",
    "TrackerContext",
    "TrackerInput",
    "Tracks",
    "crossing_direction",
    "make_tracker",
    "normalize_fired",
    "with_kernels",
    "world_column",
    "world_time",
]


@dataclass(frozen=True)
class TrackerInput:
    """What every world's tracker is given at one tick (arrays with a leading world axis)."""

    t_s: float | np.ndarray
    """Time of the readings and of the snapshot [s], not earlier than the previous update: one
    time for every world, or (N,) each world's own clock (see :func:`world_time`)."""
    readings: Readings
    """The sensor's readings due in the tick's interval."""
    world: WorldSnapshot
    """The obstacles at ``t_s``: the snapshot the sensor read."""
    pose: np.ndarray
    """(N, 3) true robot pose the sensor read from [m, m, rad]."""
    pose_est: np.ndarray
    """(N, 3) robot pose as the control system knows it; readings are placed with it."""
    path_dir: np.ndarray
    """(N, 2) unit path direction, for the crossing direction."""
    reuse: bool = False
    """Whether the caller keeps no state or table past the next-but-one update (as the
    simulator, which copies what it records): a tracker may then write the new state into the
    arrays of the previous one's predecessor instead of new ones."""

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.pose_est.shape[0])


@dataclass(frozen=True)
class TrackerContext:
    """What a tracker factory is built from besides its options."""

    config: PerceptionConfig
    """The shared settings (capacity, direction threshold, ...)."""
    sensor: Sensor | None = None
    """The sensor whose readings the tracker receives (its geometry, its longest range)."""
    robot_radius_m: float = RobotParams().radius_m
    """Radius of the robot's rim [m]."""


@runtime_checkable
class Tracker(Protocol):
    """An obstacle tracker over N worlds: pure functions of a read-only state."""

    name: str
    config: PerceptionConfig
    options: Any

    def init(self, n_worlds: int) -> Any:
        """Empty state for ``n_worlds`` worlds."""
        ...

    def update(self, state: Any, inp: TrackerInput) -> Any:
        """New state after the input of time ``inp.t_s`` (``state`` is not modified).

        Raises:
            ValueError: if ``inp.t_s`` is earlier than the state's time.
        """
        ...

    def tracks(self, state: Any) -> Tracks:
        """The track table of a state."""
        ...


class TrackerBase:
    """The wrapper class of a tracker: options and context around three pure functions.

    A subclass sets ``name`` and implements :meth:`init_state`, :meth:`update_state` and
    :meth:`table`; :meth:`tracks` hands out the same table again for the latest state it read
    (the simulator and a planner may both read the tracks of one state).
    """

    name: ClassVar[str] = ""

    def __init__(self, options: Any, context: TrackerContext) -> None:
        """Store the options and the context."""
        self.options = options
        self.context = context
        self._latest: tuple[Any, Any, Tracks] | None = None
        """The latest state :meth:`tracks` read, the options and its table."""

    @property
    def config(self) -> PerceptionConfig:
        """The shared settings."""
        return self.context.config

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the latest state and table of :meth:`tracks`."""
        return {**self.__dict__, "_latest": None}

    def init_state(self, n_worlds: int) -> Any:
        """Empty state for ``n_worlds`` worlds."""
        raise NotImplementedError

    def update_state(self, state: Any, inp: TrackerInput) -> Any:
        """The pure update (see :class:`Tracker`)."""
        raise NotImplementedError

    def table(self, state: Any) -> Tracks:
        """The track table of ``state``, built anew."""
        raise NotImplementedError

    def init(self, n_worlds: int) -> Any:
        """Empty state for ``n_worlds`` worlds."""
        return self.init_state(n_worlds)

    def update(self, state: Any, inp: TrackerInput) -> Any:
        """New state after the input of time ``inp.t_s`` (see :class:`Tracker`)."""
        return self.update_state(state, inp)

    def tracks(self, state: Any) -> Tracks:
        """The track table of ``state``; the same table again for the latest state read (kept
        by reference, not weakly: two weak references a tick cost more than the one state and
        table they keep alive)."""
        latest = self._latest
        if latest is not None and latest[0] is state and latest[1] is self.options:
            return latest[2]
        tracks = self.table(state)
        self._latest = (state, self.options, tracks)
        return tracks


def make_tracker(
    config: PerceptionConfig | None = None,
    sensor: Sensor | None = None,
    robot_radius_m: float | None = None,
) -> Tracker:
    """Build the tracker ``config.method`` with its options.

    Args:
        config: Settings; defaults to ``PerceptionConfig()`` (the "kalman" tracker).
        sensor: The sensor whose readings the tracker receives.
        robot_radius_m: Radius of the robot's rim [m]; default that of ``RobotParams()``.

    Returns:
        The tracker.
    """
    cfg = PerceptionConfig() if config is None else config
    radius = RobotParams().radius_m if robot_radius_m is None else robot_radius_m
    return TRACKERS.make(cfg.method, cfg.options, TrackerContext(cfg, sensor, radius))


def with_kernels(tracker: Tracker, compiled: bool) -> Tracker:
    """The same tracker on its compiled kernels or on its numpy reference, where it has both."""
    switch = getattr(tracker, "with_kernels", None)
    return tracker if switch is None else switch(compiled)


def check_time(t_s: float | np.ndarray, state_t_s: float | np.ndarray) -> float | np.ndarray:
    """The tick's time as a float, or (N,) read-only floats for per-world clocks, checked
    against the state's time (NaN: none yet).

    Raises:
        ValueError: If the time is earlier than the state's time (in some world).
    """
    if type(t_s) is float and type(state_t_s) is float:  # the simulator's clock, every tick
        if t_s - state_t_s < 0.0:  # (False for a NaN state time: none yet)
            raise ValueError(f"t_s: must not decrease (got {t_s} after {state_t_s})")
        return t_s
    if is_scalar(t_s) and is_scalar(state_t_s):
        t = float(t_s)
        if not np.isnan(state_t_s) and t - state_t_s < 0.0:
            raise ValueError(f"t_s: must not decrease (got {t_s} after {state_t_s})")
        return t
    t = readonly(np.array(t_s, dtype=float))
    if np.any(t - state_t_s < 0.0):
        raise ValueError("t_s: must not decrease in any world")
    return t


def tick_readings(
    state_t_s: float | np.ndarray, inp: TrackerInput
) -> tuple[float | np.ndarray, np.ndarray, np.ndarray]:
    """What every tracker's update starts from: the tick's time (checked against the state's),
    the ranges and the (N, S) fired mask.

    Args:
        state_t_s: Time of the previous state [s] (NaN: none yet), or (N,) per world.
        inp: The tick's input.

    Returns:
        (t [s] or (N,) [s], ranges (N, S) [m], fired (N, S) bool).

    Raises:
        ValueError: If the time is earlier than the state's time or ``fired`` has a bad shape.
    """
    t_s = check_time(inp.t_s, state_t_s)
    r = np.asarray(inp.readings.ranges_m, dtype=float)
    return t_s, r, normalize_fired(inp.readings.fired, r.shape[0], r.shape[1])


def normalize_fired(fired: np.ndarray, n_worlds: int, n_sensors: int) -> np.ndarray:
    """Fired mask as (N, S) bool from an (S,) or (N, S) mask."""
    mask = np.asarray(fired, dtype=bool)
    if mask.ndim == 1:
        mask = np.broadcast_to(mask[None, :], (n_worlds, n_sensors))
    if mask.shape != (n_worlds, n_sensors):
        raise ValueError(
            f"fired: expected shape (S,) or ({n_worlds}, {n_sensors}) (got {mask.shape})"
        )
    return mask
