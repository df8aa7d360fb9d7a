"""``priority_active``'s error floor for moving tracks: a disc widened by how wrong tracks are.

The Kalman tracks are further off their discs than their covariance says: about 0.1 m where
the covariance says 0.02 m while they take echoes (successive echoes of one disc do not have
independent errors), and 0.18–0.27 m after 0.5–2 s without one (docs/perception.md, "how wrong
the tracks are"). A margin drawn from the covariance (:mod:`priority_active_margin`) inherits
its over-confidence. With ``track_error_m`` or ``track_error_rate_m_s`` > 0 each Kalman track
the planner predicts moving (speed at least ``static_speed_m_s`` and ``track_error_moving_k``
times its velocity's RMS standard deviation; every one with
``track_error_tracks = "all"``) grows instead by

    min(track_error_max_m, track_error_m + track_error_rate_m_s · (t − last_seen_s))

through the planner's per-track extra radius (the input the reported radius and the
covariance margin use), so the kernels are unchanged. Tracks without a covariance (the
oracle's, the remembered standing discs) are not widened. The time ``t`` is the tick's, set
by :meth:`ErrorFloorPlanner.plan` and by :meth:`ErrorFloorPlanner.at` (for the decisions
read before the planner's own: giving way, the way to the goal).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput
from mecanav.planning.avoidance.priority import PriorityState
from mecanav.planning.avoidance.priority_active_margin import MarginPlanner

__all__ = ["ErrorFloorPlanner", "error_floor", "wants_floor"]


def error_floor(
    tracks: Any,
    t_s: float | np.ndarray,
    base_m: float,
    rate_m_s: float,
    max_m: float,
    static_speed_m_s: float | None,
    moving_k: float = 0.0,
) -> np.ndarray:
    """(N, T) extra radius [m] of each track: ``base_m`` + ``rate_m_s`` times its time since
    its latest echo, up to ``max_m``.

    Args:
        tracks: the table (``velocity_m_s``, ``covariance``, ``last_seen_s``).
        t_s: the tick's time [s], one for all worlds or (N,).
        base_m: margin of a track that took an echo this tick [m].
        rate_m_s: growth per second without an echo [m/s].
        max_m: the largest margin [m].
        static_speed_m_s: tracks slower than this get none (None: every track).
        moving_k: ... and those slower than this many of their velocity's RMS standard
            deviations [-].

    Returns:
        (N, T) extra radius [m], 0 where the track has no covariance or stands.
    """
    since = np.reshape(t_s, (-1, 1)) - tracks.last_seen_s
    margin = np.minimum(max_m, base_m + rate_m_s * np.maximum(np.nan_to_num(since), 0.0))
    kalman = np.isfinite(tracks.covariance[..., 0, 0])
    if static_speed_m_s is not None:
        speed = np.nan_to_num(np.hypot(*np.moveaxis(tracks.velocity_m_s, -1, 0)))
        sure = moving_k * geo.velocity_std(tracks.covariance)
        kalman &= speed >= np.maximum(static_speed_m_s, sure)
    return np.where(kalman, margin, 0.0)


def wants_floor(options: Any) -> bool:
    """Whether ``options`` ask for the error floor."""
    return (
        getattr(options, "track_error_m", 0.0) > 0.0
        or getattr(options, "track_error_rate_m_s", 0.0) > 0.0
    )


class ErrorFloorPlanner(MarginPlanner):
    """:class:`PriorityPlanner` whose tracks' extra radius adds :func:`error_floor` (and the
    covariance margin of :class:`MarginPlanner` with ``uncertainty_sigma`` > 0)."""

    def __init__(
        self, options: Any, context: PlannerContext, orders: dict[str, tuple] | None = None
    ) -> None:
        super().__init__(options, context, orders)
        self.now_s: float | np.ndarray = 0.0
        """The tick's time [s] the margins are taken at."""

    def at(self, t_s: float | np.ndarray) -> None:
        """Take the margins at the time ``t_s`` [s] from now on."""
        self.now_s = t_s

    def plan(self, state: PriorityState, inp: PlannerInput) -> tuple[PriorityState, Any]:
        """:meth:`PriorityPlanner.plan` at the time of ``inp``."""
        self.now_s = inp.t_s
        return super().plan(state, inp)

    def extra_radius(self, tracks: object) -> np.ndarray:
        """(N, T) the reported radius's extra, the covariance margin (if on) and the error
        floor [m]."""
        o = self.o
        reach = super() if o.uncertainty_sigma > 0.0 else super(MarginPlanner, self)
        base = reach.extra_radius(tracks)
        moving = o.static_speed_m_s if o.track_error_tracks == "moving" else None
        floor = error_floor(
            tracks, self.now_s, o.track_error_m, o.track_error_rate_m_s, o.track_error_max_m,
            moving, o.track_error_moving_k,
        )  # fmt: skip
        return base + floor
