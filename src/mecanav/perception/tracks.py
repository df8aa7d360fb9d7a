"""The track table every tracker hands out, and how a tracker builds it from its state.

A tracker keeps a fixed capacity of T track slots per world; empty slots carry
``track_id == -1``. The trackers keep their states with NaN in the empty slots (0 readings),
so that :func:`track_table` can hand out read-only views of the state's arrays without copies
or masks.

A tracker's time is one float for every world (the simulator's clock) or (N,) floats, each
world's own clock (:mod:`mecanav.sim.stepper`); :func:`world_time` and :func:`world_column`
combine either with per-world arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.numerics import is_scalar


@dataclass(frozen=True)
class Tracks:
    """Obstacle tracks of N worlds with a fixed capacity of T slots each, world frame, SI.

    The arrays are read-only (often views of the tracker's state). Empty slots hold NaN, 0 for
    ``n_readings`` and ``direction``.

    Attributes:
        track_id: (N, T) int64 track identifiers, -1 for an empty slot; unique within a world and
            increasing with the order of birth.
        position_m: (N, T, 2) estimated obstacle centre [m].
        velocity_m_s: (N, T, 2) estimated obstacle velocity [m/s] (0 while unknown).
        covariance: (N, T, 4, 4) covariance of (x, y, vx, vy); NaN for methods without one,
            zeros for a tracker that reports the truth.
        age_s: (N, T) time since the track's birth [s].
        n_readings: (N, T) int64 number of readings (sonar echoes, or for the oracle ticks in
            view) the track has absorbed.
        last_seen_s: (N, T) time of the track's latest reading [s].
        direction: (N, T) int8 crossing direction relative to the path direction: +1 when
            cross(path_dir, v) > 0 (the obstacle moves right to left, toward the path's left
            side), -1 for left to right, 0 when unknown, too slow or static.
        radius_m: (N, T) estimated obstacle radius [m], NaN in empty slots: the kalman
            tracker's size estimate (its assumed ``obstacle_radius_m`` while it has none or with
            ``extent = "fixed"``), the truth for the oracle, the assumed radius for two_point.
            None (a table built by hand) means unknown: readers take their assumed radius.
    """

    track_id: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    covariance: np.ndarray
    age_s: np.ndarray
    n_readings: np.ndarray
    last_seen_s: np.ndarray
    direction: np.ndarray
    radius_m: np.ndarray | None = None

    @property
    def valid(self) -> np.ndarray:
        """(N, T) bool, True for occupied slots."""
        return self.track_id >= 0

    @property
    def speed_m_s(self) -> np.ndarray:
        """(N, T) estimated speed [m/s]."""
        return np.hypot(self.velocity_m_s[..., 0], self.velocity_m_s[..., 1])

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.track_id.shape[0])

    @property
    def capacity(self) -> int:
        """Number of track slots T per world."""
        return int(self.track_id.shape[1])


def world_time(t_s: float | np.ndarray, rows: np.ndarray) -> float | np.ndarray:
    """The time of the worlds ``rows``: ``t_s`` itself when one time serves every world, else
    its entries ``rows`` (per-world clocks)."""
    return t_s if np.ndim(t_s) == 0 else t_s[rows]


def world_column(t_s: float | np.ndarray) -> float | np.ndarray:
    """A time to combine with (N, T) slot arrays: ``t_s`` itself, or (N, 1) per world."""
    return t_s if np.ndim(t_s) == 0 else t_s[:, None]


def _scalar(t_s: float) -> float:
    """One time, NaN (never updated) as 0 [s]."""
    return 0.0 if np.isnan(t_s) else float(t_s)


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` with its writeable flag cleared, in place (states share arrays between updates)."""
    a.flags.writeable = False
    return a


def track_table(
    t_s: float | np.ndarray,
    track_id: np.ndarray,
    position_m: np.ndarray,
    velocity_m_s: np.ndarray,
    covariance: np.ndarray,
    birth_s: np.ndarray,
    n_readings: np.ndarray,
    last_seen_s: np.ndarray,
    direction: np.ndarray,
    radius_m: np.ndarray | None = None,
) -> Tracks:
    """The track table from a state's arrays, which hold NaN in the empty slots (0 readings).

    The arrays are taken as they are (read-only views of the state, no copies); only the age
    ``t_s - birth_s`` is computed. ``t_s`` NaN (a state never updated) counts as 0; it may be
    (N,), each world's own time.
    """
    t = _scalar(t_s) if is_scalar(t_s) else world_column(np.where(np.isnan(t_s), 0.0, t_s))
    return Tracks(
        track_id=track_id,
        position_m=position_m,
        velocity_m_s=velocity_m_s,
        covariance=covariance,
        age_s=readonly(t - birth_s),
        n_readings=n_readings,
        last_seen_s=last_seen_s,
        direction=direction,
        radius_m=radius_m,
    )


def assumed_radius(track_id: np.ndarray, radius_m: float) -> np.ndarray:
    """(N, T) read-only radius column of a tracker that assumes one radius: ``radius_m`` [m] on
    the occupied slots, NaN on the empty ones."""
    return readonly(np.where(track_id >= 0, float(radius_m), np.nan))


def crossing_direction(
    velocity_m_s: np.ndarray,
    path_dir: np.ndarray,
    min_speed_m_s: float,
    velocity_cov: np.ndarray | None = None,
    n_sigma: float = 0.0,
) -> np.ndarray:
    """Crossing direction of velocities relative to path directions.

    Args:
        velocity_m_s: (N, T, 2) obstacle velocities [m/s].
        path_dir: (N, 2) unit path directions.
        min_speed_m_s: Speeds below this count as static (direction 0) [m/s].
        velocity_cov: Optional (N, T, 2, 2) velocity covariances; with it, the cross-path
            velocity must also exceed ``n_sigma`` of its standard deviation.
        n_sigma: Significance of the cross-path velocity, in standard deviations.

    Returns:
        (N, T) int8: +1 right to left (cross(path_dir, v) > 0), -1 left to right, 0 otherwise
        (NaN velocities, the empty slots, give 0).
    """
    pd = np.asarray(path_dir, dtype=float)[:, None, :]
    # cross(d, v) = n·v with n = (-d_y, d_x), the path's left normal.
    nx, ny = -pd[..., 1], pd[..., 0]
    cross = nx * velocity_m_s[..., 0] + ny * velocity_m_s[..., 1]
    speed = np.hypot(velocity_m_s[..., 0], velocity_m_s[..., 1])
    decided = np.nan_to_num(speed, nan=0.0) >= min_speed_m_s
    if velocity_cov is not None and n_sigma > 0.0:
        var = (
            nx * nx * velocity_cov[..., 0, 0]
            + 2.0 * nx * ny * velocity_cov[..., 0, 1]
            + ny * ny * velocity_cov[..., 1, 1]
        )
        decided &= np.abs(cross) > n_sigma * np.sqrt(np.maximum(np.nan_to_num(var), 0.0))
    return np.where(decided, np.sign(np.nan_to_num(cross)), 0.0).astype(np.int8)
