"""The paper's two-point obstacle velocity estimate ("two_point", paper Section 4, Eq. 19).

Every detection is turned into an obstacle centre on the sensor axis at range + R_ob. It is
associated with the nearest track whose latest centre lies within ``gate_m + speed · dt`` (dt
since that track was last seen); otherwise it starts a new track in a free slot. The velocity
comes from two detections Δt apart, exactly as Eq. 19: speed = |p(i+1) - p(i)| / Δt, heading
atan2(Δy, Δx), i.e. v = (p(i+1) - p(i)) / Δt. The earlier point (the anchor) is kept until a
detection at least ``min_dt_s`` later arrives, so that Δt ≥ min_dt_s. There is no filtering:
the track position is the latest detection and the covariance is NaN. A track is deleted when
not seen for ``track_timeout_s``. Sensors are processed one after another (a loop over the
S ≤ 6 sensors, vectorized over worlds and tracks inside).

The state keeps empty slots as NaN (0 readings) and its arrays read-only, so that the track
table is a set of views of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.perception.base import (
    TrackerBase,
    TrackerContext,
    TrackerInput,
    tick_readings,
    world_column,
    world_time,
)
from mecanav.perception.config import SonarTrackerOptions, register_tracker
from mecanav.perception.geometry import detection_centres
from mecanav.perception.tracks import (
    Tracks,
    assumed_radius,
    crossing_direction,
    readonly,
    track_table,
)


@dataclass(frozen=True)
class TwoPointOptions(SonarTrackerOptions):
    """Settings of the two-point tracker."""

    gate_m: float = 0.4
    """Association gate radius at zero speed [m]; grows by speed·dt."""
    min_dt_s: float = 0.3
    """Smallest time between the two detections of a velocity estimate [s]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (math.isfinite(self.gate_m) and self.gate_m > 0):
            raise ValueError(f"gate_m: must be > 0 (got {self.gate_m})")
        if not (math.isfinite(self.min_dt_s) and self.min_dt_s >= 0):
            raise ValueError(f"min_dt_s: must be >= 0 (got {self.min_dt_s})")


@dataclass(frozen=True)
class TwoPointState:
    """State of the two-point tracker for N worlds with T slots (world frame, SI).

    The arrays are read-only; empty slots hold NaN (0 readings).

    Attributes:
        t_s: Time of the latest update [s] (NaN before the first).
        track_id: (N, T) int64 ids, -1 for an empty slot.
        position_m: (N, T, 2) latest detected centre [m].
        anchor_m: (N, T, 2) earlier detection the next velocity is measured from [m].
        anchor_s: (N, T) time of the anchor [s].
        velocity_m_s: (N, T, 2) latest two-point velocity [m/s], 0 until the first.
        birth_s: (N, T) birth time [s].
        last_seen_s: (N, T) time of the latest detection [s].
        n_readings: (N, T) int64 number of detections.
        next_id: (N,) int64 id the next track of each world receives.
        path_dir: (N, 2) unit path direction of the latest update.
        covariance: (N, T, 4, 4) NaN, the covariance the table reports.
    """

    t_s: float | np.ndarray
    track_id: np.ndarray
    position_m: np.ndarray
    anchor_m: np.ndarray
    anchor_s: np.ndarray
    velocity_m_s: np.ndarray
    birth_s: np.ndarray
    last_seen_s: np.ndarray
    n_readings: np.ndarray
    next_id: np.ndarray
    path_dir: np.ndarray
    covariance: np.ndarray


_ARRAYS = (
    "track_id",
    "position_m",
    "anchor_m",
    "anchor_s",
    "velocity_m_s",
    "birth_s",
    "last_seen_s",
    "n_readings",
    "next_id",
)
_SLOT_VALUES = ("position_m", "anchor_m", "anchor_s", "velocity_m_s", "birth_s", "last_seen_s")
"""Per-slot arrays that hold NaN in an empty slot."""


def init_state(n_worlds: int, capacity: int) -> TwoPointState:
    """Empty two-point state.

    Args:
        n_worlds: Number of worlds N.
        capacity: Track slots T per world.

    Returns:
        A state without tracks.
    """
    n, t = n_worlds, capacity
    return TwoPointState(
        t_s=float("nan"),
        track_id=readonly(np.full((n, t), -1, dtype=np.int64)),
        position_m=readonly(np.full((n, t, 2), np.nan)),
        anchor_m=readonly(np.full((n, t, 2), np.nan)),
        anchor_s=readonly(np.full((n, t), np.nan)),
        velocity_m_s=readonly(np.full((n, t, 2), np.nan)),
        birth_s=readonly(np.full((n, t), np.nan)),
        last_seen_s=readonly(np.full((n, t), np.nan)),
        n_readings=readonly(np.zeros((n, t), dtype=np.int64)),
        next_id=readonly(np.zeros(n, dtype=np.int64)),
        path_dir=readonly(np.tile([1.0, 0.0], (n, 1))),
        covariance=readonly(np.full((n, t, 4, 4), np.nan)),
    )


def _associate(
    a: dict[str, np.ndarray], z: np.ndarray, has: np.ndarray, t_s: float | np.ndarray, gate_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest track within gate_m + speed · dt of each world's detection z (N, 2)."""
    gap = np.linalg.norm(a["position_m"] - z[:, None, :], axis=-1)
    speed = np.linalg.norm(a["velocity_m_s"], axis=-1)
    gate = gate_m + speed * (world_column(t_s) - a["last_seen_s"])
    gap = np.where((a["track_id"] >= 0) & has[:, None] & (gap <= gate), gap, np.inf)
    slot = np.argmin(gap, axis=1)
    return slot, has & np.isfinite(np.take_along_axis(gap, slot[:, None], axis=1)[:, 0])


def _refresh(
    a: dict[str, np.ndarray],
    rows: np.ndarray,
    slot: np.ndarray,
    z: np.ndarray,
    t_s: float | np.ndarray,
    min_dt_s: float,
) -> None:
    """Move tracks to their new detection; Eq. 19 velocity once Δt ≥ min_dt_s (in place)."""
    t_s = world_time(t_s, rows)
    dt = t_s - a["anchor_s"][rows, slot]
    ready = (dt >= min_dt_s) & (dt > 0.0)
    safe_dt = np.where(ready, dt, 1.0)[:, None]
    v_new = (z - a["anchor_m"][rows, slot]) / safe_dt
    a["velocity_m_s"][rows, slot] = np.where(ready[:, None], v_new, a["velocity_m_s"][rows, slot])
    a["anchor_m"][rows, slot] = np.where(ready[:, None], z, a["anchor_m"][rows, slot])
    a["anchor_s"][rows, slot] = np.where(ready, t_s, a["anchor_s"][rows, slot])
    a["position_m"][rows, slot] = z
    a["last_seen_s"][rows, slot] = t_s
    a["n_readings"][rows, slot] += 1


def _birth(
    a: dict[str, np.ndarray], z: np.ndarray, want: np.ndarray, t_s: float | np.ndarray
) -> None:
    """Start tracks at z (N, 2) where ``want``, in a free slot or the stalest one (in place)."""
    valid = a["track_id"] >= 0
    score = np.where(valid, a["last_seen_s"], -np.inf)
    slot = np.argmin(score, axis=1)
    stale = np.take_along_axis(score, slot[:, None], axis=1)[:, 0] < t_s
    rows = np.flatnonzero(want & stale)
    if rows.size == 0:
        return
    slot = slot[rows]
    a["track_id"][rows, slot] = a["next_id"][rows]
    a["next_id"][rows] += 1
    for name in ("position_m", "anchor_m"):
        a[name][rows, slot] = z[rows]
    a["velocity_m_s"][rows, slot] = 0.0
    for name in ("anchor_s", "birth_s", "last_seen_s"):
        a[name][rows, slot] = world_time(t_s, rows)
    a["n_readings"][rows, slot] = 1


def _expire(a: dict[str, np.ndarray], t_s: float | np.ndarray, timeout_s: float) -> None:
    """Empty the slots of tracks not seen for ``timeout_s`` (in place)."""
    stale = (a["track_id"] >= 0) & (world_column(t_s) - a["last_seen_s"] > timeout_s)
    if not np.any(stale):
        return
    a["track_id"][stale] = -1
    a["n_readings"][stale] = 0
    for name in _SLOT_VALUES:
        a[name][stale] = np.nan


def update_state(state: TwoPointState, inp: TrackerInput, cfg: TwoPointOptions) -> TwoPointState:
    """Pure two-point tracker update (the input state is not modified).

    Args:
        state: Previous state.
        inp: The tick's input: readings (ranges read only where fired, placed with the layout
            they carry and ``inp.pose_est``), time not earlier than ``state.t_s``, path
            directions for the crossing direction. The world snapshot is not read.
        cfg: Settings.

    Returns:
        The new state.

    Raises:
        ValueError: If the time is earlier than the state's time or ``fired`` has a bad shape.
    """
    t_s, r, fired = tick_readings(state.t_s, inp)
    r = np.where(fired, r, np.nan)
    a = {name: getattr(state, name).copy() for name in _ARRAYS}
    if np.any(np.isfinite(r)):
        z_all = detection_centres(r, inp.pose_est, inp.readings.layout, cfg.obstacle_radius_m)
        for s in np.flatnonzero(np.any(np.isfinite(r), axis=0)):
            has, z = np.isfinite(r[:, s]), np.nan_to_num(z_all[:, s])
            slot, assoc = _associate(a, z, has, t_s, cfg.gate_m)
            rows = np.flatnonzero(assoc)
            if rows.size:
                _refresh(a, rows, slot[rows], z[rows], t_s, cfg.min_dt_s)
            _birth(a, z, has & ~assoc, t_s)
    _expire(a, t_s, cfg.track_timeout_s)
    frozen = {name: readonly(value) for name, value in a.items()}
    path = readonly(np.array(inp.path_dir, dtype=float))
    return TwoPointState(t_s=t_s, path_dir=path, covariance=state.covariance, **frozen)


def state_tracks(state: TwoPointState, min_speed_m_s: float, radius_m: float) -> Tracks:
    """Track table of a two-point state: views of its arrays; NaN covariance; the assumed
    obstacle radius ``radius_m`` [m] for every track."""
    direction = crossing_direction(state.velocity_m_s, state.path_dir, min_speed_m_s)
    return track_table(
        state.t_s,
        track_id=state.track_id,
        position_m=state.position_m,
        velocity_m_s=state.velocity_m_s,
        covariance=state.covariance,
        birth_s=state.birth_s,
        n_readings=state.n_readings,
        last_seen_s=state.last_seen_s,
        direction=readonly(direction),
        radius_m=assumed_radius(state.track_id, radius_m),
    )


class TwoPointTracker(TrackerBase):
    """The paper's tracker: nearest-neighbour association and two-point velocities."""

    name = "two_point"
    options: TwoPointOptions

    def init_state(self, n_worlds: int) -> TwoPointState:
        """Empty state for ``n_worlds`` worlds."""
        return init_state(n_worlds, self.config.max_tracks)

    def update_state(self, state: TwoPointState, inp: TrackerInput) -> TwoPointState:
        """New state after the input of time ``inp.t_s`` (see :func:`update_state`)."""
        return update_state(state, inp, self.options)

    def table(self, state: TwoPointState) -> Tracks:
        """The track table of ``state`` (see :func:`state_tracks`)."""
        return state_tracks(state, self.config.min_speed_m_s, self.options.obstacle_radius_m)


@register_tracker("two_point", TwoPointOptions)
def _two_point(options: TwoPointOptions, context: TrackerContext) -> TwoPointTracker:
    return TwoPointTracker(options, context)
