"""Common interface of the obstacle trackers: track table, configuration, registry.

A tracker turns sonar ranges into a fixed-capacity table of obstacle tracks per world. Every
array has a leading batch axis of N independent worlds and a track axis of capacity T; empty
slots carry ``track_id == -1``. A tracker is a thin object around pure functions: ``init``
returns a frozen state of arrays, ``update`` returns a new state and never mutates its input,
and ``tracks`` reads the public :class:`Tracks` table out of a state.

Trackers are registered by name with :func:`register_tracker` and built with
:func:`make_tracker`; importing :mod:`mecanav.perception` registers the built-in ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np

POSE_SOURCES = ("true", "odometry")
"""Accepted values of :attr:`PerceptionConfig.pose_source`."""
MEASUREMENT_MODELS = ("cone", "centre")
"""Accepted values of :attr:`PerceptionConfig.measurement_model`."""


@dataclass(frozen=True)
class Tracks:
    """Obstacle tracks of N worlds with a fixed capacity of T slots each, world frame, SI.

    Attributes:
        track_id: (N, T) int64 track identifiers, -1 for an empty slot; unique within a world and
            increasing with the order of birth.
        position_m: (N, T, 2) estimated obstacle centre [m].
        velocity_m_s: (N, T, 2) estimated obstacle velocity [m/s] (0 while unknown).
        covariance: (N, T, 4, 4) covariance of (x, y, vx, vy); NaN for methods without one.
        age_s: (N, T) time since the track's birth [s].
        n_readings: (N, T) int64 number of sonar readings the track has absorbed.
        last_seen_s: (N, T) time of the track's latest reading [s].
        direction: (N, T) int8 crossing direction relative to the path direction: +1 when
            cross(path_dir, v) > 0 (the obstacle moves right to left, toward the path's left
            side), -1 for left to right, 0 when unknown, too slow or static.
    """

    track_id: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    covariance: np.ndarray
    age_s: np.ndarray
    n_readings: np.ndarray
    last_seen_s: np.ndarray
    direction: np.ndarray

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
        (N, T) int8: +1 right to left (cross(path_dir, v) > 0), -1 left to right, 0 otherwise.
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


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of the obstacle trackers and of the pose they work from (``[perception]``).

    The sensor model (``range_std_m``, ``range_noise_frac``, ``range_quantization_m``,
    ``fov_deg``) is the tracker's belief about the sonars; by default it matches the HC-SR04
    figures of the sonar simulator (15 degree cone, 3 mm resolution).
    """

    method: str = "kalman"
    """Tracker name, see :func:`available_trackers`."""
    obstacle_radius_m: float = 0.15
    """Known obstacle radius R_ob [m] (the paper); the centre lies at range + R_ob."""
    max_tracks: int = 8
    """Track capacity T per world."""
    fov_deg: float = 15.0
    """Full opening angle of a sonar cone [deg] (HC-SR04 datasheet)."""
    range_std_m: float = 0.003
    """Range noise standard deviation assumed by the trackers, constant part [m]."""
    range_noise_frac: float = 0.01
    """Range noise standard deviation assumed by the trackers, part proportional to range."""
    range_quantization_m: float = 0.003
    """Range resolution [m]; adds q²/12 to the range variance (HC-SR04 datasheet)."""
    range_max_m: float = 4.0
    """Longest range a sonar reports [m] (HC-SR04 datasheet); no echo means nothing nearer."""
    range_min_m: float = 0.02
    """Shortest range a sonar reports [m] (HC-SR04 datasheet): a disc nearer than this to a
    sensor gives no echo, so the sensor's silence says nothing about it."""
    gate_m: float = 0.4
    """two_point: association gate radius at zero speed [m]; grows by speed·dt."""
    measurement_model: str = "cone"
    """kalman: "cone" corrects with the range through the sonar's cone model, "centre" with the
    detection centre and its cone covariance only."""
    cone_edge_std_m: float = 0.02
    """kalman "cone": standard deviation of the cone-edge pseudo-measurements [m]."""
    miss_prob: float = 0.1
    """kalman "cone": probability that a sonar misses an obstacle inside its cone (dropouts,
    weak echoes); it softens what a silent sensor says. Tuned with the benchmark: 0 is best
    for a sonar that never misses, but one dropout in 20 then breaks tracks apart; 0.1 keeps
    the crossing speed error near 0.02 m/s either way."""
    locus_range_m: float = 1.2
    """kalman "cone": echoes nearer than this update the track by integration along the locus of
    disc centres that echo at that range, not by a linearized range [m]. Near the sensor a disc
    covers the cone (R_ob / sin(fov/2) = 1.15 m for the defaults) and may echo with its centre
    far off the axis, where a linearization at the prior mean goes wrong."""
    range_iterations: int = 1
    """kalman "cone": Gauss-Newton iterations of the range update (1 = extended Kalman)."""
    gate_chi2: float = 9.21
    """kalman: association gate on the squared Mahalanobis distance (9.21: 99% of chi² with 2
    degrees of freedom, the "centre" model; about 3 σ of the range innovation for "cone")."""
    process_noise_m2_s3: float = 0.002
    """kalman: white-acceleration spectral density q [m²/s³]. Tuned with the benchmark: a
    crossing's lateral position goes unobserved while it is well inside both forward cones,
    and a small q carries the velocity across; q = 0.01 doubles the speed error there, at the
    price of a slower response (the velocity standard deviation grows by sqrt(q) per √s)."""
    init_velocity_std_m_s: float = 0.5
    """kalman: velocity standard deviation of a newborn track across the path [m/s]."""
    init_velocity_along_std_m_s: float = 0.5
    """kalman: velocity standard deviation of a newborn track along the path [m/s]; below
    ``init_velocity_std_m_s`` it encodes the paper's assumption that obstacles cross the path
    perpendicularly."""
    max_position_std_m: float = 1.0
    """kalman: delete a track whose position standard deviation exceeds this [m]."""
    birth_radius_m: float = 0.4
    """kalman: no track is born within this distance of an existing track [m] (see
    crowd_stale_s)."""
    merge_radius_m: float = 0.2
    """kalman: of two tracks closer than this, the one seen less recently (then the one with
    fewer readings) is dropped [m]."""
    crowd_stale_s: float = 0.25
    """kalman: an unassociated echo within birth_radius_m of a track seen within this time is
    dropped (a duplicate from just outside the gate); of a track not seen for longer, it
    re-acquires the track, widening its position covariance and updating it [s]. A track
    that coasted through a blind sector may come back off its obstacle and overconfident, out
    of the gate of that obstacle's echoes: dropping them would leave it coasting until it
    times out, and a new track would lose its velocity."""
    track_timeout_s: float = 2.5
    """Delete a track not seen for this long [s]. 2.5 s carries a crossing obstacle across the
    unobserved sector between the forward and the ±45° cones; with 1 s its track breaks up
    there and the new track starts without a velocity."""
    min_dt_s: float = 0.3
    """two_point: smallest time between the two detections of a velocity estimate [s]."""
    min_speed_m_s: float = 0.05
    """Tracks slower than this report direction 0 (static) [m/s]."""
    direction_sigma: float = 1.0
    """kalman: a direction is reported only when the cross-path velocity exceeds this many of
    its standard deviations; below, 0 (unknown). 1 cuts the ticks with a wrong direction on
    the benchmark's crossings from about 6% to under 1%."""
    pose_source: str = "true"
    """Pose given to the tracker: "true" (simulator pose) or "odometry" (dead reckoning)."""
    encoder_noise_std_rad_s: float = 0.0
    """Standard deviation of the wheel-encoder speed noise used by odometry [rad/s]."""

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or not self.method:
            raise ValueError(f"method: must be a non-empty string (got {self.method!r})")
        if self.pose_source not in POSE_SOURCES:
            raise ValueError(
                f"pose_source: must be one of {POSE_SOURCES} (got {self.pose_source!r})"
            )
        if self.measurement_model not in MEASUREMENT_MODELS:
            raise ValueError(
                f"measurement_model: must be one of {MEASUREMENT_MODELS} "
                f"(got {self.measurement_model!r})"
            )
        if not isinstance(self.max_tracks, int) or isinstance(self.max_tracks, bool):
            raise ValueError(f"max_tracks: must be an integer (got {self.max_tracks!r})")
        if self.max_tracks < 1:
            raise ValueError(f"max_tracks: must be >= 1 (got {self.max_tracks})")
        if not isinstance(self.range_iterations, int) or self.range_iterations < 1:
            raise ValueError(
                f"range_iterations: must be an integer >= 1 (got {self.range_iterations!r})"
            )
        if not 0.0 <= self.miss_prob < 1.0:
            raise ValueError(f"miss_prob: must be in [0, 1) (got {self.miss_prob})")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"fov_deg: must be in (0, 180) (got {self.fov_deg})")
        self._check_positive()
        self._check_non_negative()
        if not self.range_min_m < self.range_max_m:
            raise ValueError(
                f"range_min_m: must be < range_max_m (got {self.range_min_m} >= {self.range_max_m})"
            )

    def _check_positive(self) -> None:
        for name in (
            "obstacle_radius_m",
            "range_max_m",
            "cone_edge_std_m",
            "gate_m",
            "gate_chi2",
            "init_velocity_std_m_s",
            "init_velocity_along_std_m_s",
            "max_position_std_m",
            "track_timeout_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0 (got {value})")

    def _check_non_negative(self) -> None:
        for name in (
            "range_std_m",
            "range_noise_frac",
            "range_quantization_m",
            "range_min_m",
            "process_noise_m2_s3",
            "birth_radius_m",
            "locus_range_m",
            "merge_radius_m",
            "crowd_stale_s",
            "min_dt_s",
            "min_speed_m_s",
            "direction_sigma",
            "encoder_noise_std_rad_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0 (got {value})")

    @property
    def fov_rad(self) -> float:
        """Full cone opening angle [rad]."""
        return math.radians(self.fov_deg)

    def range_std(self, ranges_m: np.ndarray) -> np.ndarray:
        """Assumed range standard deviation [m] for each range [m], same shape.

        σ = range_std_m + range_noise_frac · r (as the sonar simulator draws it), combined in
        quadrature with the quantization's q/√12.
        """
        sigma = self.range_std_m + self.range_noise_frac * np.asarray(ranges_m, dtype=float)
        return np.sqrt(sigma**2 + self.range_quantization_m**2 / 12.0)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of all configurable fields."""
        return tuple(f.name for f in fields(cls))


@runtime_checkable
class Tracker(Protocol):
    """An obstacle tracker over N worlds: pure functions of a frozen state."""

    name: str
    config: PerceptionConfig

    def init(self, n_worlds: int) -> Any:
        """Empty state for ``n_worlds`` worlds."""
        ...

    def update(
        self,
        state: Any,
        t_s: float,
        ranges: np.ndarray,
        fired: np.ndarray,
        pose_est: np.ndarray,
        path_dir: np.ndarray,
    ) -> Any:
        """New state after the readings of time ``t_s``.

        Args:
            state: State from :meth:`init` or a previous :meth:`update`.
            t_s: Time of the readings [s], not earlier than the previous update.
            ranges: (N, S) ranges [m], NaN for no echo; read only where ``fired``.
            fired: (S,) or (N, S) bool, the sensors that produced a reading at ``t_s``.
            pose_est: (N, 3) robot pose (x, y, theta) the readings are placed with.
            path_dir: (N, 2) unit direction of the path, for the crossing direction.
        """
        ...

    def tracks(self, state: Any) -> Tracks:
        """The track table of a state."""
        ...


TrackerFactory = Callable[..., Tracker]
_REGISTRY: dict[str, TrackerFactory] = {}


def register_tracker(name: str) -> Callable[[TrackerFactory], TrackerFactory]:
    """Class decorator that registers a tracker factory under ``name``.

    The factory is called as ``factory(config, layout)``.

    Raises:
        ValueError: If ``name`` is already registered.
    """

    def decorate(factory: TrackerFactory) -> TrackerFactory:
        if name in _REGISTRY and _REGISTRY[name] is not factory:
            raise ValueError(f"name: tracker already registered (got {name!r})")
        _REGISTRY[name] = factory
        return factory

    return decorate


def available_trackers() -> tuple[str, ...]:
    """Names of the registered trackers, sorted."""
    return tuple(sorted(_REGISTRY))


def default_layout() -> Any:
    """The paper's six-sonar layout (``mecanav.sensing.sonar.SonarLayout.paper()``)."""
    from mecanav.sensing.sonar import SonarLayout

    return SonarLayout.paper()


def make_tracker(
    name: str | None = None, config: PerceptionConfig | None = None, layout: Any = None
) -> Tracker:
    """Build a registered tracker.

    Args:
        name: Tracker name; ``None`` takes ``config.method``.
        config: Settings; defaults to ``PerceptionConfig()``.
        layout: Sonar layout with ``mount_angle_rad``, ``pointing_angle_rad`` and
            ``mount_radius_m``; defaults to the paper's layout.

    Returns:
        The tracker.

    Raises:
        ValueError: For an unknown name, listing the available ones.
    """
    cfg = PerceptionConfig() if config is None else config
    key = cfg.method if name is None else name
    if key not in _REGISTRY:
        names = ", ".join(available_trackers())
        raise ValueError(f"method: unknown tracker, available: {names} (got {key!r})")
    return _REGISTRY[key](cfg, default_layout() if layout is None else layout)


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
