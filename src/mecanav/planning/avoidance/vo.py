"""``vo``: sampling velocity obstacles.

Each tick a fixed set of candidate velocities is scored: the preferred velocity toward the
path's carrot, standing still, and rings of ``n_speeds`` speeds up to ``max_speed_m_s`` in
``n_angles`` directions (the first along the preferred velocity). A candidate's time to
collision with an obstacle is when the robot's disc, moving at the candidate velocity, would
first touch the obstacle's disc (grown by ``clearance_m``) moving at its tracked velocity;
the obstacles are not expected to react. The cost of a candidate is its distance from the
preferred velocity plus ``ttc_weight_m`` divided by its earliest time to collision within
``time_horizon_s`` (the sampling form of the velocity-obstacle cost of van den Berg, Lin and
Manocha 2008, with the obstacles' own velocities); the cheapest candidate is taken. Where the
preferred velocity collides with nothing within the horizon it costs nothing and is kept.

What it assumes, its options and its known failure modes: docs/methods/vo.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    register_planner,
)
from mecanav.planning.avoidance.command import (
    CommandOptions,
    PathTargets,
)
from mecanav.planning.avoidance.neighbours import (
    Neighbours,
    ObstacleOptions,
    gather,
    nearest_first,
)
from mecanav.planning.avoidance.velocity_planner import VelocityPlanner

MIN_TTC_S = 1e-6
"""Time to collision below which a candidate counts as colliding now [s]."""


@dataclass(frozen=True)
class VoOptions(ObstacleOptions, CommandOptions):
    """Options of ``vo`` (``[avoidance]`` table)."""

    time_horizon_s: float = 3.0
    """Collisions later than this cost nothing [s]."""
    ttc_weight_m: float = 0.2
    """Weight w of the collision term w / time-to-collision, against the deviation from the
    preferred velocity [m]."""
    n_speeds: int = 5
    """Rings of candidate speeds, evenly up to max_speed_m_s."""
    n_angles: int = 16
    """Candidate directions per ring, evenly around, the first along the preferred velocity."""
    neighbor_dist_m: float = 3.0
    """Obstacles whose centre is farther than this are ignored [m]."""
    max_neighbors: int = 8
    """Most obstacles considered, nearest first."""

    def __post_init__(self) -> None:
        CommandOptions.__post_init__(self)
        self._check_obstacles()
        for name in ("time_horizon_s", "neighbor_dist_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 (got {getattr(self, name)})")
        if self.ttc_weight_m < 0:
            raise ValueError(f"ttc_weight_m: must be >= 0 (got {self.ttc_weight_m})")
        for name in ("n_speeds", "n_angles", "max_neighbors"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be an integer >= 1 (got {value!r})")


def candidates(preferred: np.ndarray, options: VoOptions) -> np.ndarray:
    """(N, C, 2) candidate velocities: preferred, zero, then the rings [m/s]."""
    heading = np.arctan2(preferred[:, 1], preferred[:, 0])
    angles = heading[:, None] + 2.0 * np.pi * np.arange(options.n_angles) / options.n_angles
    speeds = options.max_speed_m_s * np.arange(1, options.n_speeds + 1) / options.n_speeds
    ring = (
        speeds[None, :, None, None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)[:, None]
    )
    ring = ring.reshape(len(preferred), -1, 2)
    return np.concatenate([preferred[:, None], np.zeros_like(preferred)[:, None], ring], axis=1)


def time_to_collision(
    rel_pos: np.ndarray, rel_vel: np.ndarray, radius: np.ndarray, active: np.ndarray
) -> np.ndarray:
    """Earliest time at which discs at relative position ``rel_pos`` (N, 1, L, 2) (obstacle
    minus robot) closing at ``rel_vel`` (N, C, L, 2) (robot minus obstacle) come within
    ``radius`` (N, 1, L) of each other: (N, C, L) [s], inf if never, 0 if they overlap and
    still close."""
    px, py = rel_pos[..., 0], rel_pos[..., 1]
    vx, vy = rel_vel[..., 0], rel_vel[..., 1]
    b = px * vx + py * vy  # closing speed times distance
    a = vx * vx + vy * vy
    c = px * px + py * py - radius * radius
    disc = b * b - a * c
    hit = (b > 0.0) & (disc >= 0.0) & (a > 0.0)
    t = (b - np.sqrt(np.maximum(disc, 0.0))) / np.where(a > 0.0, a, 1.0)
    ttc = np.where(hit, np.maximum(t, 0.0), np.inf)
    ttc = np.where(c <= 0.0, np.where(b > 0.0, 0.0, np.inf), ttc)
    return np.where(active[:, None, :], ttc, np.inf)


def vo_velocity(
    position: np.ndarray,
    preferred: np.ndarray,
    obstacles: Neighbours,
    robot_radius_m: float,
    options: VoOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """The cheapest candidate velocity (N, 2) [m/s] and (N,) bool, True where it is not the
    preferred velocity."""
    rel = obstacles.position_m - position[:, None, :]
    d2 = rel[..., 0] ** 2 + rel[..., 1] ** 2
    eligible = obstacles.valid & (d2 < options.neighbor_dist_m**2)
    order, active = nearest_first(rel, eligible, options.max_neighbors)
    n = len(position)
    chosen = preferred.copy()
    engaged = np.zeros(n, dtype=bool)
    rows = np.nonzero(active.any(axis=1))[0]
    if not len(rows):
        return chosen, engaged
    order, active = order[rows], active[rows]
    cand = candidates(preferred[rows], options)
    rel = gather(rel[rows], order)[:, None]
    vel = gather(obstacles.velocity_m_s[rows], order)[:, None]
    radius = robot_radius_m + gather(obstacles.radius_m[rows], order) + options.clearance_m
    ttc = time_to_collision(rel, cand[:, :, None, :] - vel, radius[:, None], active)
    first = np.min(ttc, axis=2)
    penalty = np.where(
        first < options.time_horizon_s, options.ttc_weight_m / np.maximum(first, MIN_TTC_S), 0.0
    )
    dev = cand - preferred[rows, None]
    cost = np.hypot(dev[..., 0], dev[..., 1]) + penalty
    best = np.argmin(cost, axis=1)
    chosen[rows] = cand[np.arange(len(rows)), best]
    engaged[rows] = best != 0
    return chosen, engaged


class VoPlanner(VelocityPlanner):
    """Sampling velocity obstacles over N worlds (pure functions of a :class:`CommandState`)."""

    def velocity(
        self, inp: PlannerInput, targets: PathTargets, obstacles: Neighbours
    ) -> tuple[np.ndarray, np.ndarray]:
        """Score the candidates, take the cheapest."""
        return vo_velocity(
            inp.pose[:, :2], targets.preferred_m_s, obstacles, self.ctx.params.radius_m, self.o
        )


@register_planner("vo", VoOptions)
def _vo(options: VoOptions, context: PlannerContext) -> VoPlanner:
    return VoPlanner(options, context)
