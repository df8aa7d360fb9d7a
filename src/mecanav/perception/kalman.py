"""Constant-velocity Kalman tracker over sonar detections ("kalman", the default method).

Each track carries a state (x, y, vx, vy) in the world frame and its covariance. Between
updates the state follows a constant-velocity model with white-acceleration process noise of
spectral density q: per axis F = [[1, dt], [0, 1]], Q = q [[dt³/3, dt²/2], [dt²/2, dt]].
Prediction is lazy: an update without readings only advances the time, and the next readings
(or :func:`state_tracks`) predict over the whole interval, exactly as tick by tick would.

A detection is the obstacle centre placed on the sensor axis at range + R_ob, with the
cone-bearing covariance of :func:`mecanav.perception.geometry.detection_covariance`: strong
along the beam, weak across it. The sensors of one update are processed one after another
(a loop over the S ≤ 6 sensors; everything inside it is vectorized over worlds and tracks):
each detection goes to the nearest track in the sense of a Mahalanobis distance within the
chi² gate ``gate_chi2``, so overlapping cones that see one obstacle in the same cycle refine
the same track in turn, and beams at different angles pin the obstacle down in both
directions.

Two measurement models (``measurement_model``):

- ``"centre"``: the track is corrected with the detection centre and its cone covariance
  (σ_b = (fov/2)/√3), and associated by the Mahalanobis distance to that centre. A
  perpendicular crossing then looks almost static: every detection lies on the axis whatever
  the obstacle's true bearing.
- ``"cone"`` (default): the cone model of the sonar itself.

  * Range: predicted for a disc at the track's position (d - R_ob inside the cone, the
    edge-ray hit near its edges) and corrected by an extended Kalman step (iterated when
    ``range_iterations`` > 1). Near an edge the range grows steeply as the centre moves
    outward, so the lateral position is observed there.
  * Echo: the disc meets the cone that echoed.
  * Silence (negative information): a fired sensor without an echo, or with an echo farther
    than a track's predicted range by more than max(5 σ_r, R_ob), says the other tracks' discs
    are outside its cone, unless it missed them (probability ``miss_prob``).

  The last two are inequality constraints on the offset from the cone's edge line, imposed by
  truncating the Gaussian along the edge normal (moment matching), the edge softened by
  ``cone_edge_std_m``. With the two forward sensors a few centimetres apart, "seen by one,
  not the other" confines a crossing obstacle to a narrow band at a cone edge, which fixes
  its side and, over time, its speed. This relies on the cone edges being where the sensor
  model puts them; a beam with a soft edge calls for a wider ``cone_edge_std_m``. Association
  uses the range innovation plus the edge excess of a disc outside the cone; births use σ_b
  widened by the disc's angular radius (:func:`mecanav.perception.geometry.disc_bearing_std`).

An unassociated detection starts a track (velocity 0 with standard deviation
``init_velocity_std_m_s`` across the path and ``init_velocity_along_std_m_s`` along it) unless
an existing track lies within ``birth_radius_m`` of it, which keeps a detection just outside the
gate from spawning duplicates. Of two tracks closer than ``merge_radius_m`` the one with fewer
readings is dropped. A track is deleted when not seen for ``track_timeout_s`` or when its
position standard deviation exceeds ``max_position_std_m``. A track reports a crossing
direction only when its cross-path velocity exceeds ``min_speed_m_s`` and ``direction_sigma``
of its standard deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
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
    beam_covariance,
    cone_bearing_std,
    cone_edge_offset,
    cone_range,
    disc_bearing_std,
    range_locus,
    range_locus_distance,
    range_locus_length,
    range_locus_moments,
    sensor_frames,
)

_EYE4 = np.eye(4)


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
    )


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
        self.xf = self.x.reshape(-1, 4)
        """Flat view (N T, 4) of ``x``: track (n, t) is row n T + t."""
        self.Pf = self.P.reshape(-1, 4, 4)
        """Flat view (N T, 4, 4) of ``P``."""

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
        )


_COLUMNS = ("x", "y", "heading", "ux", "uy", "range", "range_std", "clear_limit", "var_across")


@dataclass(frozen=True)
class _Detection:
    """One sensor's readings in N worlds, as the update uses them.

    ``packed`` (N, 9) holds per world [x, y, heading, ux, uy, range, σ_r, clear_limit,
    var_across] (see :data:`_COLUMNS`) so that the rows of some worlds are gathered in one
    take: the sensor pose, its unit axis, the range (0 without an echo), the assumed range
    standard deviation, the range within which a silent or farther echo clears the cone, and
    the across-beam variance of the detection centre.
    """

    packed: np.ndarray
    fired: np.ndarray
    """(N,) bool, True where the sensor fired."""
    has: np.ndarray
    """(N,) bool, True where the sensor fired and heard an echo."""
    t_s: float
    """Time of the readings [s]."""
    birth_extra_var: float
    """Variance added along the beam for the position of a newborn track [m²]."""
    radius_m: float
    """Obstacle radius R_ob [m]."""

    @property
    def sensor_pose(self) -> np.ndarray:
        """(N, 3) sensor (x, y, axis heading) in the world."""
        return self.packed[:, :3]

    @property
    def axis(self) -> np.ndarray:
        """(N, 2) unit sensor axis (cos, sin) of the heading."""
        return self.packed[:, 3:5]

    @property
    def range_m(self) -> np.ndarray:
        """(N,) range [m] (0 where there is no echo)."""
        return self.packed[:, 5]

    @property
    def range_std_m(self) -> np.ndarray:
        """(N,) assumed range standard deviation [m]."""
        return self.packed[:, 6]

    def centre(self, rows: np.ndarray) -> np.ndarray:
        """(k, 2) obstacle centres on the sensor axis at range + R_ob of worlds ``rows``."""
        g = self.packed[rows]
        return g[:, 0:2] + (g[:, 5:6] + self.radius_m) * g[:, 3:5]

    def cov(self, rows: np.ndarray, birth: bool = False) -> np.ndarray:
        """(k, 2, 2) cone covariances of the centres of worlds ``rows`` (of a birth if asked)."""
        g = self.packed[rows]
        var_along = g[:, 6] ** 2 + (self.birth_extra_var if birth else 0.0)
        return beam_covariance(None, var_along, g[:, 8], g[:, 3:5])


def _detections(
    r: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    t_s: float,
    cfg: PerceptionConfig,
    layout: Any,
) -> list[_Detection]:
    """Per-sensor readings of the sensors fired in some world, from ranges r (N, S).

    Centres and covariances as :func:`mecanav.perception.geometry.detection_centres` and
    :func:`mecanav.perception.geometry.detection_covariance`, from one sensor-frame transform
    in sensor-major order; they are formed only for the worlds that need them. Where there is
    no echo the range is taken as 0; those entries are never read (``has``).
    """
    radius = cfg.obstacle_radius_m
    r_sn = r.T
    has = np.isfinite(r_sn)
    r0 = np.where(has, r_sn, 0.0)
    xy, axes = sensor_frames(layout, pose, sensor_major=True)
    packed = np.empty((*r0.shape, len(_COLUMNS)))
    packed[..., 0:2], packed[..., 3:5], packed[..., 5] = xy, axes, r0
    packed[..., 2] = pose[:, 2] + np.asarray(layout.pointing_angle_rad)[:, None]
    std = cfg.range_std(r0)
    packed[..., 6] = std
    # A farther echo clears a track only beyond a margin that range noise does not bridge.
    margin = np.maximum(5.0 * std, radius)
    packed[..., 7] = np.where(has, r0 - margin, cfg.range_max_m)
    cone = cfg.measurement_model == "cone"
    bearing_std = (
        disc_bearing_std(cfg.fov_rad, r0, radius) if cone else cone_bearing_std(cfg.fov_rad)
    )
    packed[..., 8] = ((r0 + radius) * bearing_std) ** 2
    # An obstacle entering a cone from the side echoes off the edge ray first, from a range up
    # to about R_ob longer than d - R_ob: the cone model widens the beam-wise spread of a birth.
    extra = (0.5 * radius) ** 2 if cone else 0.0
    fired_sn = fired.T
    return [
        _Detection(packed[s], fired_sn[s], has[s], t_s, extra, radius)
        for s in np.flatnonzero(np.any(fired_sn, axis=1))
    ]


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
    xf[:, 0] += dt_s * xf[:, 2]
    xf[:, 1] += dt_s * xf[:, 3]
    # Entry (i, j) of P is column 4 i + j; b1[i][j] is entry (i, 2 + j) of F P.
    b1 = [[Pf[:, 2 + 4 * i + j] + dt_s * Pf[:, 10 + 4 * i + j] for j in range(2)] for i in range(2)]
    for i, j in ((0, 0), (0, 1), (1, 1)):
        a = Pf[:, 4 * i + j] + dt_s * (Pf[:, 4 * j + 2 + i] + b1[i][j])
        if i == j:
            a += q * dt_s**3 / 3.0
        Pf[:, 4 * i + j] = a
        Pf[:, 4 * j + i] = a
    for i in range(2):
        for j in range(2):
            b = b1[i][j] + q * dt_s**2 / 2.0 if i == j else b1[i][j]
            Pf[:, 2 + 4 * i + j] = b
            Pf[:, 8 + 4 * j + i] = b
    Pf[:, 10] += q * dt_s
    Pf[:, 15] += q * dt_s


def _predict_valid(w: _Work, dt_s: float, q: float) -> None:
    """:func:`predict` the tracks of ``w`` in place (empty slots hold NaN and stay so)."""
    if dt_s > 0.0:
        predict(w.x, w.P, dt_s, q)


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
    x: np.ndarray, P: np.ndarray, rows: np.ndarray, det: _Detection, cfg: PerceptionConfig
) -> np.ndarray:
    """(k,) squared normalized distance of tracks (x, P) to echoes r under the cone model.

    The distance of the track's centre from the locus of centres that echo at r
    (:func:`mecanav.perception.geometry.range_locus_distance`) over its standard deviation
    along the locus' normal there, range noise included. Where the track lies inside the cone
    this is the range innovation of d - R_ob over its standard deviation; near and beyond the
    edges it measures the gap to the edge arcs.
    """
    along, across, ux, uy = _to_sensor_frame(det, rows, x[:, :2])
    r_std = np.take(det.packed[:, 6], rows)
    dist, n_a, n_c = range_locus_distance(
        along, across, np.take(det.packed[:, 5], rows), cfg.obstacle_radius_m, cfg.fov_rad
    )
    world = np.stack([n_a * ux - n_c * uy, n_a * uy + n_c * ux], axis=1)
    return dist**2 / (_quad2(world, P) + r_std**2)


def _associate(w: _Work, det: _Detection, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Nearest track for each world's detection, by the distance of the measurement model.

    Returns:
        (slot (N,) int, associated (N,) bool): the chosen slot and whether it lies in the gate.
    """
    flat = np.flatnonzero((w.track_id >= 0) & det.has[:, None])
    d2 = np.full(w.track_id.size, np.inf)
    if flat.size:
        rows = flat // w.capacity
        x, P = w.gather(flat)
        if cfg.measurement_model == "cone":
            d2[flat] = _cone_distance2(x, P, rows, det, cfg)
        else:
            d2[flat] = _centre_distance2(x, P, det.centre(rows), det.cov(rows))
    d2 = d2.reshape(w.track_id.shape)
    slot = np.argmin(d2, axis=1)
    best = np.take_along_axis(d2, slot[:, None], axis=1)[:, 0]
    return slot, det.has & (best <= cfg.gate_chi2)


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
    Ph = g[:, 0:1] * P[:, :, 0] + g[:, 1:2] * P[:, :, 1]
    s = g[:, 0] * Ph[:, 0] + g[:, 1] * Ph[:, 1] + var
    return x + Ph * (innov / s)[:, None], P - Ph[:, :, None] * (Ph / s[:, None])[:, None, :]


_TRUNCATE_MIN_ALPHA = -4.0
"""Below this α = (bound - value)/s_w the constraint holds with probability > 0.99997 and the
truncation (λ < 1.4e-4) is skipped."""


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


def _truncate(
    x: np.ndarray,
    P: np.ndarray,
    normal: np.ndarray,
    value: np.ndarray,
    bound: float,
    bound_std: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Impose ``value >= bound`` on states by truncating the Gaussian along ``normal``.

    ``value`` is an offset whose gradient w.r.t. the position is the unit ``normal``; see
    :func:`_truncate_moments`. Rows where the constraint holds by far are left unchanged.

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        normal: (k, 2) unit gradients n of ``value``.
        value: (k,) offsets.
        bound: Lower bound of ``value``.
        bound_std: Standard deviation of the bound (soft constraint).
    """
    s2 = np.maximum(_quad2(normal, P), 1e-12)
    act = np.flatnonzero(bound - value > _TRUNCATE_MIN_ALPHA * np.sqrt(s2 + bound_std**2))
    if act.size == 0:
        return x, P
    innov, var = _truncate_moments(s2[act], value[act], bound, bound_std)
    x, P = x.copy(), P.copy()
    x[act], P[act] = _correct_scalar(x[act], P[act], normal[act], innov, var)
    return x, P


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


_LOCUS_PASSES = (32,)
"""Nodes of the successive passes of :func:`_locus_moments`: the first spans the whole locus,
each next one the stretch where the previous found weight."""
_LOCUS_SPAN_LOGW = 12.0
"""Nodes whose log weight is within this of the largest delimit the next pass's stretch."""


def _to_sensor_frame(
    det: _Detection, rows: np.ndarray, pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(along, across, ux, uy): positions (k, 2) in the frames of the sensor of worlds rows."""
    g = np.take(det.packed, rows, axis=0)
    ux, uy = g[:, 3], g[:, 4]
    rx, ry = pos[:, 0] - g[:, 0], pos[:, 1] - g[:, 1]
    return rx * ux + ry * uy, ry * ux - rx * uy, ux, uy


def _rotate_cov(C: np.ndarray, ux: np.ndarray, uy: np.ndarray, inverse: bool) -> np.ndarray:
    """Rot C Rotᵀ for Rot = [[ux, -uy], [uy, ux]] (sensor to world), or Rotᵀ C Rot if inverse."""
    s = -uy if inverse else uy
    a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
    out = np.empty_like(C[:, :2, :2])
    out[:, 0, 0] = ux * ux * a - 2.0 * ux * s * b + s * s * d
    out[:, 1, 1] = s * s * a + 2.0 * ux * s * b + ux * ux * d
    out[:, 0, 1] = out[:, 1, 0] = ux * s * (a - d) + (ux * ux - s * s) * b
    return out


def _locus_moments(
    r: np.ndarray,
    r_std: np.ndarray,
    prior_mean: np.ndarray,
    prior_cov: np.ndarray,
    cfg: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and covariance of a disc centre after one echo, in the sensor frame.

    The range r places the centre on the locus of
    :func:`mecanav.perception.geometry.range_locus` (within the range noise across it). With
    the Gaussian prior N(prior_mean, prior_cov) the posterior lives on the locus with the
    density prior(c(s)) cos φ(s) per arc length s. It is integrated numerically over nodes
    spread uniformly along the locus: the first pass of :data:`_LOCUS_PASSES` over the whole of
    it, each further pass over the stretch in which the previous one found weight. The
    covariance adds the spread across the locus that the range noise leaves (σ_r cos φ along
    the range gradient) and the nodes' spacing (Δs²/12 along the locus).

    Args:
        r: (k,) ranges [m].
        r_std: (k,) range standard deviations [m].
        prior_mean: (k, 2) prior centre (along, across) [m].
        prior_cov: (k, 2, 2) prior covariance in the sensor frame [m²].
        cfg: Settings (obstacle radius, cone angle).

    Returns:
        (mean (k, 2), covariance (k, 2, 2)).
    """
    radius, fov = cfg.obstacle_radius_m, cfg.fov_rad
    inside_len, edge_len = range_locus_length(r, radius, fov)
    length = (inside_len + 2.0 * edge_len)[:, None]
    lo, hi = np.zeros_like(length), length
    var_r = r_std[:, None] ** 2
    # Inverse of the prior widened by the range noise, halved: the weight is exp(-m²/2).
    pa, pd = prior_cov[:, 0, 0:1] + var_r, prior_cov[:, 1, 1:2] + var_r
    pb = prior_cov[:, 0, 1:2]
    half_inv_det = 0.5 / (pa * pd - pb * pb)
    ia, ib, id_ = pd * half_inv_det, -2.0 * pb * half_inv_det, pa * half_inv_det
    ma, mc = prior_mean[:, 0:1], prior_mean[:, 1:2]
    for i, n_nodes in enumerate(_LOCUS_PASSES):
        step = (hi - lo) / n_nodes
        s = lo + step * (np.arange(n_nodes) + 0.5)
        along, across, u_a, u_c, cos_phi = range_locus(r, radius, fov, s)
        dx, dy = along - ma, across - mc
        q = ia * dx * dx + ib * dx * dy + id_ * dy * dy
        w = np.exp(np.min(q, axis=1, keepdims=True) - q) * cos_phi
        if i + 1 < len(_LOCUS_PASSES):
            wide = w >= math.exp(-_LOCUS_SPAN_LOGW) * np.max(w, axis=1, keepdims=True)
            lo = np.maximum(np.min(np.where(wide, s, np.inf), axis=1, keepdims=True) - step, 0.0)
            hi = np.minimum(
                np.max(np.where(wide, s, -np.inf), axis=1, keepdims=True) + step, length
            )
    w /= np.sum(w, axis=1, keepdims=True)
    mean_a, mean_c = np.sum(w * along, axis=1), np.sum(w * across, axis=1)
    da, dc = along - mean_a[:, None], across - mean_c[:, None]
    # Spread across the locus (range noise, along u) and along it (node spacing, along u⊥).
    k_u, k_t = var_r * cos_phi**2, step**2 / 12.0
    cov = np.empty((r.size, 2, 2))
    cov[:, 0, 0] = np.sum(w * (da * da + k_u * u_a * u_a + k_t * u_c * u_c), axis=1)
    cov[:, 1, 1] = np.sum(w * (dc * dc + k_u * u_c * u_c + k_t * u_a * u_a), axis=1)
    cov[:, 0, 1] = cov[:, 1, 0] = np.sum(w * (da * dc + (k_u - k_t) * u_a * u_c), axis=1)
    return np.stack([mean_a, mean_c], axis=1), cov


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


def _update_cone(
    x: np.ndarray, P: np.ndarray, rows: np.ndarray, det: _Detection, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Correct states with the echoes of ``det`` in ``rows`` through the cone model.

    Echoes from beyond ``locus_range_m``: first the echo's cone constraint (the disc meets the
    cone: edge offset <= R_ob), then an extended Kalman step with the cone range. Nearer ones,
    and those whose track's disc still misses the cone: there a disc may echo with its centre
    up to fov/2 + asin(R_ob/d) off the axis, the range is strongly nonlinear in the position
    over the prior's spread and a linearization at the prior mean can be far off. The
    posterior is then taken by numerical integration along the locus of centres that echo at
    that range (:func:`_locus_moments`), the rest of the state following by Gaussian
    conditioning (:func:`_condition_on_position`).
    """
    r, r_std = det.range_m[rows], det.range_std_m[rows]
    x_out, P_out = np.empty_like(x), np.empty_like(P)
    far = np.flatnonzero(r >= cfg.locus_range_m)
    near = np.flatnonzero(r < cfg.locus_range_m)
    if far.size:
        pose, axis = det.sensor_pose[rows[far]], det.axis[rows[far]]
        offset, normal = cone_edge_offset(pose, x[far, :2], cfg.fov_rad, axis)
        xt, Pt = _truncate(
            x[far], P[far], -normal, -offset, -cfg.obstacle_radius_m, cfg.cone_edge_std_m
        )
        x_out[far], P_out[far], ok = _update_range(xt, Pt, pose, axis, r[far], r_std[far] ** 2, cfg)
        near = np.concatenate([near, far[~ok]])
    if near.size:
        along, across, ux, uy = _to_sensor_frame(det, rows[near], x[near, :2])
        P_s = _rotate_cov(P[near, :2, :2], ux, uy, inverse=True)
        mean_s, cov_s = _locus_moments(
            r[near], r_std[near], np.stack([along, across], axis=1), P_s, cfg
        )
        g = np.take(det.packed, rows[near], axis=0)
        mean = np.empty_like(mean_s)
        mean[:, 0] = g[:, 0] + mean_s[:, 0] * ux - mean_s[:, 1] * uy
        mean[:, 1] = g[:, 1] + mean_s[:, 0] * uy + mean_s[:, 1] * ux
        cov = _rotate_cov(cov_s, ux, uy, inverse=False)
        x_out[near], P_out[near] = _condition_on_position(x[near], P[near], mean, cov)
    return x_out, P_out


def _kf_update(
    w: _Work, rows: np.ndarray, slot: np.ndarray, det: _Detection, cfg: PerceptionConfig
) -> None:
    """Update track ``slot[k]`` of world ``rows[k]`` with that world's detection (in place)."""
    flat = rows * w.capacity + slot
    x, P = w.gather(flat)
    if cfg.measurement_model == "cone":
        x, P = _update_cone(x, P, rows, det, cfg)
    else:
        x, P = _correct_position(x, P, det.centre(rows), det.cov(rows))
    w.xf[flat], w.Pf[flat] = x, P
    w.last_seen_s[rows, slot] = det.t_s
    w.n_readings[rows, slot] += 1


def _clear_cones(
    w: _Work, dets: list[_Detection], skips: list[np.ndarray], cfg: PerceptionConfig
) -> None:
    """Negative information: tracks a fired cone did not echo lie outside it (in place).

    For each sensor in turn, every valid track but that sensor's ``skip`` (N, T) in front of
    the sensor and nearer than its echo by max(5 σ_r, R_ob) (or than range_max_m without one) is
    truncated to "edge offset >= R_ob", a bound softened by ``cone_edge_std_m``. The valid
    tracks are gathered once, updated in that flat form and scattered back.
    """
    flat = np.flatnonzero(w.track_id >= 0)
    if flat.size == 0:
        return
    rows = flat // w.capacity
    x, P = w.gather(flat)
    for det, skip in zip(dets, skips, strict=True):
        eligible = ~np.take(skip, flat)
        act, innov, var, normal = _outside_cone(x, P, rows, eligible, det, cfg)
        if act.size:
            x[act], P[act] = _correct_scalar(x[act], P[act], normal, innov, var)
    w.xf[flat], w.Pf[flat] = x, P


def _outside_cone(
    x: np.ndarray,
    P: np.ndarray,
    rows: np.ndarray,
    eligible: np.ndarray,
    det: _Detection,
    cfg: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tracks (x, P) of worlds ``rows`` the cone of ``det`` constrains, and the constraint.

    Returns:
        (indices, innovations, variances, normals) of the equivalent scalar corrections.
    """
    radius = cfg.obstacle_radius_m
    g = np.take(det.packed, rows, axis=0)
    pose, axis = g[:, :3], g[:, 3:5]
    offset, normal = cone_edge_offset(pose, x[:, :2], cfg.fov_rad, axis)
    s2 = np.maximum(_quad2(normal, P), 1e-12)
    close = radius - offset > _TRUNCATE_MIN_ALPHA * np.sqrt(s2 + cfg.cone_edge_std_m**2)
    cand = np.flatnonzero(close & eligible & np.take(det.fired, rows))
    rel = x[cand, :2] - pose[cand, :2]
    ahead = rel[:, 0] * axis[cand, 0] + rel[:, 1] * axis[cand, 1] > 0.0
    limit = g[cand, 7]
    act = cand[ahead & (np.hypot(rel[:, 0], rel[:, 1]) - radius < limit)]
    innov, var = _truncate_moments(s2[act], offset[act], radius, cfg.cone_edge_std_m, cfg.miss_prob)
    return act, innov, var, normal[act]


def _crowded(w: _Work, det: _Detection, worlds: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """(k,) True where an existing track of world ``worlds[k]`` lies near its echo.

    Near: within ``birth_radius_m``. "centre": Euclidean distance to the detection centre.
    "cone": distance to the locus of centres that echo at that range.
    """
    k, slots = np.nonzero(w.track_id[worlds] >= 0)
    rows = worlds[k]
    near = np.zeros((worlds.size, w.track_id.shape[1]), dtype=bool)
    if rows.size == 0:
        return near[:, 0]
    pos = np.take(w.xf, rows * w.capacity + slots, axis=0)[:, :2]
    if cfg.measurement_model == "cone":
        along, across, _, _ = _to_sensor_frame(det, rows, pos)
        gap, _, _ = range_locus_distance(
            along, across, det.range_m[rows], cfg.obstacle_radius_m, cfg.fov_rad
        )
    else:
        delta = pos - det.centre(rows)
        gap = np.hypot(delta[:, 0], delta[:, 1])
    near[k, slots] = gap < cfg.birth_radius_m
    return np.any(near, axis=1)


def _velocity_prior(path_dir: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """Velocity covariance (k, 2, 2) of newborn tracks: σ across the path, σ_along along it."""
    across, along = cfg.init_velocity_std_m_s**2, cfg.init_velocity_along_std_m_s**2
    outer = path_dir[:, :, None] * path_dir[:, None, :]
    return along * outer + across * (np.eye(2) - outer)


def _birth_moments(
    det: _Detection, rows: np.ndarray, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame centre mean (k, 2) and covariance (k, 2, 2) of newborn "cone" tracks.

    The moments of the locus of centres that echo at the range
    (:func:`mecanav.perception.geometry.range_locus_moments`), plus the range noise along the
    beam: near the axis at range + R_ob far away, where the inside arc dominates; pulled in
    and widened close to the sensor, where a disc that echoes may sit up to
    fov/2 + asin(R_ob/d) off the axis.
    """
    g = np.take(det.packed, rows, axis=0)
    along, var_along, var_across, _ = range_locus_moments(
        g[:, 5], cfg.obstacle_radius_m, cfg.fov_rad
    )
    ux, uy = g[:, 3], g[:, 4]
    mean = np.stack([g[:, 0] + along * ux, g[:, 1] + along * uy], axis=1)
    return mean, beam_covariance(None, var_along + g[:, 6] ** 2, var_across, g[:, 3:5])


def _birth(
    w: _Work, det: _Detection, want: np.ndarray, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Start tracks at the echoes of the worlds where ``want``, in a free or stale slot.

    Returns:
        (rows, slots) of the new tracks.
    """
    t_s = det.t_s
    rows = np.flatnonzero(want)
    score = np.where(w.track_id[rows] >= 0, w.last_seen_s[rows], -np.inf)
    slot = np.argmin(score, axis=1)
    stale = score[np.arange(rows.size), slot] < t_s
    rows, slot = rows[stale], slot[stale]
    free = ~_crowded(w, det, rows, cfg)
    rows, slot = rows[free], slot[free]
    if rows.size == 0:
        return rows, slot
    w.track_id[rows, slot] = w.next_id[rows]
    w.next_id[rows] += 1
    P = np.zeros((rows.size, 4, 4))
    if cfg.measurement_model == "cone":
        centre, P[:, :2, :2] = _birth_moments(det, rows, cfg)
    else:
        centre, P[:, :2, :2] = det.centre(rows), det.cov(rows, birth=True)
    w.x[rows, slot] = np.concatenate([centre, np.zeros((rows.size, 2))], axis=1)
    P[:, 2:, 2:] = _velocity_prior(w.path_dir[rows], cfg)
    w.P[rows, slot] = P
    w.birth_s[rows, slot] = t_s
    w.last_seen_s[rows, slot] = t_s
    w.n_readings[rows, slot] = 1
    return rows, slot


def _assimilate(w: _Work, det: _Detection, cfg: PerceptionConfig) -> np.ndarray:
    """Associate, update or start tracks from one sensor's echoes (in place).

    Returns:
        (N, T) bool, the tracks this sensor's echo updated or started.
    """
    touched = np.zeros(w.track_id.shape, dtype=bool)
    if not np.any(det.has):
        return touched
    slot, assoc = _associate(w, det, cfg)
    rows = np.flatnonzero(assoc)
    if rows.size:
        _kf_update(w, rows, slot[rows], det, cfg)
        touched[rows, slot[rows]] = True
    if np.any(det.has & ~assoc):
        born_rows, born_slots = _birth(w, det, det.has & ~assoc, cfg)
        touched[born_rows, born_slots] = True
    return touched


def _expire(w: _Work, t_s: float, cfg: PerceptionConfig) -> None:
    """Delete tracks not seen for ``track_timeout_s`` (in place)."""
    stale = (w.track_id >= 0) & (t_s - w.last_seen_s > cfg.track_timeout_s)
    if np.any(stale):
        w.delete(stale)


def _merge(w: _Work, touched: np.ndarray, cfg: PerceptionConfig) -> None:
    """Drop the weaker of close duplicates and tracks whose covariance diverged (in place).

    Of two tracks closer than ``merge_radius_m`` the one with fewer readings (then the younger)
    goes. Only pairs with a track ``touched`` (N, T) in this update are compared: tracks that
    were only predicted keep their mutual distances but for their velocities' differences.
    """
    valid = w.track_id >= 0
    pos_var = np.maximum(w.P[..., 0, 0], w.P[..., 1, 1])
    drop = valid & ~(pos_var <= cfg.max_position_std_m**2)
    rows, slots = np.divmod(np.flatnonzero(touched & valid), w.capacity)
    if rows.size:
        dx = w.x[rows, :, 0] - w.x[rows, slots, 0][:, None]
        dy = w.x[rows, :, 1] - w.x[rows, slots, 1][:, None]
        other = np.arange(w.track_id.shape[1])[None, :] != slots[:, None]
        close = valid[rows] & other & (dx * dx + dy * dy < cfg.merge_radius_m**2)
        n_a, n_b = w.n_readings[rows, slots][:, None], w.n_readings[rows]
        id_a, id_b = w.track_id[rows, slots][:, None], w.track_id[rows]
        a_weaker = (n_a < n_b) | ((n_a == n_b) & (id_a > id_b))
        drop[rows, slots] |= np.any(close & a_weaker, axis=1)
        k, b = np.nonzero(close & ~a_weaker)
        drop[rows[k], b] = True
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
        return replace(state, t_s=t_s, path_dir=path, **fresh)
    w = _Work(state, path)
    dt_pred = 0.0 if np.isnan(state.t_pred_s) else t_s - state.t_pred_s
    _predict_valid(w, dt_pred, cfg.process_noise_m2_s3)
    r = np.where(fired_ns, r, np.nan)
    dets = _detections(r, fired_ns, np.asarray(pose_est, dtype=float), t_s, cfg, layout)
    touched = [_assimilate(w, det, cfg) for det in dets]
    if cfg.measurement_model == "cone":
        _clear_cones(w, dets, touched, cfg)
    _merge(w, np.any(touched, axis=0), cfg)
    _expire(w, t_s, cfg)
    return w.freeze(t_s, t_s)


def state_tracks(state: KalmanState, cfg: PerceptionConfig) -> Tracks:
    """Track table of a Kalman state, predicted to its time ``t_s``.

    Built without copying the state: where the state's prediction is current the table holds
    read-only views of its arrays; where it is lazy (``t_pred_s`` < ``t_s``) the positions are
    extrapolated and only the valid tracks' covariances are predicted. Empty slots hold NaN
    (0 for counts and direction), as the state keeps them.

    Args:
        state: Tracker state.
        cfg: Settings (process noise, direction thresholds).

    Returns:
        The tracks.
    """
    t = 0.0 if np.isnan(state.t_s) else state.t_s
    dt = 0.0 if np.isnan(state.t_pred_s) else t - state.t_pred_s
    velocity = state.x[..., 2:]
    if dt > 0.0:
        xf = state.x.reshape(-1, 4)
        position = np.empty((xf.shape[0], 2))
        np.add(xf[:, 0], dt * xf[:, 2], out=position[:, 0])
        np.add(xf[:, 1], dt * xf[:, 3], out=position[:, 1])
        position = _readonly(position.reshape(velocity.shape))
        covariance = _predicted_covariance(state, dt, cfg.process_noise_m2_s3)
    else:
        position, covariance = state.x[..., :2], state.P
    return Tracks(
        track_id=state.track_id,
        position_m=position,
        velocity_m_s=velocity,
        covariance=covariance,
        age_s=_readonly(t - state.birth_s),
        n_readings=state.n_readings,
        last_seen_s=state.last_seen_s,
        direction=_readonly(_direction(velocity, covariance, state.path_dir, cfg)),
    )


def _predicted_covariance(state: KalmanState, dt_s: float, q: float) -> np.ndarray:
    """(N, T, 4, 4) covariances of :func:`predict` over dt_s, NaN in empty slots, read-only."""
    n, cap = state.track_id.shape
    flat = np.flatnonzero(state.track_id >= 0)
    P = np.take(state.P.reshape(-1, 4, 4), flat, axis=0)
    x = np.empty((flat.size, 4))
    predict(x, P, dt_s, q)
    out = np.full((n * cap, 4, 4), np.nan)
    out[flat] = P
    return _readonly(out.reshape(n, cap, 4, 4))


def _direction(
    velocity: np.ndarray, covariance: np.ndarray, path_dir: np.ndarray, cfg: PerceptionConfig
) -> np.ndarray:
    """(N, T) int8 crossing direction, the rule of :func:`mecanav.perception.base.crossing_direction`.

    With n the path's left normal: +1 or -1 by the sign of n·v where |v| >= ``min_speed_m_s``
    and |n·v| > ``direction_sigma`` standard deviations of n·v, else 0 (and 0 for NaN, empty
    slots).
    """
    nx, ny = -path_dir[:, 1:2], path_dir[:, 0:1]
    vx, vy = velocity[..., 0], velocity[..., 1]
    cross = nx * vx + ny * vy
    decided = vx * vx + vy * vy >= cfg.min_speed_m_s**2
    if cfg.direction_sigma > 0.0:
        var = (
            nx * nx * covariance[..., 2, 2]
            + 2.0 * nx * ny * covariance[..., 2, 3]
            + ny * ny * covariance[..., 3, 3]
        )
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
        """The track table of ``state``."""
        return state_tracks(state, self.config)
