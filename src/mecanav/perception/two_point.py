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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mecanav.perception.base import (
    PerceptionConfig,
    Tracks,
    crossing_direction,
    normalize_fired,
    register_tracker,
)
from mecanav.perception.geometry import detection_centres


@dataclass(frozen=True)
class TwoPointState:
    """State of the two-point tracker for N worlds with T slots (world frame, SI).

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
    """

    t_s: float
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
        track_id=np.full((n, t), -1, dtype=np.int64),
        position_m=np.zeros((n, t, 2)),
        anchor_m=np.zeros((n, t, 2)),
        anchor_s=np.zeros((n, t)),
        velocity_m_s=np.zeros((n, t, 2)),
        birth_s=np.zeros((n, t)),
        last_seen_s=np.zeros((n, t)),
        n_readings=np.zeros((n, t), dtype=np.int64),
        next_id=np.zeros(n, dtype=np.int64),
        path_dir=np.tile([1.0, 0.0], (n, 1)),
    )


def _associate(
    a: dict[str, np.ndarray], z: np.ndarray, has: np.ndarray, t_s: float, gate_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest track within gate_m + speed · dt of each world's detection z (N, 2)."""
    gap = np.linalg.norm(a["position_m"] - z[:, None, :], axis=-1)
    speed = np.linalg.norm(a["velocity_m_s"], axis=-1)
    gate = gate_m + speed * (t_s - a["last_seen_s"])
    gap = np.where((a["track_id"] >= 0) & has[:, None] & (gap <= gate), gap, np.inf)
    slot = np.argmin(gap, axis=1)
    return slot, has & np.isfinite(np.take_along_axis(gap, slot[:, None], axis=1)[:, 0])


def _refresh(
    a: dict[str, np.ndarray],
    rows: np.ndarray,
    slot: np.ndarray,
    z: np.ndarray,
    t_s: float,
    min_dt_s: float,
) -> None:
    """Move tracks to their new detection; Eq. 19 velocity once Δt ≥ min_dt_s (in place)."""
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


def _birth(a: dict[str, np.ndarray], z: np.ndarray, want: np.ndarray, t_s: float) -> None:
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
        a[name][rows, slot] = t_s
    a["n_readings"][rows, slot] = 1


def update_state(
    state: TwoPointState,
    t_s: float,
    ranges: np.ndarray,
    fired: np.ndarray,
    pose_est: np.ndarray,
    path_dir: np.ndarray,
    cfg: PerceptionConfig,
    layout: Any,
) -> TwoPointState:
    """Pure two-point tracker update (the input state is not modified).

    Args:
        state: Previous state.
        t_s: Time of the readings [s], not earlier than ``state.t_s``.
        ranges: (N, S) ranges [m], NaN for no echo; read only where ``fired``.
        fired: (S,) or (N, S) bool, the sensors that produced a reading at ``t_s``.
        pose_est: (N, 3) robot pose the readings are placed with.
        path_dir: (N, 2) unit path directions, for the crossing direction.
        cfg: Settings.
        layout: Sonar layout of the S sensors.

    Returns:
        The new state.

    Raises:
        ValueError: If ``t_s`` is earlier than the state's time or ``fired`` has a bad shape.
    """
    if not np.isnan(state.t_s) and t_s < state.t_s:
        raise ValueError(f"t_s: must not decrease (got {t_s} after {state.t_s})")
    r = np.asarray(ranges, dtype=float)
    r = np.where(normalize_fired(fired, r.shape[0], r.shape[1]), r, np.nan)
    a = {name: getattr(state, name).copy() for name in _ARRAYS}
    if np.any(np.isfinite(r)):
        z_all = detection_centres(r, pose_est, layout, cfg.obstacle_radius_m)
        for s in np.flatnonzero(np.any(np.isfinite(r), axis=0)):
            has, z = np.isfinite(r[:, s]), np.nan_to_num(z_all[:, s])
            slot, assoc = _associate(a, z, has, t_s, cfg.gate_m)
            rows = np.flatnonzero(assoc)
            if rows.size:
                _refresh(a, rows, slot[rows], z[rows], t_s, cfg.min_dt_s)
            _birth(a, z, has & ~assoc, t_s)
    stale = t_s - a["last_seen_s"] > cfg.track_timeout_s
    a["track_id"] = np.where(stale, -1, a["track_id"])
    return TwoPointState(t_s=float(t_s), path_dir=np.asarray(path_dir, dtype=float), **a)


def state_tracks(state: TwoPointState, cfg: PerceptionConfig) -> Tracks:
    """Track table of a two-point state; empty slots hold NaN (0 for counts and direction)."""
    valid = state.track_id >= 0
    v2 = valid[..., None]
    t = 0.0 if np.isnan(state.t_s) else state.t_s
    n, cap = valid.shape
    direction = crossing_direction(state.velocity_m_s, state.path_dir, cfg.min_speed_m_s)
    return Tracks(
        track_id=state.track_id.copy(),
        position_m=np.where(v2, state.position_m, np.nan),
        velocity_m_s=np.where(v2, state.velocity_m_s, np.nan),
        covariance=np.full((n, cap, 4, 4), np.nan),
        age_s=np.where(valid, t - state.birth_s, np.nan),
        n_readings=np.where(valid, state.n_readings, 0),
        last_seen_s=np.where(valid, state.last_seen_s, np.nan),
        direction=np.where(valid, direction, 0).astype(np.int8),
    )


@register_tracker("two_point")
class TwoPointTracker:
    """The paper's tracker: nearest-neighbour association and two-point velocities."""

    name = "two_point"

    def __init__(self, config: PerceptionConfig, layout: Any) -> None:
        """Store the configuration and the sonar layout."""
        self.config = config
        self.layout = layout

    def init(self, n_worlds: int) -> TwoPointState:
        """Empty state for ``n_worlds`` worlds."""
        return init_state(n_worlds, self.config.max_tracks)

    def update(
        self,
        state: TwoPointState,
        t_s: float,
        ranges: np.ndarray,
        fired: np.ndarray,
        pose_est: np.ndarray,
        path_dir: np.ndarray,
    ) -> TwoPointState:
        """New state after the readings of time ``t_s`` (see the Tracker protocol)."""
        return update_state(state, t_s, ranges, fired, pose_est, path_dir, self.config, self.layout)

    def tracks(self, state: TwoPointState) -> Tracks:
        """The track table of ``state``."""
        return state_tracks(state, self.config)
