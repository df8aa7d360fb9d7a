"""``apf``: artificial potential fields, with a tangential term against local minima.

The commanded velocity is the sum of

* the attractive term: the preferred velocity toward the path's carrot (the negative gradient
  of a quadratic well around the carrot, plus the path's own velocity);
* for each obstacle whose gap d (rim to surface, less ``clearance_m``) is below
  ``influence_m``, the repulsive term of Khatib (1986), the negative gradient of
  ½ k (1/d − 1/d₀)²: ``repulsive_gain_m3_s`` (1/d − 1/d₀) / d² away from the obstacle;
* a tangential term ``tangential_gain`` times each repulsive term, turned by 90°: this is the
  usual escape from the local minima where attraction and repulsion cancel (an obstacle
  straight ahead on the path). It turns the robot round a standing obstacle on the side of it
  (across the path's direction) the robot is on now, ``static_side`` when it is dead ahead,
  and behind a moving one. Choosing the side from where the robot is, not from where the
  attraction points, keeps the choice while the robot goes round (the attraction swings from
  side to side and would make it oscillate in front of the obstacle).

A moving obstacle is taken where it comes closest to the robot within ``prediction_s`` (both
moving at constant velocity, the robot at its preferred one), so the field anticipates it;
``prediction_s = 0`` is the classic static field. The sum is capped at ``max_speed_m_s``.

What it assumes, its options and its known failure modes: docs/methods/apf.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    register_planner,
)
from mecanav.planning.avoidance.command import (
    CommandOptions,
    PathTargets,
    cap_speed,
)
from mecanav.planning.avoidance.neighbours import Neighbours, ObstacleOptions
from mecanav.planning.avoidance.velocity_planner import VelocityPlanner

MIN_GAP_M = 0.01
"""Gaps are floored here so the repulsion stays finite when the margin is used up [m]."""


@dataclass(frozen=True)
class ApfOptions(ObstacleOptions, CommandOptions):
    """Options of ``apf`` (``[avoidance]`` table)."""

    influence_m: float = 0.6
    """d₀: obstacles whose gap exceeds this do not repel [m]."""
    repulsive_gain_m3_s: float = field(default=0.01, metadata={"unit": "m³/s"})
    """k of the repulsive term k (1/d − 1/d₀) / d² [m³/s]."""
    tangential_gain: float = 1.0
    """Tangential term as a multiple of the repulsive one."""
    prediction_s: float = 1.0
    """Moving obstacles repel from their closest approach within this time [s]."""
    static_side: int = 1
    """Side round a standing obstacle dead ahead: +1 left, -1 right."""

    def __post_init__(self) -> None:
        CommandOptions.__post_init__(self)
        self._check_obstacles()
        if not self.influence_m > 0:
            raise ValueError(f"influence_m: must be > 0 (got {self.influence_m})")
        for name in ("repulsive_gain_m3_s", "tangential_gain", "prediction_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 (got {getattr(self, name)})")
        if self.static_side not in (-1, 1):
            raise ValueError(f"static_side: must be 1 or -1 (got {self.static_side!r})")


def apf_velocity(
    position: np.ndarray,
    preferred: np.ndarray,
    path_dir: np.ndarray,
    obstacles: Neighbours,
    robot_radius_m: float,
    options: ApfOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """The field's velocity (N, 2) [m/s] and (N,) bool, True where an obstacle repels.

    Args:
        position: (N, 2) robot centres [m].
        preferred: (N, 2) the attraction: the preferred velocity [m/s].
        path_dir: (N, 2) unit direction of the path at the robot's progress.
        obstacles: The obstacle discs.
        robot_radius_m: Robot radius [m].
        options: The field's options.
    """
    p = position[:, None, :]
    rel = p - obstacles.position_m  # obstacle to robot
    dv = preferred[:, None, :] - obstacles.velocity_m_s
    dv2 = dv[..., 0] ** 2 + dv[..., 1] ** 2
    t = -(rel[..., 0] * dv[..., 0] + rel[..., 1] * dv[..., 1]) / np.where(dv2 > 0, dv2, 1.0)
    t = np.clip(t, 0.0, options.prediction_s)
    rel = rel + dv * t[..., None]
    dist = np.hypot(rel[..., 0], rel[..., 1])
    gap = dist - robot_radius_m - obstacles.radius_m - options.clearance_m
    near = obstacles.valid & (gap < options.influence_m)
    engaged = near.any(axis=1)
    out = preferred.copy()
    rows = np.nonzero(engaged)[0]
    if not len(rows):
        return out, engaged
    side = _tangent_side(
        position[rows, None, :] - obstacles.position_m[rows],
        path_dir[rows],
        obstacles.velocity_m_s[rows],
        rel[rows],
        options,
    )
    near, rel, dist = near[rows], rel[rows], dist[rows]
    d = np.maximum(gap[rows], MIN_GAP_M)
    inv_d0 = 1.0 / options.influence_m
    strength = np.where(near, options.repulsive_gain_m3_s * (1.0 / d - inv_d0) / (d * d), 0.0)
    unit = rel / np.where(dist > 0, dist, 1.0)[..., None]
    tangent = np.stack([-unit[..., 1], unit[..., 0]], axis=-1)  # +90° (left of the push)
    push = strength[..., None] * (unit + options.tangential_gain * side[..., None] * tangent)
    out[rows] = cap_speed(preferred[rows] + push.sum(axis=1), options.max_speed_m_s)
    return out, engaged


def _tangent_side(
    now: np.ndarray,
    path_dir: np.ndarray,
    obstacle_vel: np.ndarray,
    push: np.ndarray,
    options: ApfOptions,
) -> np.ndarray:
    """(N, K) ±1, the turn of the tangential term (+1: +90° from the ``push`` direction,
    obstacle to robot, (N, K, 2)): behind a moving obstacle; round a standing one on the side
    of it the robot is on now (``now``, obstacle to robot), ``static_side`` when dead ahead."""
    tangent = np.stack([-push[..., 1], push[..., 0]], axis=-1)
    behind = np.where(np.sum(tangent * obstacle_vel, axis=-1) > 0, -1.0, 1.0)
    across = path_dir[:, None, 0] * now[..., 1] - path_dir[:, None, 1] * now[..., 0]
    # the robot left of the obstacle goes round it clockwise: -90° from the push
    left = np.where(np.abs(across) > 1e-6, across > 0, options.static_side > 0)
    moving = np.hypot(obstacle_vel[..., 0], obstacle_vel[..., 1]) > 0
    return np.where(moving, behind, np.where(left, -1.0, 1.0))


class ApfPlanner(VelocityPlanner):
    """Potential fields over N worlds (pure functions of a :class:`CommandState`)."""

    def velocity(
        self, inp: PlannerInput, targets: PathTargets, obstacles: Neighbours
    ) -> tuple[np.ndarray, np.ndarray]:
        """Attraction, repulsion and the tangential term."""
        return apf_velocity(
            inp.pose[:, :2], targets.preferred_m_s, targets.direction, obstacles,
            self.ctx.params.radius_m, self.o,
        )  # fmt: skip


@register_planner("apf", ApfOptions)
def _apf(options: ApfOptions, context: PlannerContext) -> ApfPlanner:
    return ApfPlanner(options, context)
