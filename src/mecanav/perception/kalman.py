"""Constant-velocity Kalman tracker over sonar detections ("kalman", the default method).

Each track carries a state (x, y, vx, vy) in the world frame and its covariance. Between
updates the state follows a constant-velocity model with white-acceleration process noise of
spectral density q: per axis F = [[1, dt], [0, 1]], Q = q [[dt³/3, dt²/2], [dt²/2, dt]].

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
- ``"cone"`` (default): the cone model of the sonar itself. The range is predicted for a disc
  at the track's position (d - R_ob inside the cone, the edge-ray hit near its edges) and
  corrected by an iterated extended Kalman step; near an edge the range grows steeply as the
  centre moves outward, so the lateral position is observed there. An echo also says that the
  disc meets the cone, a fired sensor that stays silent (or echoes farther than a track's
  predicted range by more than 3 σ_r) says that the other tracks' discs do not: both are
  imposed as inequality constraints by truncating the Gaussian along the edge normal, the
  edge softened by ``cone_edge_std_m``. With the two forward sensors a few centimetres apart,
  "seen by one, not the other" confines a crossing obstacle to a narrow band at a cone edge,
  which fixes its side and, over time, its speed. This relies on the cone edges being where the
  sensor model puts them; a real beam with a soft edge calls for a wider ``cone_edge_std_m``.
  Association uses the range innovation plus the edge excess of a disc outside the cone;
  births use σ_b widened by the disc's angular radius
  (:func:`mecanav.perception.geometry.disc_bearing_std`).

An unassociated detection starts a track (velocity 0 with standard deviation
``init_velocity_std_m_s`` across the path and ``init_velocity_along_std_m_s`` along it) unless
an existing track lies within ``birth_radius_m`` of it, which keeps a detection just outside the
gate from spawning duplicates. Of two tracks closer than ``merge_radius_m`` the one with fewer
readings is dropped. A track is deleted when not seen for ``track_timeout_s`` or when its
position standard deviation exceeds ``max_position_std_m``.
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
    crossing_direction,
    normalize_fired,
    register_tracker,
)
from mecanav.perception.geometry import (
    beam_covariance,
    cone_bearing_std,
    cone_edge_offset,
    cone_geometry,
    cone_range,
    disc_bearing_std,
)
from mecanav.sensing.sonar import sensor_poses

_EYE4 = np.eye(4)


@dataclass(frozen=True)
class KalmanState:
    """State of the Kalman tracker for N worlds with T track slots (world frame, SI).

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
    """Empty tracker state for ``n_worlds`` worlds with ``capacity`` slots each."""
    n, t = n_worlds, capacity
    return KalmanState(
        t_s=float("nan"),
        t_pred_s=float("nan"),
        track_id=np.full((n, t), -1, dtype=np.int64),
        x=np.zeros((n, t, 4)),
        P=np.broadcast_to(_EYE4, (n, t, 4, 4)).copy(),
        birth_s=np.zeros((n, t)),
        last_seen_s=np.zeros((n, t)),
        n_readings=np.zeros((n, t), dtype=np.int64),
        next_id=np.zeros(n, dtype=np.int64),
        path_dir=np.tile([1.0, 0.0], (n, 1)),
    )


def transition(dt_s: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity transition F (4, 4) and white-acceleration noise Q (4, 4) over dt_s."""
    F = _EYE4.copy()
    F[0, 2] = F[1, 3] = dt_s
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = q * dt_s**3 / 3.0
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt_s**2 / 2.0
    Q[2, 2] = Q[3, 3] = q * dt_s
    return F, Q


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

    def freeze(self, t_s: float, t_pred_s: float) -> KalmanState:
        """The frozen state holding these arrays."""
        return KalmanState(
            t_s=t_s,
            t_pred_s=t_pred_s,
            track_id=self.track_id,
            x=self.x,
            P=self.P,
            birth_s=self.birth_s,
            last_seen_s=self.last_seen_s,
            n_readings=self.n_readings,
            next_id=self.next_id,
            path_dir=self.path_dir,
        )


@dataclass(frozen=True)
class _Detection:
    """One sensor's readings in N worlds, as the update uses them."""

    fired: np.ndarray
    """(N,) bool, True where the sensor fired."""
    has: np.ndarray
    """(N,) bool, True where the sensor fired and heard an echo."""
    range_m: np.ndarray
    """(N,) range [m] (0 where none)."""
    range_std_m: np.ndarray
    """(N,) assumed range standard deviation [m]."""
    centre: np.ndarray
    """(N, 2) obstacle centre on the sensor axis at range + R_ob [m]."""
    cov: np.ndarray
    """(N, 2, 2) cone covariance of the centre [m²]."""
    birth_cov: np.ndarray
    """(N, 2, 2) position covariance of a track born from this detection [m²]."""
    sensor_pose: np.ndarray
    """(N, 3) sensor (x, y, axis heading) in the world."""
    t_s: float
    """Time of the readings [s]."""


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
    :func:`mecanav.perception.geometry.detection_covariance`, from one sensor-pose transform.
    """
    radius = cfg.obstacle_radius_m
    poses = sensor_poses(layout, pose)
    heading = poses[..., 2]
    dist = r + radius
    z = np.stack(
        [poses[..., 0] + dist * np.cos(heading), poses[..., 1] + dist * np.sin(heading)], -1
    )
    std = cfg.range_std(r)
    cone = cfg.measurement_model == "cone"
    bearing_std = (
        disc_bearing_std(cfg.fov_rad, r, radius) if cone else cone_bearing_std(cfg.fov_rad)
    )
    var_across = (dist * bearing_std) ** 2
    cov = beam_covariance(heading, std**2, var_across)
    # An obstacle entering a cone from the side echoes off the edge ray first, from a range up
    # to about R_ob longer than d - R_ob: the cone model widens the beam-wise spread of a birth.
    birth_var = std**2 + (0.5 * radius) ** 2 if cone else std**2
    birth_cov = beam_covariance(heading, birth_var, var_across) if cone else cov
    return [
        _Detection(
            fired=fired[:, s],
            has=np.isfinite(r[:, s]),
            range_m=np.nan_to_num(r[:, s]),
            range_std_m=np.nan_to_num(std[:, s], nan=1.0),
            centre=np.nan_to_num(z[:, s]),
            cov=np.nan_to_num(cov[:, s]),
            birth_cov=np.nan_to_num(birth_cov[:, s]),
            sensor_pose=poses[:, s],
            t_s=t_s,
        )
        for s in np.flatnonzero(np.any(fired, axis=0))
    ]


def predict(x: np.ndarray, P: np.ndarray, dt_s: float, q: float) -> None:
    """Propagate states (..., 4) and covariances (..., 4, 4) by dt_s, in place.

    F P Fᵀ is formed by adding dt times the velocity rows to the position rows, then dt times
    the velocity columns to the position columns; then Q is added.
    """
    if not dt_s > 0.0:
        return
    _, Q = transition(dt_s, q)
    x[..., :2] += dt_s * x[..., 2:]
    P[..., :2, :] += dt_s * P[..., 2:, :]
    P[..., :, :2] += dt_s * P[..., :, 2:]
    P += Q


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
    P: np.ndarray,
    pose: np.ndarray,
    r: np.ndarray,
    r_std: np.ndarray,
    cfg: PerceptionConfig,
) -> np.ndarray:
    """(k,) squared normalized distance of tracks (x, P) to echoes r under the cone model.

    The range innovation over its standard deviation, plus, for a disc predicted outside the
    cone, its edge offset beyond R_ob over that offset's standard deviation. Where the cone
    range is undefined the range is predicted as d - R_ob.
    """
    radius, pos = cfg.obstacle_radius_m, x[:, :2]
    h, grad, offset, normal = cone_geometry(pose, pos, radius, cfg.fov_rad)
    rel = pos - pose[:, :2]
    dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
    h = np.where(np.isfinite(h), h, dist - radius)
    grad = np.where(np.isfinite(grad), grad, rel / dist[:, None])
    excess = np.maximum(offset - radius, 0.0)
    var_r = _quad2(grad, P) + r_std**2
    var_o = _quad2(normal, P) + cfg.cone_edge_std_m**2
    return (r - h) ** 2 / var_r + excess**2 / var_o


def _associate(w: _Work, det: _Detection, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Nearest track for each world's detection, by the distance of the measurement model.

    Returns:
        (slot (N,) int, associated (N,) bool): the chosen slot and whether it lies in the gate.
    """
    rows, slots = np.nonzero((w.track_id >= 0) & det.has[:, None])
    d2 = np.full(w.track_id.shape, np.inf)
    if rows.size:
        x, P = w.x[rows, slots], w.P[rows, slots]
        if cfg.measurement_model == "cone":
            d2[rows, slots] = _cone_distance2(
                x, P, det.sensor_pose[rows], det.range_m[rows], det.range_std_m[rows], cfg
            )
        else:
            d2[rows, slots] = _centre_distance2(x, P, det.centre[rows], det.cov[rows])
    slot = np.argmin(d2, axis=1)
    best = np.take_along_axis(d2, slot[:, None], axis=1)[:, 0]
    return slot, det.has & (best <= cfg.gate_chi2)


def _correct(
    x: np.ndarray, P: np.ndarray, H: np.ndarray, innov: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of k states (k, 4), (k, 4, 4) with m measurements (Joseph form).

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        H: (k, m, 4) measurement Jacobians.
        innov: (k, m) innovations z - h(x).
        R: (k, m, m) measurement covariances.
    """
    Ht = np.swapaxes(H, 1, 2)
    K = P @ Ht @ np.linalg.inv(H @ P @ Ht + R)
    x_new = x + (K @ innov[:, :, None])[:, :, 0]
    I_KH = _EYE4 - K @ H
    P_new = I_KH @ P @ np.swapaxes(I_KH, 1, 2) + K @ R @ np.swapaxes(K, 1, 2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, 1, 2))


def _correct_scalar(
    x: np.ndarray, P: np.ndarray, h: np.ndarray, innov: np.ndarray, var: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman correction of k states with one scalar measurement each (Joseph form).

    With Ph = P h and s = hᵀ P h + var: K = Ph / s and
    P' = (I - K hᵀ) P (I - K hᵀ)ᵀ + K var Kᵀ = P - K Phᵀ - Ph Kᵀ + s K Kᵀ.

    Args:
        x: (k, 4) states.
        P: (k, 4, 4) covariances.
        h: (k, 4) measurement Jacobian rows.
        innov: (k,) innovations z - h(x).
        var: (k,) measurement variances.
    """
    Ph = (P @ h[:, :, None])[:, :, 0]
    s = np.sum(h * Ph, axis=1) + var
    K = Ph / s[:, None]
    KPh = K[:, :, None] * Ph[:, None, :]
    P_new = P - KPh - np.swapaxes(KPh, 1, 2) + s[:, None, None] * K[:, :, None] * K[:, None, :]
    return x + K * innov[:, None], P_new


def _position_row(grad: np.ndarray) -> np.ndarray:
    """Jacobian rows (k, 4) of a function of the position with gradient grad (k, 2)."""
    return np.concatenate([grad, np.zeros_like(grad)], axis=1)


_TRUNCATE_MIN_ALPHA = -4.0
"""Below this α = (bound - value)/s_w the constraint holds with probability > 0.99997 and the
truncation (λ < 1.4e-4) is skipped."""


def _truncate_moments(
    s2: np.ndarray, value: np.ndarray, bound: float, bound_std: float
) -> tuple[np.ndarray, np.ndarray]:
    """Equivalent scalar measurement (innovation, variance) of a soft truncation value >= bound.

    With m = value, s² its variance and a soft bound b ~ N(bound, bound_std²), the difference
    w = value - b has variance s_w² = s² + bound_std²; truncated to w >= 0 it has mean shift
    s_w λ and variance s_w² (1 + α λ - λ²), α = (bound - m)/s_w, λ = φ(α)/(1 - Φ(α)) (Simon
    and Simon, "Constrained Kalman filtering via density function truncation", 2010). The value
    follows with the regression factor s²/s_w². A Kalman correction with the returned innovation
    and variance moves it to exactly those moments.
    """
    sw2 = s2 + bound_std**2
    sw = np.sqrt(sw2)
    alpha = (bound - value) / sw
    lam = math.sqrt(2.0 / math.pi) / special.erfcx(alpha / math.sqrt(2.0))
    gain = s2 / sw2
    keep = np.clip(1.0 - gain * (lam * lam - alpha * lam), 1e-6, 1.0 - 1e-9)
    var = s2 * keep / (1.0 - keep)
    return gain * sw * lam * (s2 + var) / s2, var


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
    x[act], P[act] = _correct_scalar(x[act], P[act], _position_row(normal[act]), innov, var)
    return x, P


def _update_centre(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Correct states with detection centres z (k, 2) of covariance R (k, 2, 2)."""
    H = np.broadcast_to(np.eye(2, 4), (x.shape[0], 2, 4))
    return _correct(x, P, H, z - x[:, :2], R)


def _update_range(
    x: np.ndarray,
    P: np.ndarray,
    pose: np.ndarray,
    r: np.ndarray,
    var: np.ndarray,
    cfg: PerceptionConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Iterated extended Kalman correction with cone-model ranges r (k,) of variance var (k,).

    Returns:
        (states, covariances, ok): ``ok`` False where the predicted range is undefined at the
        last iterate; those rows are returned unchanged.
    """
    x_i, P_i, ok = x, P, np.ones(x.shape[0], dtype=bool)
    for _ in range(cfg.range_iterations):
        h, grad = cone_range(pose, x_i[:, :2], cfg.obstacle_radius_m, cfg.fov_rad)
        ok = np.isfinite(h)
        H = _position_row(np.nan_to_num(grad))
        innov = r - np.nan_to_num(h) - np.sum(H * (x - x_i), axis=1)
        x_new, P_i = _correct_scalar(x, P, H, np.where(ok, innov, 0.0), var)
        x_i = np.where(ok[:, None], x_new, x_i)
    return x_i, np.where(ok[:, None, None], P_i, P), ok


def _update_cone(
    x: np.ndarray, P: np.ndarray, rows: np.ndarray, det: _Detection, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Correct states with the echoes of ``det`` in ``rows`` through the cone model.

    First the echo's cone constraint (the disc meets the cone: edge offset <= R_ob), then the
    range; where the predicted range stays undefined the centre measurement is used instead.
    """
    pose = det.sensor_pose[rows]
    offset, normal = cone_edge_offset(pose, x[:, :2], cfg.fov_rad)
    x, P = _truncate(x, P, -normal, -offset, -cfg.obstacle_radius_m, cfg.cone_edge_std_m)
    x_r, P_r, ok = _update_range(x, P, pose, det.range_m[rows], det.range_std_m[rows] ** 2, cfg)
    if np.all(ok):
        return x_r, P_r
    x_c, P_c = _update_centre(x, P, det.centre[rows], det.cov[rows])
    return np.where(ok[:, None], x_r, x_c), np.where(ok[:, None, None], P_r, P_c)


def _kf_update(
    w: _Work, rows: np.ndarray, slot: np.ndarray, det: _Detection, cfg: PerceptionConfig
) -> None:
    """Update track ``slot[k]`` of world ``rows[k]`` with that world's detection (in place)."""
    x, P = w.x[rows, slot], w.P[rows, slot]
    if cfg.measurement_model == "cone":
        x, P = _update_cone(x, P, rows, det, cfg)
    else:
        x, P = _update_centre(x, P, det.centre[rows], det.cov[rows])
    w.x[rows, slot], w.P[rows, slot] = x, P
    w.last_seen_s[rows, slot] = det.t_s
    w.n_readings[rows, slot] += 1


def _clear_cone(w: _Work, det: _Detection, skip: np.ndarray, cfg: PerceptionConfig) -> None:
    """Negative information: tracks a fired cone did not echo lie outside it (in place).

    Every valid track but ``skip`` (N, T) in front of the sensor and nearer than the echo (or
    than range_max_m without one) by 3 σ_r is truncated to "edge offset >= R_ob", a bound
    softened by ``cone_edge_std_m``.
    """
    rows, slots = np.nonzero((w.track_id >= 0) & det.fired[:, None] & ~skip)
    if rows.size == 0:
        return
    radius, pose, pos = cfg.obstacle_radius_m, det.sensor_pose[rows], w.x[rows, slots, :2]
    offset, normal = cone_edge_offset(pose, pos, cfg.fov_rad)
    rel = pos - pose[:, :2]
    ahead = rel[:, 0] * np.cos(pose[:, 2]) + rel[:, 1] * np.sin(pose[:, 2]) > 0.0
    limit = np.where(det.has, det.range_m - 3.0 * det.range_std_m, cfg.range_max_m)[rows]
    n0, n1 = normal[:, 0], normal[:, 1]
    Pp = w.P[rows, slots, :2, :2]
    s2 = n0 * n0 * Pp[:, 0, 0] + 2.0 * n0 * n1 * Pp[:, 0, 1] + n1 * n1 * Pp[:, 1, 1]
    close = radius - offset > _TRUNCATE_MIN_ALPHA * np.sqrt(s2 + cfg.cone_edge_std_m**2)
    act = np.flatnonzero(close & ahead & (np.hypot(rel[:, 0], rel[:, 1]) - radius < limit))
    if act.size == 0:
        return
    rows, slots = rows[act], slots[act]
    innov, var = _truncate_moments(
        np.maximum(s2[act], 1e-12), offset[act], radius, cfg.cone_edge_std_m
    )
    w.x[rows, slots], w.P[rows, slots] = _correct_scalar(
        w.x[rows, slots], w.P[rows, slots], _position_row(normal[act]), innov, var
    )


def _crowded(w: _Work, det: _Detection, want: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """(N,) True where ``want`` and an existing track lies within ``birth_radius_m`` of the echo.

    "centre": Euclidean distance to the detection centre. "cone": the track's distance from
    the sensor within birth_radius_m of range + R_ob, and its disc at most birth_radius_m
    outside the cone.
    """
    rows, slots = np.nonzero((w.track_id >= 0) & want[:, None])
    near = np.zeros(w.track_id.shape, dtype=bool)
    if rows.size == 0:
        return near[:, 0]
    pos = w.x[rows, slots, :2]
    if cfg.measurement_model == "cone":
        pose, radius = det.sensor_pose[rows], cfg.obstacle_radius_m
        rel = pos - pose[:, :2]
        gap = np.abs(np.hypot(rel[:, 0], rel[:, 1]) - radius - det.range_m[rows])
        offset, _ = cone_edge_offset(pose, pos, cfg.fov_rad)
        gap = np.maximum(gap, offset - radius)
    else:
        delta = pos - det.centre[rows]
        gap = np.hypot(delta[:, 0], delta[:, 1])
    near[rows, slots] = gap < cfg.birth_radius_m
    return np.any(near, axis=1)


def _velocity_prior(path_dir: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """Velocity covariance (k, 2, 2) of newborn tracks: σ across the path, σ_along along it."""
    across, along = cfg.init_velocity_std_m_s**2, cfg.init_velocity_along_std_m_s**2
    outer = path_dir[:, :, None] * path_dir[:, None, :]
    return along * outer + across * (np.eye(2) - outer)


def _birth(
    w: _Work, det: _Detection, want: np.ndarray, cfg: PerceptionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Start tracks at the detection centres where ``want``, in a free or stale slot.

    Returns:
        (rows, slots) of the new tracks.
    """
    t_s = det.t_s
    score = np.where(w.track_id >= 0, w.last_seen_s, -np.inf)
    slot = np.argmin(score, axis=1)
    stale = np.take_along_axis(score, slot[:, None], axis=1)[:, 0] < t_s
    want = want & stale
    rows = np.flatnonzero(want & ~_crowded(w, det, want, cfg))
    slot = slot[rows]
    if rows.size == 0:
        return rows, slot
    w.track_id[rows, slot] = w.next_id[rows]
    w.next_id[rows] += 1
    w.x[rows, slot] = np.concatenate([det.centre[rows], np.zeros((rows.size, 2))], axis=1)
    P = np.zeros((rows.size, 4, 4))
    P[:, :2, :2] = det.birth_cov[rows]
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
    w.track_id[(w.track_id >= 0) & (t_s - w.last_seen_s > cfg.track_timeout_s)] = -1


def _merge(w: _Work, cfg: PerceptionConfig) -> None:
    """Drop the weaker of close duplicates and tracks whose covariance diverged (in place).

    Of two tracks closer than ``merge_radius_m`` the one with fewer readings (then the younger)
    goes.
    """
    valid = w.track_id >= 0
    px, py = w.x[..., 0], w.x[..., 1]
    dx, dy = px[:, :, None] - px[:, None, :], py[:, :, None] - py[:, None, :]
    close = valid[:, :, None] & valid[:, None, :] & (dx * dx + dy * dy < cfg.merge_radius_m**2)
    n_a, n_b = w.n_readings[:, :, None], w.n_readings[:, None, :]
    weaker = (n_a < n_b) | ((n_a == n_b) & (w.track_id[:, :, None] > w.track_id[:, None, :]))
    merged = np.any(close & weaker, axis=2)
    pos_var = np.maximum(w.P[..., 0, 0], w.P[..., 1, 1])
    diverged = ~(pos_var <= cfg.max_position_std_m**2)
    w.track_id[valid & (merged | diverged)] = -1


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
    """Pure Kalman tracker update; see :meth:`mecanav.perception.base.Tracker.update`."""
    dt = 0.0 if np.isnan(state.t_s) else float(t_s) - state.t_s
    if dt < 0.0:
        raise ValueError(f"t_s: must not decrease (got {t_s} after {state.t_s})")
    r = np.asarray(ranges, dtype=float)
    fired_ns = normalize_fired(fired, r.shape[0], r.shape[1])
    r = np.where(fired_ns, r, np.nan)
    w = _Work(state, np.asarray(path_dir, dtype=float))
    t_pred = state.t_pred_s
    if np.any(fired_ns):
        t_pred = float(t_s)
        dt_pred = 0.0 if np.isnan(state.t_pred_s) else t_pred - state.t_pred_s
        predict(w.x, w.P, dt_pred, cfg.process_noise_m2_s3)
        pose = np.asarray(pose_est, dtype=float)
        dets = _detections(r, fired_ns, pose, t_pred, cfg, layout)
        touched = [_assimilate(w, det, cfg) for det in dets]
        if cfg.measurement_model == "cone":
            for det, skip in zip(dets, touched, strict=True):
                _clear_cone(w, det, skip, cfg)
        _merge(w, cfg)
    _expire(w, float(t_s), cfg)
    return w.freeze(float(t_s), t_pred)


def state_tracks(state: KalmanState, cfg: PerceptionConfig) -> Tracks:
    """Track table of a Kalman state at its time ``t_s``; empty slots hold NaN (0 for counts
    and direction)."""
    valid = state.track_id >= 0
    v2, v4 = valid[..., None], valid[..., None, None]
    t = 0.0 if np.isnan(state.t_s) else state.t_s
    x, P = state.x.copy(), state.P.copy()
    if not np.isnan(state.t_pred_s):
        predict(x, P, t - state.t_pred_s, cfg.process_noise_m2_s3)
    velocity = np.where(v2, x[..., 2:], np.nan)
    direction = crossing_direction(np.where(v2, velocity, 0.0), state.path_dir, cfg.min_speed_m_s)
    return Tracks(
        track_id=state.track_id.copy(),
        position_m=np.where(v2, x[..., :2], np.nan),
        velocity_m_s=velocity,
        covariance=np.where(v4, P, np.nan),
        age_s=np.where(valid, t - state.birth_s, np.nan),
        n_readings=np.where(valid, state.n_readings, 0),
        last_seen_s=np.where(valid, state.last_seen_s, np.nan),
        direction=np.where(valid, direction, 0).astype(np.int8),
    )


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

    def with_config(self, **changes: Any) -> KalmanTracker:
        """A tracker with some settings changed."""
        return KalmanTracker(replace(self.config, **changes), self.layout)
