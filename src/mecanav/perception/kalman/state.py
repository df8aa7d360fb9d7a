"""The Kalman tracker's state: the frozen per-update state, its compact form, the work copy.

:class:`KalmanState` is what an update returns: read-only arrays (successive states share
the ones an update did not change), NaN in the empty slots. :class:`Work` holds the mutable
copies one update works on, with flat views of its arrays; :class:`Compact` the valid tracks
gathered component-major, which the next prediction and the track table read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mecanav.perception.kalman.extent import Extent
from mecanav.perception.tracks import readonly


@dataclass(frozen=True)
class KalmanState:
    """State of the Kalman tracker for N worlds with T track slots (world frame, SI).

    The arrays are read-only: successive states share the arrays an update did not change,
    and :func:`state_tracks` hands them out as they are. Empty slots hold NaN (0 readings).

    Attributes:
        t_s: Time of the latest update [s] (NaN before the first).
        t_pred_s: Time ``x`` and ``P`` refer to [s]. Prediction is lazy: updates without
            readings only advance ``t_s``, and the next readings (or :func:`state_tracks`)
            predict over the whole interval, which for the constant-velocity model is exactly
            the same as predicting tick by tick.
        track_id: (N, T) int64 ids, -1 for an empty slot.
        x: (N, T, 4) state (x, y, vx, vy) [m, m/s].
        P: (N, T, 4, 4) state covariance.
        birth_s: (N, T) birth time [s].
        last_seen_s: (N, T) time of the latest associated detection [s].
        n_readings: (N, T) int64 number of associated detections.
        next_id: (N,) int64 id the next track of each world receives.
        path_dir: (N, 2) unit path direction of the latest update.
        compact: The valid tracks of ``x`` and ``P`` gathered (:class:`Compact`), for
            :func:`state_tracks` and the next update; None to gather them there.
        extent: The tracks' size fit (:class:`mecanav.perception.kalman.extent.Extent`) with
            ``extent = "estimated"``; None before the first update or with "fixed".
    """

    t_s: float
    t_pred_s: float
    track_id: np.ndarray
    x: np.ndarray
    P: np.ndarray
    birth_s: np.ndarray
    last_seen_s: np.ndarray
    n_readings: np.ndarray
    next_id: np.ndarray
    path_dir: np.ndarray
    compact: Compact | None = field(default=None, repr=False, compare=False)
    extent: Extent | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Compact:
    """The valid tracks of a state gathered component-major, for :func:`state_tracks` and the
    prediction of the next update (one contiguous row per component)."""

    flat: np.ndarray
    """(k,) flat slot indices (n T + t) of the valid tracks."""
    rows: np.ndarray
    """(k,) their worlds."""
    x_rows: np.ndarray
    """(4, k) their states, one row per component."""
    P_rows: np.ndarray
    """(16, k) their covariances, row 4 i + j holding entry (i, j)."""

    @classmethod
    def of(cls, track_id: np.ndarray, x: np.ndarray, P: np.ndarray) -> Compact:
        """The compact form of state arrays (N, T), (N, T, 4), (N, T, 4, 4)."""
        flat = np.flatnonzero(track_id >= 0)
        x_rows = np.take(x.reshape(-1, 4), flat, axis=0).T.copy()
        P_rows = np.take(P.reshape(-1, 16), flat, axis=0).T.copy()
        rows = flat // track_id.shape[1]
        return cls(readonly(flat), readonly(rows), readonly(x_rows), readonly(P_rows))


def init_state(n_worlds: int, capacity: int) -> KalmanState:
    """Empty tracker state.

    Args:
        n_worlds: Number of worlds N.
        capacity: Track slots T per world.

    Returns:
        A state without tracks.
    """
    n, t = n_worlds, capacity
    return KalmanState(
        t_s=float("nan"),
        t_pred_s=float("nan"),
        track_id=readonly(np.full((n, t), -1, dtype=np.int64)),
        x=readonly(np.full((n, t, 4), np.nan)),
        P=readonly(np.full((n, t, 4, 4), np.nan)),
        birth_s=readonly(np.full((n, t), np.nan)),
        last_seen_s=readonly(np.full((n, t), np.nan)),
        n_readings=readonly(np.zeros((n, t), dtype=np.int64)),
        next_id=readonly(np.zeros(n, dtype=np.int64)),
        path_dir=readonly(np.tile([1.0, 0.0], (n, 1))),
    )  # compact: derived on first use


def clear_slots(
    track_id: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    birth_s: np.ndarray,
    last_seen_s: np.ndarray,
    n_readings: np.ndarray,
    mask: np.ndarray,
) -> None:
    """Mark the slots where ``mask`` (N, T) is True empty: id -1, NaN values, 0 readings."""
    track_id[mask] = -1
    x[mask] = np.nan
    P[mask] = np.nan
    birth_s[mask] = np.nan
    last_seen_s[mask] = np.nan
    n_readings[mask] = 0


class Work:
    """Mutable copies of a state's arrays used inside one update (never shared)."""

    def __init__(self, state: KalmanState, path_dir: np.ndarray) -> None:
        self.path_dir = path_dir
        self.track_id = state.track_id.copy()
        self.x = state.x.copy()
        self.P = state.P.copy()
        self.birth_s = state.birth_s.copy()
        self.last_seen_s = state.last_seen_s.copy()
        self.n_readings = state.n_readings.copy()
        self.next_id = state.next_id.copy()
        self.capacity = self.track_id.shape[1]
        self.cleared = np.zeros(self.track_id.shape, dtype=bool)
        """Tracks whose silent cones of this update are already accounted for."""
        self.xf = self.x.reshape(-1, 4)
        """Flat view (N T, 4) of ``x``: track (n, t) is row n T + t."""
        self.Pf = self.P.reshape(-1, 4, 4)
        """Flat view (N T, 4, 4) of ``P``."""
        self.P16 = self.P.reshape(-1, 16)
        """Flat view (N T, 16) of ``P``."""

    def delete(self, mask: np.ndarray) -> None:
        """Empty the slots where ``mask`` (N, T) is True."""
        clear_slots(
            self.track_id, self.x, self.P, self.birth_s, self.last_seen_s, self.n_readings, mask
        )

    def gather(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the states and covariances of the tracks at flat indices ``flat``."""
        return np.take(self.xf, flat, axis=0), np.take(self.Pf, flat, axis=0)

    def freeze(self, t_s: float, t_pred_s: float) -> KalmanState:
        """The frozen state holding these arrays, made read-only."""
        return KalmanState(
            t_s=t_s,
            t_pred_s=t_pred_s,
            track_id=readonly(self.track_id),
            x=readonly(self.x),
            P=readonly(self.P),
            birth_s=readonly(self.birth_s),
            last_seen_s=readonly(self.last_seen_s),
            n_readings=readonly(self.n_readings),
            next_id=readonly(self.next_id),
            path_dir=readonly(self.path_dir),
            compact=Compact.of(self.track_id, self.x, self.P),
        )


def position_cov(w: Work, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P_xx, P_xy, P_yy) (k,) each of the tracks at flat indices ``flat``."""
    return w.P16[flat, 0], w.P16[flat, 1], w.P16[flat, 5]
