"""Options of the Kalman tracker (``[perception] method = "kalman"``).

The sensor model (``range_std_m``, ``range_noise_frac``, ``range_quantization_m``,
``fov_deg``, ``range_min_m``, ``range_max_m``) is the tracker's belief about the sonars; by
default it matches the HC-SR04 figures of the sonar simulator (15 degree cone, 3 mm
resolution, 2 cm to 4 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.bounds import bounded, check_bounds
from mecanav.perception.config import SonarTrackerOptions

MEASUREMENT_MODELS = ("cone", "centre")
"""Accepted values of :attr:`KalmanOptions.measurement_model`."""
EXTENTS = ("fixed", "estimated")
"""Accepted values of :attr:`KalmanOptions.extent`."""


@dataclass(frozen=True)
class KalmanOptions(SonarTrackerOptions):
    """Settings of the constant-velocity Kalman tracker (see :mod:`mecanav.perception.kalman`)."""

    fov_deg: float = 15.0
    """Full opening angle of a sonar cone [deg] (HC-SR04 datasheet)."""
    range_std_m: float = 0.003
    """Range noise standard deviation assumed by the tracker, constant part [m]."""
    range_noise_frac: float = 0.01
    """Range noise standard deviation assumed by the tracker, part proportional to range."""
    range_quantization_m: float = 0.003
    """Range resolution [m]; adds q²/12 to the range variance (HC-SR04 datasheet)."""
    range_max_m: float = 4.0
    """Longest range a sonar reports [m] (HC-SR04 datasheet); no echo means nothing nearer."""
    range_min_m: float = 0.02
    """Shortest range a sonar reports [m] (HC-SR04 datasheet): a disc nearer than this to a
    sensor gives no echo, so the sensor's silence says nothing about it."""
    measurement_model: str = "cone"
    """"cone" corrects with the range through the sonar's cone model, "centre" with the
    detection centre and its cone covariance only."""
    cone_edge_std_m: float = 0.02
    """"cone": standard deviation of the cone-edge pseudo-measurements [m]."""
    miss_prob: float = 0.1
    """"cone": probability that a sonar misses an obstacle inside its cone (dropouts, weak
    echoes); it softens what a silent sensor says. Tuned with the benchmark: 0 is best for a
    sonar that never misses, but one dropout in 20 then breaks tracks apart; 0.1 keeps the
    crossing speed error near 0.02 m/s either way."""
    locus_range_m: float = 1.2
    """"cone": echoes nearer than this update the track by integration along the locus of
    disc centres that echo at that range, not by a linearized range [m]. Near the sensor a disc
    covers the cone (R_ob / sin(fov/2) = 1.15 m for the defaults) and may echo with its centre
    far off the axis, where a linearization at the prior mean goes wrong."""
    range_iterations: int = 1
    """"cone": Gauss-Newton iterations of the range update (1 = extended Kalman)."""
    gate_chi2: float = 9.21
    """Association gate on the squared Mahalanobis distance (9.21: 99% of chi² with 2 degrees
    of freedom, the "centre" model; about 3 σ of the range innovation for "cone")."""
    gate_along_offset: bool = False
    """"cone": measure the gate's variance along the track's offset from the nearest point of
    the echo's locus rather than along the locus' normal there. The two differ only past an
    arc's end (a centre off the cone's side); there the normal's variance lets a track wide
    across the beam take echoes far along it. Off by default: with the assumed radius wrong
    for most discs, the stricter gate gave no fewer contacts (see docs/perception.md)."""
    process_noise_m2_s3: float = 0.002
    """White-acceleration spectral density q [m²/s³]. Tuned with the benchmark: a crossing's
    lateral position goes unobserved while it is well inside both forward cones, and a small q
    carries the velocity across; q = 0.01 doubles the speed error there, at the price of a
    slower response (the velocity standard deviation grows by sqrt(q) per √s)."""
    maneuver_chi2: float = bounded(1e12, "(0, 1e12]")
    """Maneuver detection: an echo whose squared normalized distance from its track (the
    gate's distance, without its second look) exceeds this first adds the process noise of
    ``maneuver_noise_m2_s3`` over ``maneuver_window_s`` to the track's covariance, then
    updates it [-]. The added position-velocity covariance lets the echo correct the velocity
    (a disc that turned round flips its velocity instead of decaying it through zero). 1e12:
    off."""
    maneuver_noise_m2_s3: float = bounded(0.1, "[0, 100]", "m²/s³")
    """White-acceleration spectral density of the maneuver's added noise [m²/s³]."""
    maneuver_window_s: float = bounded(1.0, "(0, 10]", "s")
    """Time over which the maneuver's noise is added (as a prediction over it would) [s]."""
    coast_noise_factor: float = bounded(1.0, "[1, 1000]")
    """Coasting inflation: a track that took no echo for longer than ``coast_after_s`` is
    predicted with this many times ``process_noise_m2_s3`` (1: off) [-]. It is applied where
    the tracker predicts its tracks, at the updates with readings; the table's extrapolation
    between them keeps ``process_noise_m2_s3``."""
    coast_after_s: float = bounded(0.5, "[0, 60]", "s")
    """Time without an echo after which a track coasts (see ``coast_noise_factor``) [s]."""
    init_velocity_std_m_s: float = 0.5
    """Velocity standard deviation of a newborn track across the path [m/s]."""
    init_velocity_along_std_m_s: float = 0.5
    """Velocity standard deviation of a newborn track along the path [m/s]; below
    ``init_velocity_std_m_s`` it encodes the paper's assumption that obstacles cross the path
    perpendicularly."""
    max_position_std_m: float = 1.0
    """Delete a track whose position standard deviation exceeds this [m]."""
    birth_radius_m: float = 0.4
    """No track is born within this distance of an existing track [m] (see crowd_stale_s)."""
    merge_radius_m: float = 0.2
    """Of two tracks closer than this, the one seen less recently (then the one with fewer
    readings) is dropped [m], if their velocities agree (``merge_velocity_chi2``)."""
    merge_velocity_chi2: float = bounded(30.0, "(0, 1e12]")
    """Two close tracks merge only if the squared Mahalanobis distance of their velocities'
    difference, under the sum of their velocity covariances, is at most this [-] (1e12 merges
    every close pair, as before this option). A disc that passes behind another in the same
    cone coasts while the nearer one echoes; merged with it, it lost its track and came back
    young, without its velocity. Far above the 9.21 of chi² (99 %, 2 degrees of freedom): the
    duplicates of one large disc (0.3 m, the filter assuming 0.15 m) differ by more than their
    covariances say, and 9.21 kept them apart, leaving the moving-circle fit a third of its
    ticks. With 30 the two discs of benchmark seed 100, circle_crossing episode 9, keep their
    tracks; with 100 they merge (see docs/perception.md)."""
    crowd_stale_s: float = 0.25
    """An unassociated echo within birth_radius_m of a track seen within this time is dropped
    (a duplicate from just outside the gate); of a track not seen for longer, it re-acquires
    the track, widening its position covariance and updating it [s]. A track that coasted
    through a blind sector may come back off its obstacle and overconfident, out of the gate
    of that obstacle's echoes: dropping them would leave it coasting until it times out, and a
    new track would lose its velocity."""
    direction_sigma: float = 1.0
    """A direction is reported only when the cross-path velocity exceeds this many of its
    standard deviations; below, 0 (unknown). 1 cuts the ticks with a wrong direction on the
    benchmark's crossings from about 6% to under 1%."""
    extent: str = "estimated"
    """"estimated": each track's echo points are fitted with a standing circle
    (:mod:`mecanav.perception.kalman.extent`), and while the fit holds the table reports its
    centre, velocity 0 and its radius; "fixed": every disc has ``obstacle_radius_m`` and the
    table is the filter's."""
    extent_memory_s: float = bounded(1.0, "(0, 600]", "s")
    """Time constant of the exponential fading of the circle fit's older echo points [s]. On a
    pass-by of a static disc of 0.15, 0.3 and 0.45 m, 1 s ends within 0.05 m of the radius,
    3 s up to 0.1 m above it (the first echoes are placed toward a poor centre)."""
    extent_gate_m: float = bounded(0.2, "(0, 10]", "m")
    """An echo point farther than this from every track's rim is not fitted [m]."""
    extent_min_points: float = bounded(8.0, "[3, 1000]")
    """The fit holds only with at least this many (faded) echo points [-]."""
    extent_min_span_s: float = bounded(0.5, "[0, 60]", "s")
    """... spread over at least this in time (standard deviation of their times, faded) [s]:
    the echoes of a moving disc over a short time fit a standing circle too."""
    extent_max_drift_m_s: float = bounded(0.05, "(0, 10]", "m/s")
    """... and its centre standing: moving slower than this, averaged over extent_memory_s
    [m/s]. Without it, a crossing disc's circle held in 9 of 100 crossings of benchmark seed
    100 (sensor 1 stuck), reporting a moving disc as standing."""
    extent_std_m: float = bounded(0.05, "(0, 10]", "m")
    """... and a standard deviation of its centre below this [m]."""
    extent_residual_m: float = bounded(0.03, "(0, 10]", "m")
    """... and an RMS distance of its echo points from the circle below this [m]: a moving
    disc's echo points do not lie on one standing circle."""
    extent_max_alignment: float = bounded(0.95, "(0, 1]")
    """... and the points spread over the rim: the mean of their unit directions from the
    centre shorter than this (1: all from one side; 0.95 is an even spread over ±32°) [-]."""
    extent_min_m: float = bounded(0.12, "(0, 10]", "m")
    """A fitted circle smaller than this does not hold [m]: early fits of a few echoes of a far
    or moving disc come out at 0.05-0.1 m; a smaller disc keeps the assumed radius."""
    extent_max_m: float = bounded(0.5, "(0, 10]", "m")
    """Largest radius the fit reports (larger fits are clamped to it) [m]."""
    extent_moving: bool = True
    """With "estimated", also fit each track's recent echoes with a moving circle
    (:mod:`mecanav.perception.kalman.motion`): where it holds and no standing circle does, the
    table reports its centre, velocity and radius; a held circle that moves withdraws the
    standing circle's hold."""
    extent_points: int = bounded(32, "[8, 256]")
    """Echoes each track slot keeps for the moving fit (its ring buffer) [-]."""
    extent_moving_span_s: float = bounded(0.25, "[0, 60]", "s")
    """The moving fit holds only with its echoes spread over at least this in time (standard
    deviation of their times, faded) [s]."""
    extent_moving_coast_s: float = bounded(0.5, "(0, 60]", "s")
    """A moving circle that took no echo for longer than this no longer places the echoes nor
    starts the next fit (the filter's centre does) [s]: carried on at a wrong velocity, its rim
    would leave the disc and no echo would come to it again."""
    extent_moving_report_s: float = bounded(1.0, "(0, 60]", "s")
    """A held moving circle is reported for at most this after the update that solved it [s]
    (then the filter's table again: a disc out of every cone is still predicted for a while, a
    wrong circle that no echo corrects does not stay)."""
    extent_moving_std_m: float = bounded(0.05, "(0, 10]", "m")
    """The moving fit holds only with standard deviations of its centre and of its radius
    below this [m] ..."""
    extent_speed_std_m_s: float = bounded(0.1, "(0, 10]", "m/s")
    """... and of its velocity below this [m/s]."""
    extent_moving_min_m: float = bounded(0.12, "(0, 10]", "m")
    """... and a radius of at least this [m]."""
    extent_moving_speed_m_s: float = bounded(0.1, "[0, 10]", "m/s")
    """A held moving circle faster than this ... [m/s]"""
    extent_moving_sigma: float = bounded(3.0, "[0, 100]")
    """... and than this many standard deviations of its speed moves: it withdraws the
    standing circle's hold [-]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.extent not in EXTENTS:
            raise ValueError(f"extent: must be one of {EXTENTS} (got {self.extent!r})")
        check_bounds(self)
        if not self.extent_min_m <= self.obstacle_radius_m <= self.extent_max_m:
            raise ValueError(
                "extent_min_m, extent_max_m: must hold obstacle_radius_m between them "
                f"(got {self.extent_min_m}, {self.extent_max_m})"
            )
        if self.measurement_model not in MEASUREMENT_MODELS:
            raise ValueError(
                f"measurement_model: must be one of {MEASUREMENT_MODELS} "
                f"(got {self.measurement_model!r})"
            )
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
            "range_max_m",
            "cone_edge_std_m",
            "gate_chi2",
            "init_velocity_std_m_s",
            "init_velocity_along_std_m_s",
            "max_position_std_m",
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
            "direction_sigma",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0 (got {value})")

    def maneuver_noise(self) -> tuple[float, float, float]:
        """(q τ³/3, q τ²/2, q τ) of the maneuver's added noise (q, τ its density and window):
        the position, position-velocity and velocity entries added on each axis."""
        q, tau = self.maneuver_noise_m2_s3, self.maneuver_window_s
        return q * tau**3 / 3.0, q * tau**2 / 2.0, q * tau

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
