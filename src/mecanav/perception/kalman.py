"""Constant-velocity Kalman tracker over sonar detections ("kalman", the default method).

Each track carries a state (x, y, vx, vy) in the world frame and its covariance. Between
updates the state follows a constant-velocity model with white-acceleration process noise of
spectral density q: per axis F = [[1, dt], [0, 1]], Q = q [[dt³/3, dt²/2], [dt²/2, dt]].
Prediction is lazy: an update without readings only advances the time, and the next readings
(or :func:`state_tracks`) predict over the whole interval, exactly as tick by tick would.

The echoes of one update, of all sensors and worlds, are processed together in rounds (see
:func:`_assimilate`): each goes to the nearest track of its world within the gate
``gate_chi2``; a track chosen by several sensors' echoes takes them one after another, lowest
sensor first, so overlapping cones that see one obstacle in the same cycle refine the same
track in turn and beams at different angles pin it down in both directions.

Two measurement models (``measurement_model``):

- ``"centre"``: the track is corrected with the detection centre (on the axis at range + R_ob)
  and its cone covariance (σ_b = (fov/2)/√3), and associated by the Mahalanobis distance to
  that centre. A perpendicular crossing then looks almost static: every detection lies on the
  axis whatever the obstacle's true bearing.
- ``"cone"`` (default): the cone model of the sonar itself. A range r says the disc's centre
  lies on a locus (:func:`mecanav.perception.geometry.range_locus`): the arc of radius
  r + R_ob about the apex between the cone's edges, where the range is d - R_ob, continued
  beyond each edge by an arc of radius R_ob about the point at r on the edge ray, where the
  edge ray is the first to hit the disc and the range grows steeply as the centre moves
  outward (so the lateral position is observed there).

  * Association: the distance of the track from that locus over its standard deviation
    across it; where that fails, the prior's Mahalanobis distance to the locus.
  * Update, far from the sensor (``locus_range_m``) or with a prior tight compared with the
    disc: the echo's cone constraint (the disc meets the cone) and an extended Kalman step
    with the range (iterated when ``range_iterations`` > 1).
  * Update near the sensor, where a disc covers the whole cone and may echo with its centre
    up to fov/2 + asin(R_ob/d) off the axis: the posterior is integrated along the locus (the
    prior restricted to it, the range noise across it) and moment-matched; the velocity
    follows by Gaussian conditioning on the position. A linearization at the prior mean
    there can land on the wrong arc and make the track confidently wrong, its velocity
    taking up the position's jumps. The silences of the other sensors fired in the same
    update enter that integration as likelihoods, which often singles out one end of an edge
    arc ("seen by this one, not by that one").
  * Births: the locus' own moments (in closed form far out, by the same integration with
    the silences near the sensor), not a point on the axis.
  * Silence (negative information): a fired sensor without an echo, or with an echo farther
    than a track's predicted range by more than max(5 σ_r, R_ob), says the other tracks'
    discs are outside its cone, unless it missed them (probability ``miss_prob``) or the
    disc is nearer than ``range_min_m``, where the sonar reports nothing. It is imposed by
    truncating the Gaussian along the edge normal (moment matching), the edge softened by
    ``cone_edge_std_m``. With the two forward sensors a few centimetres apart, "seen by one,
    not the other" confines a crossing obstacle to a narrow band at a cone edge, which fixes
    its side and, over time, its speed. This relies on the cone edges being where the sensor
    model puts them; a beam with a soft edge calls for a wider ``cone_edge_std_m``.

An unassociated detection starts a track (velocity 0 with standard deviation
``init_velocity_std_m_s`` across the path and ``init_velocity_along_std_m_s`` along it) unless
a track lies within ``birth_radius_m`` of it. If that track was seen within
``crowd_stale_s`` the detection is dropped, which keeps one just outside the gate from
spawning duplicates; if it has been coasting longer (through the blind sectors between the
cones) it may have drifted off its obstacle, and the detection re-acquires it: its position
covariance widens by a newborn's spread and the detection updates it, so that it keeps its
identity and its velocity. Of two tracks closer than ``merge_radius_m`` the one seen less
recently, then the one with fewer readings, is dropped. A track is deleted when not seen for ``track_timeout_s`` or when
its position standard deviation exceeds ``max_position_std_m``. A track reports a crossing
direction only when its cross-path velocity exceeds ``min_speed_m_s`` and ``direction_sigma``
of its standard deviation.

The state keeps empty slots as NaN, so that :func:`state_tracks` hands out read-only views of
its arrays (or, between readings, the predicted positions and the valid tracks' predicted
covariances) without copies.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy import special

from mecanav.perception.base import (
    PerceptionConfig,
    Tracks,
    normalize_fired,
    register_tracker,
)
from mecanav.perception.geometry import (
    LocusNodes,
    beam_covariance,
    cone_bearing_std,
    cone_edge_offset,
    cone_range,
    range_locus_distance,
    range_locus_moments,
    sensor_frame_components,
)

_EYE4 = np.eye(4)


def _nonzero2(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of a 2-D mask (row-major order), by way of the flat indices (faster)."""
    flat = np.flatnonzero(mask)
    rows = flat // mask.shape[1]
    return rows, flat - rows * mask.shape[1]


def _readonly(a: np.ndarray) -> np.ndarray:
    """``a`` with its writeable flag cleared (states share arrays between updates)."""
    a.flags.writeable = False
    return a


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
        compact: The valid tracks of ``x`` and ``P`` gathered (:class:`_Compact`), for
            :func:`state_tracks` and the next update; None to gather them there.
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
    compact: _Compact | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class _Compact:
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
    def of(cls, track_id: np.ndarray, x: np.ndarray, P: np.ndarray) -> _Compact:
        """The compact form of state arrays (N, T), (N, T, 4), (N, T, 4, 4)."""
        flat = np.flatnonzero(track_id >= 0)
        x_rows = np.take(x.reshape(-1, 4), flat, axis=0).T.copy()
        P_rows = np.take(P.reshape(-1, 16), flat, axis=0).T.copy()
        rows = flat // track_id.shape[1]
        return cls(_readonly(flat), _readonly(rows), _readonly(x_rows), _readonly(P_rows))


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
        track_id=_readonly(np.full((n, t), -1, dtype=np.int64)),
        x=_readonly(np.full((n, t, 4), np.nan)),
        P=_readonly(np.full((n, t, 4, 4), np.nan)),
        birth_s=_readonly(np.full((n, t), np.nan)),
        last_seen_s=_readonly(np.full((n, t), np.nan)),
        n_readings=_readonly(np.zeros((n, t), dtype=np.int64)),
        next_id=_readonly(np.zeros(n, dtype=np.int64)),
        path_dir=_readonly(np.tile([1.0, 0.0], (n, 1))),
    )  # compact: derived on first use


def transition(dt_s: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity transition and white-acceleration noise of the state (x, y, vx, vy).

    Args:
        dt_s: Time step [s].
        q: Acceleration spectral density [m²/s³].

    Returns:
        (F (4, 4), Q (4, 4)).
    """
    F = _EYE4.copy()
    F[0, 2] = F[1, 3] = dt_s
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = q * dt_s**3 / 3.0
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt_s**2 / 2.0
    Q[2, 2] = Q[3, 3] = q * dt_s
    return F, Q


def _clear_slots(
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


class _Work:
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
        _clear_slots(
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
            track_id=_readonly(self.track_id),
            x=_readonly(self.x),
            P=_readonly(self.P),
            birth_s=_readonly(self.birth_s),
            last_seen_s=_readonly(self.last_seen_s),
            n_readings=_readonly(self.n_readings),
            next_id=_readonly(self.next_id),
            path_dir=_readonly(self.path_dir),
            compact=_Compact.of(self.track_id, self.x, self.P),
        )


_COLUMNS = ("x", "y", "heading", "ux", "uy", "range", "range_std", "clear_limit", "var_across")
"""Columns of the per-sensor reading rows (see :class:`_Readings`)."""


@dataclass(frozen=True)
class _Readings:
    """The readings of one update, per fired sensor and as a list of echoes.

    A reading row (see :data:`_COLUMNS`) holds [x, y, heading, ux, uy, range, σ_r,
    clear_limit, var_across]: the sensor pose and unit axis, the range (0 without an echo),
    the assumed range standard deviation, the range within which a silent sensor or a farther
    echo clears a disc (max(5 σ_r, R_ob) short of the echo, else ``range_max_m``), and for
    the "centre" model the across-beam variance of the detection centre.
    """

    cols: np.ndarray
    """(9, S_f, N) reading rows of the S_f sensors fired in some world, column-major: row
    (s, n) is ``cols[:, s, n]``, and each column is contiguous."""
    fired: np.ndarray
    """(S_f, N) bool, True where the sensor fired."""
    t_s: float
    """Time of the readings [s]."""
    sensor: np.ndarray
    """(E,) fired-sensor index (into ``cols``) of each echo; echoes are ordered by sensor, then
    world."""
    world: np.ndarray
    """(E,) world of each echo."""
    g: np.ndarray
    """(E, 9) reading rows of the echoes."""
    radius_m: float
    """Obstacle radius R_ob [m]."""

    @property
    def n_fired(self) -> int:
        """S_f, the number of sensors fired in some world."""
        return self.cols.shape[1]

    def column(self, c: int, sensors: np.ndarray | slice, worlds: np.ndarray) -> np.ndarray:
        """Column c of the rows (sensors, worlds): (k,) for index arrays (k,) each, or
        (S_f, k) for ``sensors`` a slice (all fired sensors) and worlds (k,)."""
        if isinstance(sensors, slice):
            return np.take(self.cols[c, sensors], worlds, axis=1)
        return np.take(self.cols[c].reshape(-1), sensors * self.cols.shape[2] + worlds)

    def rows(self, sensors: np.ndarray, worlds: np.ndarray) -> np.ndarray:
        """(k, 9) C-contiguous reading rows of (sensors, worlds) (k,) each."""
        return _column_rows(self.cols, sensors * self.cols.shape[2] + worlds)

    def centre(self, g: np.ndarray) -> np.ndarray:
        """(k, 2) obstacle centres on the sensor axes at range + R_ob of reading rows g."""
        return g[:, 0:2] + (g[:, 5:6] + self.radius_m) * g[:, 3:5]

    def cov(self, g: np.ndarray) -> np.ndarray:
        """(k, 2, 2) cone covariances of those centres: σ_r along the beam, column 8 across."""
        return beam_covariance(None, g[:, 6] ** 2, g[:, 8], g[:, 3:5])


def _readings(
    r: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    t_s: float,
    cfg: PerceptionConfig,
    layout: Any,
) -> _Readings:
    """Reading rows of the sensors fired in some world, from ranges r (N, S) and fired (N, S).

    One sensor-frame transform in sensor-major order for all sensors. Where there is no echo
    the range is taken as 0; those entries are never read as ranges.
    """
    radius = cfg.obstacle_radius_m
    fired_sn = fired.T
    used = np.flatnonzero(np.any(fired_sn, axis=1))
    r_sn = r.T[used]
    has = np.isfinite(r_sn)
    r0 = np.where(has, r_sn, 0.0)
    cols = np.empty((len(_COLUMNS), *r0.shape))
    for c, a in zip((0, 1, 3, 4), sensor_frame_components(layout, pose), strict=True):
        np.take(a, used, axis=0, out=cols[c])
    cols[5] = r0
    pointing = np.asarray(layout.pointing_angle_rad)[used]
    cols[2] = pose[:, 2] + pointing[:, None]
    std = cfg.range_std(r0)
    cols[6] = std
    # A farther echo clears a track only beyond a margin that range noise does not bridge.
    margin = np.maximum(5.0 * std, radius)
    cols[7] = np.where(has, r0 - margin, cfg.range_max_m)
    centre_model = cfg.measurement_model == "centre"
    cols[8] = ((r0 + radius) * cone_bearing_std(cfg.fov_rad)) ** 2 if centre_model else 0.0
    sensor, world = _nonzero2(has)
    return _Readings(
        cols=cols,
        fired=fired_sn[used],
        t_s=t_s,
        sensor=sensor,
        world=world,
        g=_column_rows(cols, sensor * r0.shape[1] + world),
        radius_m=radius,
    )


def _column_rows(cols: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """(k, C) C-contiguous rows at flat indices ``flat`` of column-major arrays cols (C, ...)."""
    return np.ascontiguousarray(np.take(cols.reshape(cols.shape[0], -1), flat, axis=1).T)


def predict(x: np.ndarray, P: np.ndarray, dt_s: float, q: float) -> None:
    """Propagate states and covariances with the constant-velocity model, in place.

    With P = [[A, B], [Bᵀ, C]] (position, velocity blocks), F P Fᵀ + Q is
    [[A + dt (Bᵀ + B₁) + q dt³/3, B₁ + q dt²/2], [., C + q dt]] with B₁ = B + dt C. For
    C-contiguous arrays the ten distinct entries are formed column by column on the flat
    (M, 16) view (long strided loops instead of many 4-element ones), else block-wise.

    Args:
        x: (..., 4) states (x, y, vx, vy), modified.
        P: (..., 4, 4) covariances, modified.
        dt_s: Time step [s]; nothing happens unless it is > 0.
        q: Acceleration spectral density [m²/s³].
    """
    if not dt_s > 0.0:
        return
    if not (x.flags.c_contiguous and P.flags.c_contiguous):
        _, Q = transition(dt_s, q)
        x[..., :2] += dt_s * x[..., 2:]
        P[..., :2, :] += dt_s * P[..., 2:, :]
        P[..., :, :2] += dt_s * P[..., :, 2:]
        P += Q
        return
    xf, Pf = x.reshape(-1, 4), P.reshape(-1, 16)
    x_rows, P_rows = _predict_rows(xf.T, Pf.T, dt_s, q)
    xf[...] = x_rows.T
    Pf[...] = P_rows.T


_B_ROWS = np.array([2, 3, 6, 7])
"""Rows (4 i + 2 + j) of the position-velocity block B, entries (0, 0), (0, 1), (1, 0), (1, 1)."""
_C_ROWS = np.array([10, 11, 14, 15])
"""Rows of the velocity block C, in the same order."""
_A_ROWS = np.array([0, 1, 5])
"""Rows of the distinct entries (0, 0), (0, 1), (1, 1) of the position block A."""
_BT_ROWS = np.array([2, 6, 7])
"""Rows of (Bᵀ)[i, j] = entry (j, 2 + i) for those entries of A."""
_B1_OF_A = np.array([0, 1, 3])
"""Those entries among the four of B₁."""


def _predict_rows(
    x_rows: np.ndarray, P_rows: np.ndarray, dt_s: float, q: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`predict` of k states and covariances given component-major, as new arrays.

    Args:
        x_rows: (4, k) states, one row per component.
        P_rows: (16, k) covariances, row 4 i + j holding entry (i, j).
        dt_s: Time step [s], > 0.
        q: Acceleration spectral density [m²/s³].

    Returns:
        (4, k) and (16, k) C-contiguous predictions. Every entry is formed as in the block
        formula of :func:`predict`, one operation per row group on long contiguous rows.
    """
    x_new = np.empty((4, x_rows.shape[1]))
    np.multiply(x_rows[2:], dt_s, out=x_new[:2])
    np.add(x_rows[:2], x_new[:2], out=x_new[:2])
    x_new[2:] = x_rows[2:]
    return x_new, _predict_cov_rows(P_rows, dt_s, q)


def _predict_cov_rows(P_rows: np.ndarray, dt_s: float, q: float) -> np.ndarray:
    """The covariance part of :func:`_predict_rows`: (16, k) from (16, k)."""
    out = np.empty((16, P_rows.shape[1]))
    b1 = np.take(P_rows, _B_ROWS, axis=0)  # B₁ = B + dt C
    dc = np.take(P_rows, _C_ROWS, axis=0)
    dc *= dt_s
    b1 += dc
    a = np.take(P_rows, _BT_ROWS, axis=0)  # A + dt (Bᵀ + B₁) (+ q dt³/3 on the diagonal)
    a += np.take(b1, _B1_OF_A, axis=0)
    a *= dt_s
    np.add(np.take(P_rows, _A_ROWS, axis=0), a, out=a)
    a[0] += q * dt_s**3 / 3.0
    a[2] += q * dt_s**3 / 3.0
    out[0], out[1], out[4], out[5] = a[0], a[1], a[1], a[2]
    b1[0] += q * dt_s**2 / 2.0  # B₁ (+ q dt²/2 on the diagonal), and its transpose
    b1[3] += q * dt_s**2 / 2.0
    out[2:4], out[6:8] = b1[0:2], b1[2:4]
    out[8], out[12], out[9], out[13] = b1[0], b1[1], b1[2], b1[3]
    out[10:12], out[14:16] = P_rows[10:12], P_rows[14:16]  # C (+ q dt on the diagonal)
    out[10] += q * dt_s
    out[15] += q * dt_s
    return out


def _predict_valid(w: _Work, compact: _Compact | None, dt_s: float, q: float) -> None:
    """:func:`predict` the valid tracks of ``w`` in place; empty slots hold NaN as they are.

    ``compact``, the gathered valid tracks of the state ``w`` copies (None to gather them),
    spares the gather.
    """
    if not dt_s > 0.0:
        return
    if compact is None:
        flat = np.flatnonzero(w.track_id >= 0)
        x_rows, P_rows = np.take(w.xf, flat, axis=0).T, np.take(w.P16, flat, axis=0).T
    else:
        flat, x_rows, P_rows = compact.flat, compact.x_rows, compact.P_rows
    if flat.size == 0:
        return
    x_new, P_new = _predict_rows(x_rows, P_rows, dt_s, q)
    w.xf[flat] = x_new.T
    w.P16[flat] = P_new.T


def _quad2(g: np.ndarray, P: np.ndarray) -> np.ndarray:
    """gᵀ P g for position vectors g (..., 2) and the position block of P (..., 4, 4)."""
    g0, g1 = g[..., 0], g[..., 1]
    return g0 * g0 * P[..., 0, 0] + 2.0 * g0 * g1 * P[..., 0, 1] + g1 * g1 * P[..., 1, 1]


def _centre_distance2(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(k,) squared Mahalanobis distance of tracks (x, P) to detection centres z (cov R)."""
    dx, dy = z[:, 0] - x[:, 0], z[:, 1] - x[:, 1]
    a, b, d = P[:, 0, 0] + R[:, 0, 0], P[:, 0, 1] + R[:, 0, 1], P[:, 1, 1] + R[:, 1, 1]
    return (d * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / (a * d - b * b)


def _cone_distance2(
    x: np.ndarray,
    cov: tuple[np.ndarray, np.ndarray, np.ndarray],
    g: np.ndarray,
    cfg: PerceptionConfig,
    second_look: bool = False,
) -> np.ndarray:
    """(k,) squared normalized distance of tracks to the echoes of reading rows g.

    The tracks are given by their states x (k, >= 2) (only the position is read) and the
    entries (P_xx, P_xy, P_yy) (k,) each of their position covariances. The distance of the
    track's centre from the locus of centres that echo at r
    (:func:`mecanav.perception.geometry.range_locus_distance`) over its standard deviation
    along the locus' normal there, range noise included: inside the cone the range innovation
    of d - R_ob over its standard deviation. With ``second_look``, where that exceeds
    ``gate_chi2`` although the locus comes within reach of the prior (distance² /
    (λ_max + σ_r²) within the gate, λ_max the largest variance of the position), the smallest
    Mahalanobis distance of the locus' nodes is taken instead: a prior elongated across the
    beam may meet the locus far from its Euclidean-nearest point, on an edge arc.
    """
    radius = cfg.obstacle_radius_m
    along, across = _to_echo_frame(g, x)
    ux, uy, r, var_r = g[:, 3], g[:, 4], g[:, 5], g[:, 6] ** 2
    dist, n_a, n_c = range_locus_distance(along, across, r, radius, cfg.fov_rad)
    a, b, d = cov
    # wx, wy = n_a ux - n_c uy, n_a uy + n_c ux; var_n = wx² a + 2 wx wy b + wy² d.
    wx = n_a * ux
    wx -= n_c * uy
    wy = np.multiply(n_a, uy, out=n_a)
    wy += np.multiply(n_c, ux, out=n_c)
    var_n = wx * wx
    var_n *= a
    t = np.multiply(2.0, wx, out=wx)
    t *= wy
    t *= b
    var_n += t
    wy *= wy
    wy *= d
    var_n += wy
    var_n += var_r
    d2 = dist * dist
    d2 /= var_n
    if not second_look:
        return d2
    lam_max = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    retry = np.flatnonzero((d2 > cfg.gate_chi2) & (dist**2 <= cfg.gate_chi2 * (lam_max + var_r)))
    if retry.size:
        P_s = _rotate_abd(a[retry], b[retry], d[retry], ux[retry], uy[retry], inverse=True)
        P_s[:, 0, 0] += var_r[retry]
        P_s[:, 1, 1] += var_r[retry]
        lam = _precision(P_s)
        pa, pc = _locus_nodes(cfg).points(r[retry], radius)
        dx, dy = pa - along[retry, None], pc - across[retry, None]
        m2 = lam[:, 0:1] * dx * dx + 2.0 * lam[:, 1:2] * dx * dy + lam[:, 2:3] * dy * dy
        d2[retry] = np.minimum(d2[retry], np.min(m2, axis=1))
    return d2


_PAIR_BLOCK = 8192
"""Echo-track pairs :func:`_associate` measures at a time (bounds its temporaries)."""


def _position_cov(w: _Work, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P_xx, P_xy, P_yy) (k,) each of the tracks at flat indices ``flat``."""
    return w.P16[flat, 0], w.P16[flat, 1], w.P16[flat, 5]


def _associate(
    w: _Work, rd: _Readings, echoes: np.ndarray, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest track in its world for each echo of ``echoes`` (k,), by the model's distance.

    "cone": :func:`_cone_distance2`, its second look only for echoes that no track passed at
    first; the pairs are measured in blocks of :data:`_PAIR_BLOCK`.

    Returns:
        (slot (k,) int, associated (k,) bool): the chosen slot and whether it lies in the gate.
    """
    if echoes.size == 0:
        return echoes.copy(), np.zeros(0, dtype=bool)
    worlds = rd.world[echoes]
    cap, n_e = w.capacity, echoes.size
    i, t = _nonzero2(np.take(w.track_id, worlds, axis=0) >= 0)
    flat = worlds[i] * cap + t
    cone = cfg.measurement_model == "cone"
    # Distances slot-major (T, k): the reductions over the slots run along whole rows.
    d2 = np.full((cap, n_e), np.inf)
    if flat.size:
        pair_echo = echoes[i]
        d2f, pair = d2.reshape(-1), t * n_e + i
        if cone:
            for lo in range(0, flat.size, _PAIR_BLOCK):
                b = slice(lo, lo + _PAIR_BLOCK)
                fb = flat[b]
                d2f[pair[b]] = _cone_distance2(
                    np.take(w.xf, fb, axis=0),
                    _position_cov(w, fb),
                    np.take(rd.g, pair_echo[b], axis=0),
                    cfg,
                )
            missed = np.min(d2, axis=0) > cfg.gate_chi2
            again = np.flatnonzero(missed[i])
            if again.size:
                fa = flat[again]
                d2f[pair[again]] = _cone_distance2(
                    np.take(w.xf, fa, axis=0),
                    _position_cov(w, fa),
                    np.take(rd.g, pair_echo[again], axis=0),
                    cfg,
                    second_look=True,
                )
        else:
            x, P = w.gather(flat)
            g = np.take(rd.g, pair_echo, axis=0)
            d2f[pair] = _centre_distance2(x, P, rd.centre(g), rd.cov(g))
    slot = np.argmin(d2, axis=0)
    return slot, np.take(d2.reshape(-1), slot * n_e + np.arange(n_e)) <= cfg.gate_chi2


def _correct_position(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of k states with a direct position measurement z (k, 2), cov R.

    H = [I 0]: S = P_pos + R, K = P[:, :2] S⁻¹ (4 x 2), x' = x + K (z - pos),
    P' = P - K P[:2, :], symmetrized.

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        z: (k, 2) measured positions.
        R: (k, 2, 2) measurement covariances.
    """
    a, b, d = P[:, 0, 0] + R[:, 0, 0], P[:, 0, 1] + R[:, 0, 1], P[:, 1, 1] + R[:, 1, 1]
    det = a * d - b * b
    S_inv = np.stack([np.stack([d, -b], -1), np.stack([-b, a], -1)], -2) / det[:, None, None]
    PH = P[:, :, :2]
    K = PH @ S_inv
    x_new = x + (K @ (z - x[:, :2])[:, :, None])[:, :, 0]
    P_new = P - K @ np.swapaxes(PH, 1, 2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, 1, 2))


def _correct_scalar(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, innov: np.ndarray, var: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of k states with one scalar measurement of the position each.

    The measurement's Jacobian is (g, 0, 0): Ph = P h = g0 P[:, 0] + g1 P[:, 1],
    s = hᵀ P h + var, x' = x + Ph innov / s and P' = P - Ph Phᵀ / s (symmetric by
    construction; equal to the Joseph form for the optimal gain).

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        g: (k, 2) gradients of the measurement w.r.t. the position.
        innov: (k,) innovations z - h(x).
        var: (k,) measurement variances.
    """
    # Component-major (one contiguous row per entry), without short broadcast loops; the states
    # come back as a transposed view.
    k = x.shape[0]
    P_rows = np.ascontiguousarray(P.reshape(k, 16).T)
    g0, g1 = g[:, 0], g[:, 1]
    Ph = g0 * np.take(P_rows, _COL0, axis=0)
    Ph += g1 * np.take(P_rows, _COL1, axis=0)
    s = g0 * Ph[0] + g1 * Ph[1] + var
    x_new = np.ascontiguousarray(x.T) + Ph * (innov / s)
    q = Ph / s
    P_rows -= np.take(Ph, _OUTER_I, axis=0) * np.take(q, _OUTER_J, axis=0)
    return x_new.T, P_rows.T.reshape(k, 4, 4)


_COL0, _COL1 = np.array([0, 4, 8, 12]), np.array([1, 5, 9, 13])
"""Rows of the entries (i, 0) and (i, 1) of covariances stored component-major (16, k)."""
_OUTER_I, _OUTER_J = np.repeat(np.arange(4), 4), np.tile(np.arange(4), 4)
"""Factors (i, j) of entry 4 i + j of an outer product of two 4-vectors."""


_TRUNCATE_MIN_ALPHA = -3.0
"""Below this α = (bound - value)/s_w the constraint holds with probability > 0.9987 and the
truncation (mean shift λ < 0.0044 s_w) is skipped. About a third of the (sensor, track) pairs
of a crowded scene lie between -4 and -3, where the truncation changes next to nothing."""


def _truncate_moments(
    s2: np.ndarray, value: np.ndarray, bound: float, bound_std: float, miss_prob: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Equivalent scalar measurement (innovation, variance) of a soft constraint value >= bound.

    With m = value, s² its variance and a soft bound b ~ N(bound, bound_std²), the difference
    w = value - b ~ N(m - bound, s_w²), s_w² = s² + bound_std². The likelihood is 1 where
    w >= 0 and ``miss_prob`` where w < 0 (a constraint that fails with that probability, e.g.
    an echo the sensor missed). The posterior of w is a mixture of the two truncated normals,
    with mean shifts +s_w λ₊ and -s_w λ₋, variances s_w² (1 + α λ₊ - λ₊²) and
    s_w² (1 - α λ₋ - λ₋²), α = (bound - m)/s_w, λ₊ = φ(α)/(1 - Φ(α)), λ₋ = φ(α)/Φ(α) (Simon
    and Simon, "Constrained Kalman filtering via density function truncation", 2010), and
    weights proportional to 1 - Φ(α) and miss_prob Φ(α); it is matched by its first two
    moments. The value follows with the regression factor s²/s_w², and a Kalman correction
    with the returned innovation and variance moves it to exactly those moments (a variance
    that would grow is kept instead).
    """
    sw2 = s2 + bound_std**2
    sw = np.sqrt(sw2)
    alpha = (bound - value) / sw
    z = alpha / math.sqrt(2.0)
    lam_out = math.sqrt(2.0 / math.pi) / special.erfcx(z)
    mean_w, var_w = lam_out, 1.0 + alpha * lam_out - lam_out**2  # in units of s_w around m
    if miss_prob > 0.0:
        q_out, q_in = 0.5 * special.erfc(z), 0.5 * special.erfc(-z)
        w_out = q_out / np.maximum(q_out + miss_prob * q_in, 1e-300)
        lam_in = math.sqrt(2.0 / math.pi) / special.erfcx(-z)
        var_in = 1.0 - alpha * lam_in - lam_in**2
        mean_w = w_out * lam_out - (1.0 - w_out) * lam_in
        second = w_out * (var_w + lam_out**2) + (1.0 - w_out) * (var_in + lam_in**2)
        var_w = second - mean_w**2
    gain = s2 / sw2
    keep = np.clip(1.0 - gain * (1.0 - var_w), 1e-6, 1.0 - 1e-9)
    var = s2 * keep / (1.0 - keep)
    return gain * sw * mean_w * (s2 + var) / s2, var


def _update_range(
    x: np.ndarray,
    P: np.ndarray,
    pose: np.ndarray,
    axis: np.ndarray,
    r: np.ndarray,
    var: np.ndarray,
    cfg: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Iterated extended Kalman correction with cone-model ranges r (k,) of variance var (k,).

    Gauss-Newton iterates x_i: the range is re-linearized at x_i and the correction is
    applied to the prior x with the innovation r - h(x_i) - H (x - x_i).

    Args:
        x: (k, 4) prior states.
        P: (k, 4, 4) prior covariances.
        pose: (k, 3) sensor poses.
        axis: (k, 2) unit sensor axes.
        r: (k,) ranges [m].
        var: (k,) range variances [m²].
        cfg: Settings (``range_iterations``, obstacle radius, cone angle).

    Returns:
        (states, covariances, ok): ``ok`` False where the predicted range is undefined at the
        last iterate; those rows keep the prior covariance.
    """
    x_i, P_i, ok = x, P, np.ones(x.shape[0], dtype=bool)
    for _ in range(cfg.range_iterations):
        h, grad = cone_range(pose, x_i[:, :2], cfg.obstacle_radius_m, cfg.fov_rad, axis=axis)
        ok = np.isfinite(h)
        g = np.nan_to_num(grad)
        innov = r - np.nan_to_num(h) - np.sum(g * (x[:, :2] - x_i[:, :2]), axis=1)
        x_new, P_i = _correct_scalar(x, P, g, np.where(ok, innov, 0.0), var)
        x_i = np.where(ok[:, None], x_new, x_i)
    return x_i, np.where(ok[:, None, None], P_i, P), ok


_LOCUS_NODES = (6, 7)
"""Quadrature nodes of :func:`_locus_moments`: on the inside arc, on each edge arc."""


_LINEAR_SPREAD_FRAC = 0.3
"""Near the sensor a prior whose position spread (root of the covariance's trace) is below
this fraction of R_ob takes the linearized range step: over it the range is nearly linear.
Larger values save work but let confident, wrong tracks linearize on the wrong arc."""
_FOLD_SPREAD_FRAC = 0.3
"""Priors at least this wide (in R_ob) take the other sensors' silences into the locus
integration; tighter ones take them as truncations afterwards, which is then as good."""


def _rotate_cov(C: np.ndarray, ux: np.ndarray, uy: np.ndarray, inverse: bool) -> np.ndarray:
    """Rot C Rotᵀ for Rot = [[ux, -uy], [uy, ux]] (sensor to world), or Rotᵀ C Rot if inverse."""
    return _rotate_abd(C[:, 0, 0], C[:, 0, 1], C[:, 1, 1], ux, uy, inverse)


def _rotate_abd(
    a: np.ndarray, b: np.ndarray, d: np.ndarray, ux: np.ndarray, uy: np.ndarray, inverse: bool
) -> np.ndarray:
    """:func:`_rotate_cov` of C = [[a, b], [b, d]] given by its entries (k,) each."""
    s = -uy if inverse else uy
    out = np.empty((a.shape[0], 2, 2))
    out[:, 0, 0] = ux * ux * a - 2.0 * ux * s * b + s * s * d
    out[:, 1, 1] = s * s * a + 2.0 * ux * s * b + ux * ux * d
    out[:, 0, 1] = out[:, 1, 0] = ux * s * (a - d) + (ux * ux - s * s) * b
    return out


def _to_echo_frame(g: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, across): positions (k, 2) in the frames of the sensors of reading rows g (k, 9)."""
    ux, uy = g[:, 3], g[:, 4]
    rx, ry = pos[:, 0] - g[:, 0], pos[:, 1] - g[:, 1]
    return rx * ux + ry * uy, ry * ux - rx * uy


def _from_echo_frame(
    g: np.ndarray, mean_s: np.ndarray, cov_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World mean (k, 2) and covariance (k, 2, 2) from the frames of reading rows g (k, 9)."""
    ux, uy = g[:, 3], g[:, 4]
    mean = np.empty_like(mean_s)
    mean[:, 0] = g[:, 0] + mean_s[:, 0] * ux - mean_s[:, 1] * uy
    mean[:, 1] = g[:, 1] + mean_s[:, 0] * uy + mean_s[:, 1] * ux
    return mean, _rotate_cov(cov_s, ux, uy, inverse=False)


def _locus_nodes(cfg: PerceptionConfig) -> LocusNodes:
    """The quadrature nodes of :data:`_LOCUS_NODES` for the settings' disc and cone."""
    key = (*_LOCUS_NODES, cfg.obstacle_radius_m, cfg.fov_rad)
    nodes = _NODE_CACHE.get(key)
    if nodes is None:
        nodes = _NODE_CACHE[key] = LocusNodes.make(*key)
    return nodes


_NODE_CACHE: dict[tuple[int, int, float, float], LocusNodes] = {}


def _node_products(cfg: PerceptionConfig) -> tuple[np.ndarray, ...]:
    """Products of the nodes' directions used by :func:`_locus_moments`: u_a², 2 u_a u_c, u_c²,
    u_a u_c and cos² φ, (m,) each."""
    key = (*_LOCUS_NODES, cfg.obstacle_radius_m, cfg.fov_rad)
    out = _PRODUCT_CACHE.get(key)
    if out is None:
        nodes = _locus_nodes(cfg)
        u_a, u_c = nodes.u_along, nodes.u_across
        out = _PRODUCT_CACHE[key] = (
            u_a * u_a,
            2.0 * u_a * u_c,
            u_c * u_c,
            u_a * u_c,
            nodes.cos_phi**2,
        )
    return out


_PRODUCT_CACHE: dict[tuple[int, int, float, float], tuple[np.ndarray, ...]] = {}


def _locus_moments(
    r: np.ndarray,
    r_std: np.ndarray,
    prior_mean: np.ndarray,
    precision: np.ndarray,
    cfg: PerceptionConfig,
    silent: _Silences | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and covariance of a disc centre after one echo, in the sensor frame.

    The range r places the centre near the locus of
    :func:`mecanav.perception.geometry.range_locus`: a point at offset n along the locus'
    normal u (the range gradient, of norm 1/cos φ) has range r + n / cos φ, so the likelihood
    is a band N(n; 0, σ_n²) with σ_n = σ_r cos φ. With the Gaussian prior N(μ, Λ⁻¹) the
    posterior is integrated numerically along the locus, over the nodes c_j of
    :class:`mecanav.perception.geometry.LocusNodes` (arc elements ds_j), and analytically
    across it: on the normal line of a node the prior is Gaussian in n with precision
    a = uᵀΛu and linear term b = uᵀΛ(c_j - μ), so the band leaves N(n*, 1/π) with
    π = a + 1/σ_n², n* = -b/π, and the node the weight
    ds_j cos φ exp(-q_j/2 + b²/(2π)) / sqrt(π σ_n²), q_j = (c_j - μ)ᵀΛ(c_j - μ). A tight prior
    is thus pulled toward the locus only as far as the range noise allows, a wide one onto
    it; Λ = 0 (no prior) spreads the centre over the whole locus. The silent cones of other
    sensors (``silent``) multiply each node's weight by the probability of their silence
    there (:func:`_silence_likelihood`). The covariance also holds the nodes' spacing
    (ds²/12 along the locus).

    Args:
        r: (k,) ranges [m].
        r_std: (k,) range standard deviations [m].
        prior_mean: (k, 2) prior centre (along, across) [m].
        precision: (k, 3) prior precision Λ in the sensor frame as (Λ_aa, Λ_ac, Λ_cc) [1/m²].
        cfg: Settings (obstacle radius, cone angle, silence model).
        silent: Optional silent cones of other sensors, for these rows.

    Returns:
        (mean (k, 2), covariance (k, 2, 2)).
    """
    # In place where the operands allow it (k x m arrays); the arithmetic is that of the
    # formulas above, term by term.
    radius = cfg.obstacle_radius_m
    nodes, (uaa, uac2, ucc, uac, cos2) = _locus_nodes(cfg), _node_products(cfg)
    along, across = nodes.points(r, radius)
    u_a, u_c, cos_phi = nodes.u_along, nodes.u_across, nodes.cos_phi
    ds = (r + radius)[:, None] * nodes.ds_rho + nodes.ds_0
    la, lb, ld = precision[:, 0:1], precision[:, 1:2], precision[:, 2:3]
    dx, dy = along - prior_mean[:, 0:1], across - prior_mean[:, 1:2]
    gx = la * dx  # Λ (c - μ)
    gx += lb * dy
    gy = lb * dx
    gy += ld * dy
    var_n = r_std[:, None] ** 2 * cos2
    np.maximum(var_n, 1e-18, out=var_n)
    prec = la * uaa
    prec += lb * uac2
    prec += ld * ucc
    prec += 1.0 / var_n
    b = u_a * gx
    b += u_c * gy
    expo = b * b
    expo /= prec
    dx *= gx
    dy *= gy
    dx += dy
    expo -= dx
    expo -= np.max(expo, axis=1, keepdims=True)
    expo *= 0.5
    w = np.exp(expo, out=expo)
    scale = cos_phi * ds
    var_n *= prec
    scale /= np.sqrt(var_n, out=var_n)
    w *= scale
    if silent is not None:
        w *= _silence_likelihood(silent, along, across, cfg)
    w /= np.maximum(np.sum(w, axis=1, keepdims=True), 1e-300)
    shift = np.negative(b, out=b)
    shift /= prec
    along += np.multiply(shift, u_a, out=dx)
    across += np.multiply(shift, u_c, out=shift)
    mean_a, mean_c = np.sum(w * along, axis=1), np.sum(w * across, axis=1)
    da, dc = np.subtract(along, mean_a[:, None], out=along), across - mean_c[:, None]
    # Spread across the locus (1/π along u) and along it (node spacing, along u⊥).
    k_u = np.divide(1.0, prec, out=prec)
    k_t = np.multiply(ds, ds, out=ds)
    k_t /= 12.0
    cov = np.empty((r.size, 2, 2))
    t = da * da
    t += k_u * uaa
    t += k_t * ucc
    t *= w
    cov[:, 0, 0] = np.sum(t, axis=1)
    np.multiply(dc, dc, out=t)
    t += k_u * ucc
    t += k_t * uaa
    t *= w
    cov[:, 1, 1] = np.sum(t, axis=1)
    np.multiply(da, dc, out=t)
    k_u -= k_t
    k_u *= uac
    t += k_u
    t *= w
    cov[:, 0, 1] = cov[:, 1, 0] = np.sum(t, axis=1)
    return np.stack([mean_a, mean_c], axis=1), cov


@dataclass(frozen=True)
class _Silences:
    """Silent cones of other sensors near some locus rows, in each row's sensor frame.

    For k rows and S' other sensors: ``apex`` (k, S', 2) and ``axis`` (k, S', 2) of each other
    sensor in the frame of the row's echoing sensor, ``limit`` (k, S') the range within which
    its silence clears a disc, and ``active`` (k, S') bool, where it fired and its cone comes
    near the row's prior.
    """

    apex: np.ndarray
    axis: np.ndarray
    limit: np.ndarray
    active: np.ndarray


def _silence_likelihood(
    silent: _Silences, along: np.ndarray, across: np.ndarray, cfg: PerceptionConfig
) -> np.ndarray:
    """(k, m) probability that the other sensors stay silent for discs at the nodes (k, m).

    A disc in front of a sensor, beyond ``range_min_m`` and nearer than its clear limit,
    meets its cone with probability Φ((R_ob - o) / ``cone_edge_std_m``), o the offset from the
    cone's edge line (:func:`mecanav.perception.geometry.cone_edge_offset`), Φ taken as the
    logistic 1 / (1 + exp(-1.702 z)) (within 0.01 of the normal distribution); a disc that
    meets it stays silent with probability ``miss_prob``. Evaluated for the active (row,
    sensor) pairs only and multiplied up per row.
    """
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    out = np.ones(along.shape)
    pi, pj = _nonzero2(silent.active)
    if pi.size == 0:
        return out
    apex, axis = silent.apex[pi, pj], silent.axis[pi, pj]
    rx = np.take(along, pi, axis=0) - apex[:, 0:1]
    ry = np.take(across, pi, axis=0) - apex[:, 1:2]
    ux, uy = axis[:, 0:1], axis[:, 1:2]
    s_along = rx * ux + ry * uy
    offset = np.abs(ry * ux - rx * uy) * math.cos(half) - s_along * math.sin(half)
    d2 = rx * rx + ry * ry
    near = np.maximum(silent.limit[pi, pj] + radius, 0.0)[:, None]
    seen = (s_along > 0.0) & (d2 > (radius + cfg.range_min_m) ** 2) & (d2 < near * near)
    meet = 1.0 / (1.0 + np.exp((1.702 / cfg.cone_edge_std_m) * (offset - radius)))
    factor = 1.0 - (1.0 - cfg.miss_prob) * (meet * seen)
    # Pairs come row by row: multiply each row's factors together.
    first = np.empty(pi.size, dtype=bool)
    first[0] = True
    np.not_equal(pi[1:], pi[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    out[pi[starts]] = np.multiply.reduceat(factor, starts, axis=0)
    return out


def _silences(
    rd: _Readings,
    echoes: np.ndarray,
    mean_s: np.ndarray,
    spread_m: np.ndarray,
    fold: np.ndarray,
    cfg: PerceptionConfig,
) -> _Silences | None:
    """The other fired sensors whose silence may matter on the loci of ``echoes`` (k,).

    Only for the echoes where ``fold`` (k,). The edge offset, the coordinate along the axis
    and the distance of another sensor change by at most the distance moved, so a cone
    cannot matter if its tests (:func:`_silence_likelihood`) fail by more than the reach at
    two points: the middle of the locus (r + R_ob on the axis), every locus point lying within
    D = sqrt(r² + ρ² - 2 r ρ cos(fov/2)) + R_ob of it (ρ = r + R_ob); and the prior mean
    (sensor frame, ``mean_s`` (k, 2)), every node of weight above e^-12 lying within
    sqrt(24) ``spread_m`` (k,) of it (``spread_m`` inf without a prior). The soft edge counts
    up to 5 ``cone_edge_std_m`` beyond R_ob.
    """
    if rd.n_fired < 2:
        return None
    worlds = rd.world[echoes]
    gx, gy, gux, guy, limit = (rd.column(c, slice(None), worlds) for c in (0, 1, 3, 4, 7))
    own = np.take(rd.g, echoes, axis=0)
    ux, uy = own[:, 3], own[:, 4]
    # Other apexes and axes (S_f, k) in the echo's sensor frame.
    rx, ry = gx - own[:, 0], gy - own[:, 1]
    apex_a, apex_c = rx * ux + ry * uy, ry * ux - rx * uy
    axis_a, axis_c = gux * ux + guy * uy, guy * ux - gux * uy
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    r = own[:, 5]
    rho = r + radius
    locus_reach = np.sqrt(np.maximum(r * r + rho * rho - 2.0 * r * rho * math.cos(half), 0.0))
    others = np.arange(rd.n_fired)[:, None] != rd.sensor[echoes]
    active = np.take(rd.fired, worlds, axis=1) & others
    for centre, reach in (
        (np.stack([rho, np.zeros_like(r)], axis=1), locus_reach + radius),
        (mean_s, math.sqrt(24.0) * spread_m),
    ):
        dx, dy = centre[:, 0] - apex_a, centre[:, 1] - apex_c
        s_along = dx * axis_a + dy * axis_c
        offset = np.abs(dy * axis_a - dx * axis_c) * math.cos(half)
        offset -= s_along * math.sin(half)
        dist = np.sqrt(dx * dx + dy * dy)
        active &= (
            (offset - reach < radius + 5.0 * cfg.cone_edge_std_m)
            & (s_along + reach > 0.0)
            & (dist - reach - radius < limit)
            & (dist + reach > radius + cfg.range_min_m)
        )
    active &= fold
    if not np.any(active):
        return None
    apex = np.stack([apex_a.T, apex_c.T], axis=-1)
    axis = np.stack([axis_a.T, axis_c.T], axis=-1)
    return _Silences(apex, axis, limit.T, np.swapaxes(active, 0, 1))


def _condition_on_position(
    x: np.ndarray, P: np.ndarray, mean: np.ndarray, cov: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """States whose position moments become (mean, cov), the rest following the Gaussian prior.

    For a likelihood of the position alone the posterior of the other components given the
    position is the prior's conditional: with J = P[:, :2] P_pp⁻¹ (4 x 2), x' = x + J (m - x_p)
    and P' = P + J (C - P_pp) Jᵀ, which keeps P' positive semi-definite.

    Args:
        x: (k, 4) prior states.
        P: (k, 4, 4) prior covariances.
        mean: (k, 2) posterior position means [m].
        cov: (k, 2, 2) posterior position covariances [m²].
    """
    a, b, d = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
    inv_det = 1.0 / (a * d - b * b)
    inv = np.empty((x.shape[0], 2, 2))
    inv[:, 0, 0], inv[:, 1, 1] = d * inv_det, a * inv_det
    inv[:, 0, 1] = inv[:, 1, 0] = -b * inv_det
    J = P[:, :, :2] @ inv
    x_new = x + np.einsum("kij,kj->ki", J, mean - x[:, :2])
    P_new = P + J @ (cov - P[:, :2, :2]) @ np.swapaxes(J, 1, 2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, 1, 2))


def _precision(C: np.ndarray) -> np.ndarray:
    """(k, 3) inverse of symmetric 2 x 2 matrices C (k, 2, 2) as (a, b, d) of [[a, b], [b, d]]."""
    a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
    inv_det = 1.0 / np.maximum(a * d - b * b, 1e-30)
    return np.stack([d * inv_det, -b * inv_det, a * inv_det], axis=1)


def _linear_range_step(
    x: np.ndarray, P: np.ndarray, g: np.ndarray, cfg: PerceptionConfig
) -> np.ndarray:
    """Echo constraint and extended Kalman range step for states (k,) and reading rows g, in place.

    First the echo's cone constraint (the disc meets the cone: edge offset <= R_ob, softened
    by ``cone_edge_std_m``), imposed by truncation where it is not satisfied by far (tested
    first with the trace of the position covariance, which bounds the variance along any
    direction); then the range r through the cone model, Gauss-Newton iterated when
    ``range_iterations`` > 1: d - R_ob with the radial gradient for centres inside the cone,
    the edge-ray hit of :func:`mecanav.perception.geometry.cone_range` for the others and
    where the truncation moved the state. Rows whose predicted range is undefined are left as
    they are.

    Returns:
        (k,) bool, the rows that took the range step.
    """
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    ch, sh = math.cos(half), math.sin(half)
    pose, axis, r, var_r = g[:, :3], g[:, 3:5], g[:, 5], g[:, 6] ** 2
    ux, uy = g[:, 3], g[:, 4]
    rx, ry = x[:, 0] - g[:, 0], x[:, 1] - g[:, 1]
    along = rx * ux + ry * uy
    across = ry * ux - rx * uy
    excess = np.abs(across) * ch - along * sh - radius
    e2 = cfg.cone_edge_std_m**2
    bound = _TRUNCATE_MIN_ALPHA**2 * (P[:, 0, 0] + P[:, 1, 1] + e2)
    maybe = np.flatnonzero((excess > 0.0) | (excess * excess < bound))
    moved = np.zeros(x.shape[0], dtype=bool)
    if maybe.size:
        g_m, x_m, P_m = (np.take(a, maybe, axis=0) for a in (g, x, P))
        offset, normal = cone_edge_offset(g_m[:, :3], x_m[:, :2], cfg.fov_rad, g_m[:, 3:5])
        s2 = np.maximum(_quad2(normal, P_m), 1e-12)
        sel = offset - radius > _TRUNCATE_MIN_ALPHA * np.sqrt(s2 + e2)
        act = maybe[sel]
        if act.size:
            innov, var = _truncate_moments(s2[sel], -offset[sel], -radius, cfg.cone_edge_std_m)
            x[act], P[act] = _correct_scalar(
                np.compress(sel, x_m, axis=0),
                np.compress(sel, P_m, axis=0),
                -np.compress(sel, normal, axis=0),
                innov,
                var,
            )
            moved[act] = True
    d = np.maximum(np.sqrt(rx * rx + ry * ry), 1e-12)
    h = d - radius
    grad = np.stack([rx / d, ry / d], axis=1)
    other = np.flatnonzero(moved | (np.abs(across) * ch > along * sh))
    if other.size:
        g_o = np.take(g, other, axis=0)
        h[other], grad[other] = cone_range(
            g_o[:, :3], np.take(x, other, axis=0)[:, :2], radius, cfg.fov_rad, axis=g_o[:, 3:5]
        )
    ok = np.isfinite(h)
    k = np.flatnonzero(ok)
    if cfg.range_iterations > 1:
        x[k], P[k], _ = _update_range(x[k], P[k], pose[k], axis[k], r[k], var_r[k], cfg)
    elif k.size == x.shape[0]:
        x[...], P[...] = _correct_scalar(x, P, grad, r - h, var_r)
    elif k.size:
        x[k], P[k] = _correct_scalar(
            np.take(x, k, axis=0),
            np.take(P, k, axis=0),
            np.take(grad, k, axis=0),
            r[k] - h[k],
            var_r[k],
        )
    return ok


def _cone_step(
    w: _Work,
    rd: _Readings,
    echoes: np.ndarray,
    slots: np.ndarray,
    born: np.ndarray,
    born_slots: np.ndarray,
    cfg: PerceptionConfig,
) -> None:
    """ "cone": update the tracks ``slots`` with ``echoes``, start tracks from ``born`` echoes.

    Updates. Echoes from beyond ``locus_range_m``, or of a prior tighter than
    :data:`_LINEAR_SPREAD_FRAC` R_ob (over which the range is nearly linear in the position):
    first the echo's cone constraint (the disc meets the cone: edge offset <= R_ob), then an
    extended Kalman step with the cone range. Otherwise, and where the track's disc still
    misses the cone: near the sensor a disc may echo with its centre up to
    fov/2 + asin(R_ob/d) off the axis, the range is strongly nonlinear in the position over
    the prior's spread and a linearization at the prior mean can be far off. The posterior is
    then taken by integration along the locus of centres that echo at that range
    (:func:`_locus_moments`), the rest of the state following by Gaussian conditioning
    (:func:`_condition_on_position`).

    Births: the moments of the locus without a prior; from beyond ``locus_range_m`` in closed
    form (:func:`mecanav.perception.geometry.range_locus_moments`, near the axis at range +
    R_ob), nearer by the same integration as the updates, in the same call.

    Where a prior is still wide (from :data:`_FOLD_SPREAD_FRAC` R_ob) and for near births, the
    silences of the other sensors fired in the same update enter the integration
    (:func:`_silence_likelihood`) rather than being imposed as separate truncations
    afterwards: "on this locus and outside that cone" often singles out one end of an edge
    arc, which a Gaussian truncated along the other cone's edge normal misses. Those tracks
    are marked ``cleared``.
    """
    radius = cfg.obstacle_radius_m
    rows = rd.world[echoes]
    g = np.take(rd.g, echoes, axis=0)
    flat = rows * w.capacity + slots
    r = g[:, 5]
    spread_xy = np.sqrt(w.P16[flat, 0] + w.P16[flat, 5])
    linear = (r >= cfg.locus_range_m) | (spread_xy < _LINEAR_SPREAD_FRAC * radius)
    cleared = w.cleared.reshape(-1)
    fold = ~cleared[flat] & (spread_xy >= _FOLD_SPREAD_FRAC * radius)
    # The tracks are gathered and scattered back per step (linear, then by the locus), the
    # locus step reading what the linear one left.
    near = np.flatnonzero(~linear)
    if near.size < linear.size:
        far = np.flatnonzero(linear) if near.size else np.arange(linear.size)
        x_f, P_f = w.gather(flat[far])
        ok = _linear_range_step(x_f, P_f, np.take(g, far, axis=0) if near.size else g, cfg)
        w.xf[flat[far]], w.Pf[flat[far]] = x_f, P_f
        near = np.concatenate([near, far[~ok]])
    born_rows = rd.world[born]
    near_b = born[:0]
    if born.size:
        g_b = np.take(rd.g, born, axis=0)
        r_b, std_b = g_b[:, 5], g_b[:, 6]
        along_b, var_along_b, var_across_b, _ = range_locus_moments(r_b, radius, cfg.fov_rad)
        mean_b = g_b[:, 0:2] + along_b[:, None] * g_b[:, 3:5]
        cov_b = beam_covariance(None, var_along_b + std_b**2, var_across_b, g_b[:, 3:5])
        near_b = np.flatnonzero(r_b < cfg.locus_range_m)
    if near.size or near_b.size:
        g_n = np.take(g, near, axis=0)
        x_n, P_n = w.gather(flat[near])
        along, across = _to_echo_frame(g_n, x_n)
        P_s = _rotate_cov(P_n, g_n[:, 3], g_n[:, 4], inverse=True)
        k_u = near.size
        l_echoes = np.concatenate([echoes[near], born[near_b]])
        mean_prior = np.zeros((near.size + near_b.size, 2))
        mean_prior[:k_u, 0], mean_prior[:k_u, 1] = along, across
        if near_b.size:
            mean_prior[k_u:, 0] = along_b[near_b]
        precision = np.concatenate([_precision(P_s), np.zeros((near_b.size, 3))])
        spread = np.concatenate(
            [np.sqrt(P_s[:, 0, 0] + P_s[:, 1, 1]), np.full(near_b.size, np.inf)]
        )
        l_fold = np.concatenate([fold[near], np.ones(near_b.size, dtype=bool)])
        silent = _silences(rd, l_echoes, mean_prior, spread, l_fold, cfg)
        l_g = np.take(rd.g, l_echoes, axis=0)
        mean_s, cov_s = _locus_moments(l_g[:, 5], l_g[:, 6], mean_prior, precision, cfg, silent)
        mean, cov = _from_echo_frame(l_g, mean_s, cov_s)
        w.xf[flat[near]], w.Pf[flat[near]] = _condition_on_position(x_n, P_n, mean[:k_u], cov[:k_u])
        if near_b.size:
            mean_b[near_b], cov_b[near_b] = mean[k_u:], cov[k_u:]
        cleared[flat[near[fold[near]]]] = True
        cleared[born_rows[near_b] * w.capacity + born_slots[near_b]] = True
    w.last_seen_s.reshape(-1)[flat] = rd.t_s
    w.n_readings.reshape(-1)[flat] += 1
    if born.size:
        _start_tracks(w, rd, born_rows, born_slots, mean_b, cov_b, cfg)


def _centre_step(
    w: _Work,
    rd: _Readings,
    echoes: np.ndarray,
    slots: np.ndarray,
    born: np.ndarray,
    born_slots: np.ndarray,
    cfg: PerceptionConfig,
) -> None:
    """ "centre": update the tracks ``slots`` with the detection centres of ``echoes``, start
    tracks from ``born`` echoes."""
    rows = rd.world[echoes]
    g = rd.g[echoes]
    flat = rows * w.capacity + slots
    x, P = w.gather(flat)
    w.xf[flat], w.Pf[flat] = _correct_position(x, P, rd.centre(g), rd.cov(g))
    w.last_seen_s[rows, slots] = rd.t_s
    w.n_readings[rows, slots] += 1
    g_b = rd.g[born]
    _start_tracks(w, rd, rd.world[born], born_slots, rd.centre(g_b), rd.cov(g_b), cfg)


def _crowded(
    w: _Work, rd: _Readings, echoes: np.ndarray, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Tracks near the echoes (k,) in their worlds: recently seen ones, and coasting ones.

    Near: within ``birth_radius_m``. "centre": Euclidean distance to the detection centre.
    "cone": distance to the locus of centres that echo at that range. A track not seen for
    more than ``crowd_stale_s`` is coasting: it may have drifted off its obstacle.

    Returns:
        ((k,) bool, a recently seen track lies near; (k,) slot of the nearest coasting track
        near, -1 if none).
    """
    worlds = rd.world[echoes]
    valid = w.track_id[worlds] >= 0
    k, slots = _nonzero2(valid)
    fresh = np.zeros(echoes.size, dtype=bool)
    coasting = np.full(echoes.size, -1)
    if k.size == 0:
        return fresh, coasting
    pos = np.take(w.xf, worlds[k] * w.capacity + slots, axis=0)[:, :2]
    g = rd.g[echoes[k]]
    if cfg.measurement_model == "cone":
        along, across = _to_echo_frame(g, pos)
        gap, _, _ = range_locus_distance(along, across, g[:, 5], cfg.obstacle_radius_m, cfg.fov_rad)
    else:
        delta = pos - rd.centre(g)
        gap = np.hypot(delta[:, 0], delta[:, 1])
    near = gap < cfg.birth_radius_m
    recent = rd.t_s - w.last_seen_s[worlds[k], slots] <= cfg.crowd_stale_s
    fresh[k[near & recent]] = True
    far = np.full((echoes.size, w.capacity), np.inf)
    old = near & ~recent
    far[k[old], slots[old]] = gap[old]
    nearest = np.argmin(far, axis=1)
    has = np.isfinite(far[np.arange(echoes.size), nearest])
    coasting[has] = nearest[has]
    return fresh, coasting


def _velocity_prior(path_dir: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """Velocity covariance (k, 2, 2) of newborn tracks: σ across the path, σ_along along it."""
    across, along = cfg.init_velocity_std_m_s**2, cfg.init_velocity_along_std_m_s**2
    outer = path_dir[:, :, None] * path_dir[:, None, :]
    return along * outer + across * (np.eye(2) - outer)


def _birth_slots(
    w: _Work, rd: _Readings, echoes: np.ndarray, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the unassociated ``echoes`` do: start tracks, re-acquire coasting ones, or nothing.

    Near a recently seen track (:func:`_crowded`) an echo does nothing: it would duplicate
    that track from just outside its gate. Near only a coasting track it re-acquires the
    nearest such track (:func:`_reacquire`). Otherwise it starts a track in a free or stale
    slot.

    Returns:
        (echoes, slots) that start tracks, (echoes, slots) that re-acquire tracks.
    """
    if echoes.size == 0:
        return echoes, echoes, echoes, echoes
    rows = rd.world[echoes]
    fresh, coasting = _crowded(w, rd, echoes, cfg)
    again = ~fresh & (coasting >= 0)
    score = np.where(w.track_id[rows] >= 0, w.last_seen_s[rows], -np.inf)
    slot = np.argmin(score, axis=1)
    born = ~fresh & ~again & (score[np.arange(rows.size), slot] < rd.t_s)
    return echoes[born], slot[born], echoes[again], coasting[again]


def _reacquire(
    w: _Work, rd: _Readings, echoes: np.ndarray, slots: np.ndarray, cfg: PerceptionConfig
) -> None:
    """Widen the positions of coasting tracks so that the echoes near them can correct them.

    A track that coasted (through the blind sectors between the cones) may come back off its
    obstacle and too confident to pass the gate of that obstacle's echoes. Its position
    covariance takes in the spread of a newborn track from the echo (the locus moments of
    :func:`mecanav.perception.geometry.range_locus_moments`, or the "centre" covariance), and
    the echo then updates it as if associated: the track keeps its identity and, through its
    position-velocity correlation, what its velocity knew.
    """
    rows = rd.world[echoes]
    g = rd.g[echoes]
    if cfg.measurement_model == "cone":
        _, var_along, var_across, _ = range_locus_moments(
            g[:, 5], cfg.obstacle_radius_m, cfg.fov_rad
        )
        extra = beam_covariance(None, var_along + g[:, 6] ** 2, var_across, g[:, 3:5])
    else:
        extra = rd.cov(g)
    flat = rows * w.capacity + slots
    P = np.take(w.Pf, flat, axis=0)
    P[:, :2, :2] += extra
    w.Pf[flat] = P


def _start_tracks(
    w: _Work,
    rd: _Readings,
    rows: np.ndarray,
    slots: np.ndarray,
    centre: np.ndarray,
    cov: np.ndarray,
    cfg: PerceptionConfig,
) -> None:
    """New tracks in (rows, slots) at centres (k, 2) with position covariances (k, 2, 2)."""
    if rows.size == 0:
        return
    w.track_id[rows, slots] = w.next_id[rows]
    w.next_id[rows] += 1
    P = np.zeros((rows.size, 4, 4))
    P[:, :2, :2] = cov
    P[:, 2:, 2:] = _velocity_prior(w.path_dir[rows], cfg)
    w.x[rows, slots] = np.concatenate([centre, np.zeros((rows.size, 2))], axis=1)
    w.P[rows, slots] = P
    w.birth_s[rows, slots] = rd.t_s
    w.last_seen_s[rows, slots] = rd.t_s
    w.n_readings[rows, slots] = 1


def _assimilate(w: _Work, rd: _Readings, cfg: PerceptionConfig) -> np.ndarray:
    """Associate, update or start tracks from all echoes of an update (in place).

    In rounds, each vectorized over all pending echoes of all sensors and worlds: every
    pending echo is associated with the tracks as they stand; of the echoes that chose the
    same track only the one of the lowest sensor updates it, and of the unassociated echoes of
    a world only the one of the lowest sensor may start a track or re-acquire a coasting one
    (:func:`_birth_slots`); the others wait for the next round. There an echo
    that lost its track to a lower sensor is checked against that track as it now stands (and
    associated anew only if it no longer passes the gate); a waiting unassociated echo is
    associated anew, with the new tracks too. A track seen by several sensors in one update is
    thus corrected by each in turn, lowest sensor first, as sensor-by-sensor processing would,
    with one set of array operations per round instead of per sensor.

    Returns:
        (S_f, N, T) bool, per fired sensor the tracks its echo updated or started.
    """
    touched = np.zeros((rd.n_fired, *w.track_id.shape), dtype=bool)
    touched_f, n_worlds = touched.reshape(-1), w.track_id.shape[0]
    step = _cone_step if cfg.measurement_model == "cone" else _centre_step
    fresh = np.arange(rd.world.size)
    kept, kept_slot = fresh[:0], fresh[:0]
    while fresh.size or kept.size:
        if kept.size:
            # Losers of the previous round, on the track they chose; anew if it fails the gate.
            ok = _gate_check(w, rd, kept, kept_slot, cfg)
            if not np.all(ok):
                fresh = np.sort(np.concatenate([fresh, kept[~ok]]))
                kept, kept_slot = kept[ok], kept_slot[ok]
        slot, assoc = _associate(w, rd, fresh, cfg)
        if kept.size:
            pending = np.concatenate([fresh, kept])
            slot = np.concatenate([slot, kept_slot])
            assoc = np.concatenate([assoc, np.ones(kept.size, dtype=bool)])
            order = np.argsort(pending, kind="stable")
            pending, slot, assoc = pending[order], slot[order], assoc[order]
        else:
            pending = fresh
        a = np.flatnonzero(assoc)
        _, first = np.unique(rd.world[pending[a]] * w.capacity + slot[a], return_index=True)
        wins = np.zeros(a.size, dtype=bool)
        wins[first] = True
        u = np.flatnonzero(~assoc)
        _, first_u = np.unique(rd.world[pending[u]], return_index=True)
        tries = np.zeros(u.size, dtype=bool)
        tries[first_u] = True
        upd, upd_slots = pending[a[wins]], slot[a[wins]]
        born, born_slots, again, again_slots = _birth_slots(w, rd, pending[u[tries]], cfg)
        if again.size:
            # A coasting track another echo updates this round waits for the next one.
            updated = np.zeros(w.track_id.size, dtype=bool)
            updated[rd.world[upd] * w.capacity + upd_slots] = True
            taken = updated[rd.world[again] * w.capacity + again_slots]
            fresh_later = again[taken]
            again, again_slots = again[~taken], again_slots[~taken]
            _reacquire(w, rd, again, again_slots, cfg)
            upd = np.concatenate([upd, again])
            upd_slots = np.concatenate([upd_slots, again_slots])
        else:
            fresh_later = again
        if upd.size or born.size:
            step(w, rd, upd, upd_slots, born, born_slots, cfg)
            for e, e_slots in ((upd, upd_slots), (born, born_slots)):
                touched_f[(rd.sensor[e] * n_worlds + rd.world[e]) * w.capacity + e_slots] = True
        kept, kept_slot = pending[a[~wins]], slot[a[~wins]]
        fresh = np.sort(np.concatenate([pending[u[~tries]], fresh_later]))
    return touched


def _gate_check(
    w: _Work, rd: _Readings, echoes: np.ndarray, slots: np.ndarray, cfg: PerceptionConfig
) -> np.ndarray:
    """(k,) bool: ``echoes`` still pass the gate of the tracks ``slots`` of their worlds."""
    flat = rd.world[echoes] * w.capacity + slots
    valid = np.take(w.track_id, flat) >= 0
    g = np.take(rd.g, echoes, axis=0)
    if cfg.measurement_model == "cone":
        x = np.take(w.xf, flat, axis=0)
        d2 = _cone_distance2(x, _position_cov(w, flat), g, cfg, second_look=True)
    else:
        x, P = w.gather(flat)
        d2 = _centre_distance2(x, P, rd.centre(g), rd.cov(g))
    return valid & (d2 <= cfg.gate_chi2)


def _clear_cones(w: _Work, rd: _Readings, touched: np.ndarray, cfg: PerceptionConfig) -> None:
    """Negative information: tracks a fired cone did not echo lie outside it (in place).

    Every valid track in front of a fired sensor and nearer than its echo by max(5 σ_r, R_ob)
    (or than ``range_max_m`` without one), beyond ``range_min_m``, is truncated to "edge
    offset >= R_ob", a bound softened by ``cone_edge_std_m``, unless that sensor's echo
    updated or started it (``touched`` (S_f, N, T)) or an echo update already accounted for
    its silences (``cleared``). All (sensor, track) pairs are tested and their truncations
    computed at once (:func:`_cone_constrains`, :func:`_truncate_moments`); a track with
    several such cones takes them in turn, lowest sensor first, as linear measurements of the
    offset. The tracks with such cones are gathered once, updated in that flat form and
    scattered back.
    """
    flat = np.flatnonzero(w.track_id >= 0)
    if flat.size == 0:
        return
    rows = flat // w.capacity
    skip = np.take(touched.reshape(touched.shape[0], -1), flat, axis=1) | np.take(w.cleared, flat)
    eligible = np.take(rd.fired, rows, axis=1) & ~skip
    pos, cov = np.take(w.xf, flat, axis=0), _position_cov(w, flat)
    sens, m = [], []
    for lo in range(0, flat.size, _TRACK_BLOCK):
        b = slice(lo, lo + _TRACK_BLOCK)
        si, ti = _cone_constrains(
            pos[b], tuple(c[b] for c in cov), rd, rows[b], eligible[:, b], cfg
        )
        sens.append(si)
        m.append(ti + lo)
    sens, m = np.concatenate(sens), np.concatenate(m)
    if m.size == 0:
        return
    g = rd.rows(sens, rows[m])
    # Only the tracks some cone constrains are gathered; m becomes the index among them.
    hit = np.zeros(flat.size, dtype=bool)
    hit[m] = True
    flat = flat[hit]
    m = (np.cumsum(hit) - 1)[m]
    x, P = w.gather(flat)
    # Pseudo-measurements of all pairs from the prior; in rounds (a track's pairs lowest sensor
    # first) they correct the state as linear measurements, the innovation of a later one
    # reduced by what the earlier ones moved the state along its normal. The pairs come
    # sensor-major within blocks of tracks: a track's pairs are in sensor order either way.
    prior = np.take(x, m, axis=0)[:, :2]
    offset, normal = cone_edge_offset(g[:, :3], prior, cfg.fov_rad, g[:, 3:5])
    s2 = np.maximum(_quad2(normal, np.take(P, m, axis=0)), 1e-12)
    innov, var = _truncate_moments(
        s2, offset, cfg.obstacle_radius_m, cfg.cone_edge_std_m, cfg.miss_prob
    )
    while m.size:
        order = np.argsort(m, kind="stable")
        m, normal, innov, var, prior = (
            m[order],
            np.take(normal, order, axis=0),
            innov[order],
            var[order],
            np.take(prior, order, axis=0),
        )
        first = np.ones(m.size, dtype=bool)
        first[1:] = m[1:] != m[:-1]
        mm = m[first]
        x_m, P_m = np.take(x, mm, axis=0), np.take(P, mm, axis=0)
        moved = x_m[:, :2] - np.compress(first, prior, axis=0)
        nf = np.compress(first, normal, axis=0)
        inn = innov[first] - (nf[:, 0] * moved[:, 0] + nf[:, 1] * moved[:, 1])
        x[mm], P[mm] = _correct_scalar(x_m, P_m, nf, inn, var[first])
        rest = ~first
        m, innov, var = m[rest], innov[rest], var[rest]
        normal, prior = np.compress(rest, normal, axis=0), np.compress(rest, prior, axis=0)
    w.xf[flat], w.Pf[flat] = x, P


_TRACK_BLOCK = 4096
"""Tracks :func:`_clear_cones` tests against all fired cones at a time (bounds the
temporaries)."""


def _cone_constrains(
    x: np.ndarray,
    cov: tuple[np.ndarray, np.ndarray, np.ndarray],
    rd: _Readings,
    rows: np.ndarray,
    eligible: np.ndarray,
    cfg: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """(sensor, track) pairs whose silent cone constrains tracks (k,), sensor-major.

    The tracks are given by their states x (k, >= 2) (only the position is read), the entries
    (P_xx, P_xy, P_yy) (k,) each of their position covariances and their worlds ``rows``
    (k,). Among the ``eligible`` (S_f, k) pairs: the track's disc lies in front of the sensor,
    beyond ``range_min_m`` and nearer than the clear limit, and close enough to the cone that
    the constraint "edge offset >= R_ob" is not satisfied by far (:data:`_TRUNCATE_MIN_ALPHA`).
    The cheap tests, with the largest position variance for the variance along the edge
    normal, come first; the exact one on what passes them.

    Returns:
        (sensor indices, track indices) of the pairs, ordered by sensor.
    """
    radius, half = cfg.obstacle_radius_m, 0.5 * cfg.fov_rad
    ch, sh = math.cos(half), math.sin(half)
    every = slice(None)
    ux, uy = rd.column(3, every, rows), rd.column(4, every, rows)
    rx = np.subtract(x[:, 0], rd.column(0, every, rows))
    ry = np.subtract(x[:, 1], rd.column(1, every, rows))
    along = rx * ux
    along += ry * uy
    across = ry * ux
    across -= rx * uy
    excess = np.abs(across) * ch
    excess -= along * sh
    excess -= radius
    a, b, d = cov
    lam_max = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    alpha2 = _TRUNCATE_MIN_ALPHA**2
    gap2 = np.multiply(rx, rx, out=rx)
    gap2 += np.multiply(ry, ry, out=ry)
    near = rd.column(7, every, rows)
    near += radius
    np.maximum(near, 0.0, out=near)
    cand = eligible & (along > 0.0) & (gap2 > (radius + cfg.range_min_m) ** 2)
    cand &= gap2 < np.multiply(near, near, out=near)
    cand &= (excess < 0.0) | (excess * excess < alpha2 * (lam_max + cfg.cone_edge_std_m**2))
    si, ti = _nonzero2(cand)
    # Exact: the variance along the outward normal of the edge on the track's side.
    ij = si * cand.shape[1] + ti
    u_x, u_y = np.take(ux, ij), np.take(uy, ij)
    side = np.copysign(ch, np.take(across, ij))
    nx = -sh * u_x - side * u_y
    ny = -sh * u_y + side * u_x
    s2 = nx * nx * a[ti] + 2.0 * nx * ny * b[ti] + ny * ny * d[ti]
    e = np.take(excess, ij)
    keep = (e < 0.0) | (e * e < alpha2 * (s2 + cfg.cone_edge_std_m**2))
    return si[keep], ti[keep]


def _expire(w: _Work, t_s: float, cfg: PerceptionConfig) -> None:
    """Delete tracks not seen for ``track_timeout_s`` (in place)."""
    stale = (w.track_id >= 0) & (t_s - w.last_seen_s > cfg.track_timeout_s)
    if np.any(stale):
        w.delete(stale)


def _merge(w: _Work, touched: np.ndarray, cfg: PerceptionConfig) -> None:
    """Drop the weaker of close duplicates and tracks whose covariance diverged (in place).

    Of two tracks closer than ``merge_radius_m`` the one seen less recently goes, then the
    one with fewer readings, then the younger: where a coasting track and one fed by echoes
    meet, the echoes' one holds the obstacle. Only pairs with a track ``touched`` (N, T) in
    this update are compared: tracks that were only predicted keep their mutual distances but
    for their velocities' differences.
    """
    cap = w.capacity
    valid = w.track_id >= 0
    pos_var = np.maximum(w.P16[:, 0], w.P16[:, 5]).reshape(valid.shape)
    drop = valid & ~(pos_var <= cfg.max_position_std_m**2)
    flat = np.flatnonzero(touched & valid)
    if flat.size:
        rows, slots = np.divmod(flat, cap)

        # Slot-major (T, k): each touched track (column) against the slots of its world.
        def own_and_all(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return np.take(a.reshape(-1), flat), np.take(a.T, rows, axis=1)

        x_a, x_b = own_and_all(w.x[..., 0])
        y_a, y_b = own_and_all(w.x[..., 1])
        dx, dy = x_b - x_a, y_b - y_a
        other = np.arange(cap)[:, None] != slots
        close = np.take(valid.T, rows, axis=1) & other & (dx * dx + dy * dy < cfg.merge_radius_m**2)
        s_a, s_b = own_and_all(w.last_seen_s)
        n_a, n_b = own_and_all(w.n_readings)
        id_a, id_b = own_and_all(w.track_id)
        a_weaker = (s_a < s_b) | ((s_a == s_b) & ((n_a < n_b) | ((n_a == n_b) & (id_a > id_b))))
        drop_f = drop.reshape(-1)
        drop_f[flat] |= np.any(close & a_weaker, axis=0)
        b, k = _nonzero2(close & ~a_weaker)
        drop_f[rows[k] * cap + b] = True
    if np.any(drop):
        w.delete(drop)


def update_state(
    state: KalmanState,
    t_s: float,
    ranges: np.ndarray,
    fired: np.ndarray,
    pose_est: np.ndarray,
    path_dir: np.ndarray,
    cfg: PerceptionConfig,
    layout: Any,
) -> KalmanState:
    """Pure Kalman tracker update (the input state is not modified).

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
    dt = 0.0 if np.isnan(state.t_s) else float(t_s) - state.t_s
    if dt < 0.0:
        raise ValueError(f"t_s: must not decrease (got {t_s} after {state.t_s})")
    r = np.asarray(ranges, dtype=float)
    fired_ns = normalize_fired(fired, r.shape[0], r.shape[1])
    path = _readonly(np.array(path_dir, dtype=float))
    t_s = float(t_s)
    if not np.any(fired_ns):
        # No readings: only time passes (prediction is lazy) and stale tracks expire.
        stale = (state.track_id >= 0) & (t_s - state.last_seen_s > cfg.track_timeout_s)
        if not np.any(stale):
            return replace(state, t_s=t_s, path_dir=path)
        arrays = [
            a.copy()
            for a in (
                state.track_id, state.x, state.P, state.birth_s, state.last_seen_s,
                state.n_readings,
            )
        ]  # fmt: skip
        _clear_slots(*arrays, stale)
        names = ("track_id", "x", "P", "birth_s", "last_seen_s", "n_readings")
        fresh = {k: _readonly(a) for k, a in zip(names, arrays, strict=True)}
        return replace(state, t_s=t_s, path_dir=path, compact=None, **fresh)
    w = _Work(state, path)
    dt_pred = 0.0 if np.isnan(state.t_pred_s) else t_s - state.t_pred_s
    _predict_valid(w, state.compact, dt_pred, cfg.process_noise_m2_s3)
    r = np.where(fired_ns, r, np.nan)
    rd = _readings(r, fired_ns, np.asarray(pose_est, dtype=float), t_s, cfg, layout)
    touched = _assimilate(w, rd, cfg)
    if cfg.measurement_model == "cone":
        _clear_cones(w, rd, touched, cfg)
    _merge(w, np.any(touched, axis=0), cfg)
    _expire(w, t_s, cfg)
    return w.freeze(t_s, t_s)


def state_tracks(state: KalmanState, cfg: PerceptionConfig) -> Tracks:
    """Track table of a Kalman state, predicted to its time ``t_s``.

    Built without copying the state: where the state's prediction is current the table holds
    read-only views of its arrays; where it is lazy (``t_pred_s`` < ``t_s``) the positions are
    extrapolated and only the valid tracks' covariances are predicted, gathered by the update
    (:class:`_Compact`). Empty slots hold NaN (0 for counts and direction), as the state keeps
    them.

    Args:
        state: Tracker state.
        cfg: Settings (process noise, direction thresholds).

    Returns:
        The tracks.
    """
    t = 0.0 if math.isnan(state.t_s) else state.t_s
    dt = 0.0 if math.isnan(state.t_pred_s) else t - state.t_pred_s
    n, cap = state.track_id.shape
    c = state.compact
    if c is None:
        c = _Compact.of(state.track_id, state.x, state.P)
    velocity = state.x[..., 2:]
    if dt > 0.0:
        xf = state.x.reshape(-1, 4)
        position = np.empty((xf.shape[0], 2))
        np.add(xf[:, 0], dt * xf[:, 2], out=position[:, 0])
        np.add(xf[:, 1], dt * xf[:, 3], out=position[:, 1])
        position = _readonly(position.reshape(velocity.shape))
        cov_c = _predict_cov_rows(c.P_rows, dt, cfg.process_noise_m2_s3)
        covariance = state.P.copy()  # NaN in the empty slots
        covariance.reshape(-1, 16)[c.flat] = cov_c.T
        covariance = _readonly(covariance)
    else:
        position, covariance, cov_c = state.x[..., :2], state.P, c.P_rows
    direction = np.zeros(n * cap, dtype=np.int8)
    direction[c.flat] = _direction(
        c.x_rows[2], c.x_rows[3], cov_c, np.take(state.path_dir, c.rows, axis=0), cfg
    )
    return Tracks(
        track_id=state.track_id,
        position_m=position,
        velocity_m_s=velocity,
        covariance=covariance,
        age_s=_readonly(t - state.birth_s),
        n_readings=state.n_readings,
        last_seen_s=state.last_seen_s,
        direction=_readonly(direction.reshape(n, cap)),
    )


def _direction(
    vx: np.ndarray,
    vy: np.ndarray,
    cov_rows: np.ndarray,
    path_dir: np.ndarray,
    cfg: PerceptionConfig,
) -> np.ndarray:
    """(k,) int8 crossing direction, the rule of :func:`mecanav.perception.base.crossing_direction`.

    For k tracks with velocities (vx, vy) (k,) each, covariances cov_rows (16, k) (row 4 i + j
    holding entry (i, j)) and unit path directions (k, 2), n the path's left normal: +1 or -1
    by the sign of n·v where |v| >= ``min_speed_m_s`` and |n·v| > ``direction_sigma`` standard
    deviations of n·v, else 0.
    """
    nx, ny = -path_dir[:, 1], path_dir[:, 0]
    cross = nx * vx + ny * vy
    decided = vx * vx + vy * vy >= cfg.min_speed_m_s**2
    if cfg.direction_sigma > 0.0:
        var = nx * nx * cov_rows[10] + 2.0 * nx * ny * cov_rows[11] + ny * ny * cov_rows[15]
        decided &= cross * cross > cfg.direction_sigma**2 * np.maximum(var, 0.0)
    return np.where(decided, np.sign(cross), 0.0).astype(np.int8)


@register_tracker("kalman")
class KalmanTracker:
    """Constant-velocity Kalman tracker over sonar detections (see the module docstring)."""

    name = "kalman"

    def __init__(self, config: PerceptionConfig, layout: Any) -> None:
        """Store the configuration and the sonar layout."""
        self.config = config
        self.layout = layout
        self._latest: tuple[weakref.ref, PerceptionConfig, weakref.ref] | None = None
        """The latest state :meth:`tracks` read (weakly), the settings and its table (weakly)."""

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the weak references of :meth:`tracks`."""
        return {**self.__dict__, "_latest": None}

    def init(self, n_worlds: int) -> KalmanState:
        """Empty state for ``n_worlds`` worlds."""
        return init_state(n_worlds, self.config.max_tracks)

    def update(
        self,
        state: KalmanState,
        t_s: float,
        ranges: np.ndarray,
        fired: np.ndarray,
        pose_est: np.ndarray,
        path_dir: np.ndarray,
    ) -> KalmanState:
        """New state after the readings of time ``t_s`` (see the Tracker protocol)."""
        return update_state(state, t_s, ranges, fired, pose_est, path_dir, self.config, self.layout)

    def tracks(self, state: KalmanState) -> Tracks:
        """The track table of ``state``; the same table again while the caller still holds it."""
        latest = self._latest
        if latest is not None and latest[0]() is state and latest[1] is self.config:
            tracks = latest[2]()
            if tracks is not None:
                return tracks
        tracks = state_tracks(state, self.config)
        self._latest = (weakref.ref(state), self.config, weakref.ref(tracks))
        return tracks
