"""A tracker that reports the truth ("oracle"): the obstacles near the robot, exactly.

It reads the world snapshot the sensor was given, not the readings: every active obstacle
whose surface lies within ``range_m`` (by default the sensor's longest range) of the robot's
rim, at the true robot pose, is reported with its true centre and velocity. It stays local
like a sonar tracker, so that a planner fed by it sees what a perfect tracker of the sonars
could at best know; planners compared on it and on a real tracker separate the planning from
the perception.

Each obstacle keeps one track id for the whole run, given in the order the obstacles first
come into view (the lowest slot first among those that do so together). When more obstacles
are in view than there are track slots, the nearest ones (surface to rim) are reported. The
slots hold the reported obstacles in slot order of the world's obstacles. The covariance is 0
(the truth), NaN in empty slots; ``n_readings`` counts the updates an obstacle was in view;
``last_seen_s`` is the latest of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.perception.base import (
    TrackerBase,
    TrackerContext,
    TrackerInput,
    check_time,
    world_column,
)
from mecanav.perception.config import register_tracker
from mecanav.perception.tracks import Tracks, crossing_direction, readonly, track_table


@dataclass(frozen=True)
class OracleOptions:
    """Settings of the oracle tracker."""

    range_m: float | None = None
    """Longest gap from the robot's rim to an obstacle's surface that is reported [m]; None
    takes the sensor's longest range."""

    def __post_init__(self) -> None:
        if self.range_m is not None and not (math.isfinite(self.range_m) and self.range_m > 0):
            raise ValueError(f"range_m: must be > 0 (got {self.range_m})")


@dataclass(frozen=True)
class OracleState:
    """What the oracle remembers per obstacle slot (N worlds, K obstacle slots; read-only).

    The track table is built at each update (``table``), as the truth at that time.

    Attributes:
        t_s: Time of the latest update [s] (NaN before the first).
        obstacle_id: (N, K) int64 track id of each obstacle, -1 until it first comes into view
            (K = 0 before the first update).
        first_seen_s: (N, K) time the obstacle first came into view [s], NaN until then.
        last_seen_s: (N, K) latest time it was in view [s], NaN until then.
        n_readings: (N, K) int64 number of updates it was in view.
        next_id: (N,) int64 id the next obstacle to come into view receives.
        table: The track table of ``t_s``.
    """

    t_s: float | np.ndarray
    obstacle_id: np.ndarray
    first_seen_s: np.ndarray
    last_seen_s: np.ndarray
    n_readings: np.ndarray
    next_id: np.ndarray
    table: Tracks


def _empty_table(n: int, capacity: int) -> Tracks:
    """A track table without tracks."""
    return track_table(
        float("nan"),
        track_id=readonly(np.full((n, capacity), -1, dtype=np.int64)),
        position_m=readonly(np.full((n, capacity, 2), np.nan)),
        velocity_m_s=readonly(np.full((n, capacity, 2), np.nan)),
        covariance=readonly(np.full((n, capacity, 4, 4), np.nan)),
        birth_s=np.full((n, capacity), np.nan),
        n_readings=readonly(np.zeros((n, capacity), dtype=np.int64)),
        last_seen_s=readonly(np.full((n, capacity), np.nan)),
        direction=readonly(np.zeros((n, capacity), dtype=np.int8)),
        radius_m=readonly(np.full((n, capacity), np.nan)),
    )


def init_state(n_worlds: int, capacity: int) -> OracleState:
    """Empty oracle state for N worlds and T track slots (the obstacle slots come later)."""
    n = n_worlds
    return OracleState(
        t_s=float("nan"),
        obstacle_id=readonly(np.full((n, 0), -1, dtype=np.int64)),
        first_seen_s=readonly(np.full((n, 0), np.nan)),
        last_seen_s=readonly(np.full((n, 0), np.nan)),
        n_readings=readonly(np.zeros((n, 0), dtype=np.int64)),
        next_id=readonly(np.zeros(n, dtype=np.int64)),
        table=_empty_table(n, capacity),
    )


def in_view(
    inp: TrackerInput, range_m: float, robot_radius_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Active obstacles whose surface is within ``range_m`` of the robot's rim (true pose).

    Returns:
        ((N, K) bool in view, (N, K) surface-to-rim gaps [m], inf in inactive slots).
    """
    w = inp.world
    dx = w.centres_m[..., 0] - inp.pose[:, 0:1]
    dy = w.centres_m[..., 1] - inp.pose[:, 1:2]
    gap = np.hypot(dx, dy) - w.radii_m - robot_radius_m
    gap = np.where(w.active, gap, np.inf)
    return gap <= range_m, gap


def _reported(view: np.ndarray, gap: np.ndarray, capacity: int) -> np.ndarray:
    """(N, K) bool: the obstacles in view that get a slot, the nearest ``capacity`` of a world."""
    if view.shape[1] <= capacity:
        return view
    # Rank by gap (ties by slot); keep the first `capacity` of those in view.
    order = np.argsort(np.where(view, gap, np.inf), axis=1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(view.shape[1])[None, :], axis=1)
    return view & (rank < capacity)


def _remember(
    state: OracleState, seen: np.ndarray, t_s: float | np.ndarray
) -> dict[str, np.ndarray]:
    """Ids, first and last sightings and counts per obstacle after the sightings ``seen``."""
    n, k = seen.shape
    old = state.obstacle_id.shape[1]
    ids = np.full((n, k), -1, dtype=np.int64)
    first = np.full((n, k), np.nan)
    last = np.full((n, k), np.nan)
    count = np.zeros((n, k), dtype=np.int64)
    ids[:, :old] = state.obstacle_id
    first[:, :old] = state.first_seen_s
    last[:, :old] = state.last_seen_s
    count[:, :old] = state.n_readings
    new = seen & (ids < 0)
    # New ids in slot order within each world: next_id + the rank of the slot among the new.
    ids = np.where(new, state.next_id[:, None] + np.cumsum(new, axis=1) - 1, ids)
    first = np.where(new, world_column(t_s), first)
    last = np.where(seen, world_column(t_s), last)
    count = count + seen
    next_id = state.next_id + np.sum(new, axis=1)
    return {"obstacle_id": ids, "first_seen_s": first, "last_seen_s": last,
            "n_readings": count, "next_id": next_id}  # fmt: skip


def _table(
    inp: TrackerInput, t_s: float | np.ndarray, seen: np.ndarray, memory: dict[str, np.ndarray],
    capacity: int, min_speed_m_s: float,
) -> Tracks:  # fmt: skip
    """The track table: the obstacles ``seen`` (N, K) in their slot order, T slots per world."""
    n = seen.shape[0]
    rows, cols = np.nonzero(seen)
    slot = np.cumsum(seen, axis=1)[rows, cols] - 1
    shape = (n, capacity)
    track_id = np.full(shape, -1, dtype=np.int64)
    position = np.full((*shape, 2), np.nan)
    velocity = np.full((*shape, 2), np.nan)
    covariance = np.full((*shape, 4, 4), np.nan)
    birth = np.full(shape, np.nan)
    n_readings = np.zeros(shape, dtype=np.int64)
    last_seen = np.full(shape, np.nan)
    radius = np.full(shape, np.nan)
    track_id[rows, slot] = memory["obstacle_id"][rows, cols]
    position[rows, slot] = inp.world.centres_m[rows, cols]
    velocity[rows, slot] = inp.world.velocities_m_s[rows, cols]
    covariance[rows, slot] = 0.0
    birth[rows, slot] = memory["first_seen_s"][rows, cols]
    n_readings[rows, slot] = memory["n_readings"][rows, cols]
    last_seen[rows, slot] = memory["last_seen_s"][rows, cols]
    radius[rows, slot] = inp.world.radii_m[rows, cols]
    direction = crossing_direction(velocity, np.asarray(inp.path_dir, dtype=float), min_speed_m_s)
    return track_table(
        t_s,
        track_id=readonly(track_id),
        position_m=readonly(position),
        velocity_m_s=readonly(velocity),
        covariance=readonly(covariance),
        birth_s=birth,
        n_readings=readonly(n_readings),
        last_seen_s=readonly(last_seen),
        direction=readonly(direction),
        radius_m=readonly(radius),
    )


def update_state(
    state: OracleState,
    inp: TrackerInput,
    range_m: float,
    robot_radius_m: float,
    capacity: int,
    min_speed_m_s: float,
) -> OracleState:
    """Pure oracle update: the obstacles in view at ``inp.t_s`` (the readings are not read).

    Args:
        state: Previous state.
        inp: The tick's input; its world snapshot and true robot pose are read.
        range_m: Longest surface-to-rim gap reported [m].
        robot_radius_m: Radius of the robot's rim [m].
        capacity: Track slots T per world.
        min_speed_m_s: Tracks slower than this report direction 0 [m/s].

    Returns:
        The new state.

    Raises:
        ValueError: If the time is earlier than the state's time, or the snapshot has fewer
            obstacle slots than before.
    """
    t_s = check_time(inp.t_s, state.t_s)
    if inp.world.active.shape[1] < state.obstacle_id.shape[1]:
        raise ValueError(
            f"world: {inp.world.active.shape[1]} obstacle slots after {state.obstacle_id.shape[1]}"
        )
    view, gap = in_view(inp, range_m, robot_radius_m)
    seen = _reported(view, gap, capacity)
    memory = _remember(state, seen, t_s)
    table = _table(inp, t_s, seen, memory, capacity, min_speed_m_s)
    frozen = {name: readonly(value) for name, value in memory.items()}
    return OracleState(t_s=t_s, table=table, **frozen)


class OracleTracker(TrackerBase):
    """The truth about the obstacles near the robot (see :mod:`mecanav.perception.oracle`)."""

    name = "oracle"
    options: OracleOptions

    @property
    def range_m(self) -> float:
        """Longest surface-to-rim gap reported [m].

        Raises:
            ValueError: without ``range_m`` and without a sensor to take it from.
        """
        if self.options.range_m is not None:
            return self.options.range_m
        if self.context.sensor is None:
            raise ValueError("range_m: the oracle needs a sensor or range_m")
        return float(self.context.sensor.range_max_m)

    def init_state(self, n_worlds: int) -> OracleState:
        """Empty state for ``n_worlds`` worlds."""
        return init_state(n_worlds, self.config.max_tracks)

    def update_state(self, state: OracleState, inp: TrackerInput) -> OracleState:
        """New state after the input of time ``inp.t_s`` (see :func:`update_state`)."""
        return update_state(
            state,
            inp,
            self.range_m,
            self.context.robot_radius_m,
            self.config.max_tracks,
            self.config.min_speed_m_s,
        )

    def table(self, state: OracleState) -> Tracks:
        """The track table of ``state``."""
        return state.table


@register_tracker("oracle", OracleOptions)
def _oracle(options: OracleOptions, context: TrackerContext) -> OracleTracker:
    return OracleTracker(options, context)
