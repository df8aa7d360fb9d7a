"""``priority_active``'s margin for uncertain tracks: a track's disc widened by its covariance.

The priority planner keeps a track's estimated centre, moving at its estimated velocity, at
robot radius + track radius + clearance. A Kalman track that coasts (no echo) drifts off its
disc while its covariance grows; one seen from behind or only at the cone's edge has a poorly
known velocity. With ``uncertainty_sigma`` > 0, every track's disc grows by

    min(uncertainty_max_m, uncertainty_sigma · max(0, σ_p + uncertainty_horizon_s · σ_v
                                                   − uncertainty_floor_m))

where σ_p [m] and σ_v [m/s] are the standard deviations of the track's position and velocity
along their most uncertain direction (:func:`geometry.largest_std`), through the planner's
per-track extra radius (the same input the reported track radius takes). Tracks without a
covariance (the oracle's, the remembered standing discs) are not widened; with
``uncertainty_tracks = "moving"`` only the tracks predicted moving are (speed at least
``static_speed_m_s`` and ``uncertainty_moving_k`` times its velocity's standard deviation),
and with "split" the others by σ_p alone (or σ_p + ``uncertainty_standing_horizon_s`` · σ_v):
a standing disc's velocity error moves no centre, and widening standing discs by it took the
paper's static example past its figures.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.base import PlannerContext
from mecanav.planning.avoidance.priority import PriorityPlanner

__all__ = ["MarginPlanner", "planner_for", "uncertainty_radius"]


def uncertainty_radius(
    covariance: np.ndarray,
    sigma: float,
    horizon_s: float,
    floor_m: float,
    max_m: float,
) -> np.ndarray:
    """(N, T) extra radius [m] of each track from its (N, T, 4, 4) (x, y, vx, vy) covariance.

    Args:
        covariance: the tracks' covariances [m², m²/s, m²/s²]; NaN where none is kept.
        sigma: standard deviations of margin per standard deviation of the track [-].
        horizon_s: how long the velocity's uncertainty counts for [s].
        floor_m: the part of the combined standard deviation that adds nothing [m] (a
            well-observed track is not widened).
        max_m: the largest extra radius [m].

    Returns:
        (N, T) extra radius [m], 0 where the covariance is NaN.
    """
    spread = geo.largest_std(covariance, 0) + horizon_s * geo.largest_std(covariance, 2)
    return np.minimum(max_m, sigma * np.maximum(spread - floor_m, 0.0))


class MarginPlanner(PriorityPlanner):
    """:class:`PriorityPlanner` whose tracks' extra radius adds :func:`uncertainty_radius`."""

    extra_dynamic = True
    """The extra radius depends on the covariance, not only on the table's radius column (the
    compiled tick must not reuse the last one while the radius column stays the same)."""

    def extra_radius(self, tracks: object) -> np.ndarray:
        """(N, T) the reported radius's extra (:meth:`PriorityPlanner.extra_radius`) plus the
        uncertainty margin [m]."""
        o = self.o
        base = super().extra_radius(tracks)
        cov = tracks.covariance
        margin = uncertainty_radius(
            cov, o.uncertainty_sigma, o.uncertainty_horizon_s, o.uncertainty_floor_m,
            o.uncertainty_max_m,
        )  # fmt: skip
        if o.uncertainty_tracks != "all":
            moving = geo.surely_moving(tracks, o.static_speed_m_s, o.uncertainty_moving_k)
            standing = 0.0
            if o.uncertainty_tracks == "split":
                standing = uncertainty_radius(
                    cov, o.uncertainty_sigma, o.uncertainty_standing_horizon_s,
                    o.uncertainty_floor_m, o.uncertainty_max_m,
                )  # fmt: skip
            margin = np.where(moving, margin, standing)
        return base + margin


def planner_for(
    options: Any, context: PlannerContext, orders: dict[str, tuple] | None = None
) -> PriorityPlanner:
    """The predictive planner ``priority_active`` decides with: with ``track_error_m`` or
    ``track_error_rate_m_s`` > 0, or a covariance margin kept behind the cones
    (``uncertainty_behind``, which needs the robot's pose), the error floor's
    (:mod:`priority_active_error`), else :class:`MarginPlanner` with ``uncertainty_sigma`` >
    0, else :class:`PriorityPlanner` itself (no margin)."""
    from mecanav.planning.avoidance import priority_active_error as error

    sigma = getattr(options, "uncertainty_sigma", 0.0)
    if error.wants_floor(options) or (
        sigma > 0.0 and getattr(options, "uncertainty_behind", False)
    ):
        return error.ErrorFloorPlanner(options, context, orders)
    if sigma > 0.0:
        return MarginPlanner(options, context, orders)
    return PriorityPlanner(options, context, orders)
