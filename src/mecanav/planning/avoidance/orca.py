"""``orca``: Optimal Reciprocal Collision Avoidance for the holonomic disc robot.

Each tick, every tracked obstacle within ``neighbor_dist_m`` (nearest first, at most
``max_neighbors``) becomes an ORCA half-plane of the robot's velocity (van den Berg et al.
2011; :mod:`mecanav.planning.avoidance.orca_lp`), with the obstacle a disc of the tracker's
assumed radius moving at its tracked velocity and the robot a disc of ``RobotParams.radius_m``,
both grown by ``clearance_m``. The chosen velocity is the one nearest the preferred velocity
toward the path's carrot within all half-planes and the max-speed disc (the 2-D linear
program), or, when the half-planes leave nothing, the one that violates the worst of them
least (the 3-D linear program). :mod:`mecanav.planning.avoidance.command` turns it into the
reference the controller tracks.

``responsibility`` is the share of each avoidance the robot takes on. ORCA's 0.5 assumes the
other side runs ORCA too and does the other half; the obstacles here do not react, so the
default is 1.0, the robot doing all of it (with 0.5 it leaves half of each avoidance undone).

What it assumes, its options and its known failure modes: docs/methods/orca.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.planning.avoidance import orca_lp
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

CHANGED_M_S = 1e-9
"""A chosen velocity farther than this from the preferred one was constrained [m/s]."""


@dataclass(frozen=True)
class OrcaOptions(ObstacleOptions, CommandOptions):
    """Options of ``orca`` (``[avoidance]`` table)."""

    time_horizon_s: float = 3.0
    """Collisions sooner than this are avoided (the velocity obstacle's truncation) [s]."""
    neighbor_dist_m: float = 3.0
    """Obstacles whose centre is farther than this are ignored [m]."""
    max_neighbors: int = 8
    """Most obstacles considered, nearest first."""
    responsibility: float = 1.0
    """Share of each avoidance the robot takes on: 0.5 reciprocal (ORCA's, for agents that
    all run it), 1.0 (default) because the obstacles here do not react."""
    time_step_s: float = 0.0
    """Horizon of the half-plane while the discs already overlap (move apart within it) [s];
    0 takes the control period."""
    echo_points: bool = True
    """Also avoid each sonar's latest echo as a standing disc on the sensor's axis (on by
    default here: fewer contacts on the crossing sweep's seeds 1 and 2)."""

    def __post_init__(self) -> None:
        CommandOptions.__post_init__(self)
        self._check_obstacles()
        for name in ("time_horizon_s", "neighbor_dist_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 (got {getattr(self, name)})")
        if not isinstance(self.max_neighbors, int) or self.max_neighbors < 1:
            raise ValueError(f"max_neighbors: must be an integer >= 1 (got {self.max_neighbors!r})")
        if not 0 < self.responsibility <= 1:
            raise ValueError(f"responsibility: must be in (0, 1] (got {self.responsibility})")
        if self.time_step_s < 0:
            raise ValueError(f"time_step_s: must be >= 0 (got {self.time_step_s})")


def orca_velocity(
    position: np.ndarray,
    velocity: np.ndarray,
    preferred: np.ndarray,
    obstacles: Neighbours,
    robot_radius_m: float,
    options: OrcaOptions,
    time_step_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The ORCA velocity of N robots among their obstacles.

    Args:
        position: (N, 2) robot centres [m].
        velocity: (N, 2) robot velocities [m/s].
        preferred: (N, 2) preferred velocities [m/s].
        obstacles: The obstacle discs.
        robot_radius_m: Robot radius [m].
        options: ORCA's options (horizon, neighbours, max speed, responsibility, clearance).
        time_step_s: Horizon used while the discs overlap [s].

    Returns:
        (velocity (N, 2) [m/s], feasible (N,) bool: False where the 3-D program was used).
    """
    rel = obstacles.position_m - position[:, None, :]
    d2 = rel[..., 0] * rel[..., 0] + rel[..., 1] * rel[..., 1]
    eligible = obstacles.valid & (d2 < options.neighbor_dist_m**2)
    order, active = nearest_first(rel, eligible, options.max_neighbors)
    n = len(position)
    if not order.shape[1]:
        return orca_lp.solve(
            np.zeros((n, 0, 2)), np.zeros((n, 0, 2)), active, _speed(n, options), preferred
        )
    rel = gather(rel, order)
    rel_vel = velocity[:, None, :] - gather(obstacles.velocity_m_s, order)
    radius = robot_radius_m + gather(obstacles.radius_m, order) + options.clearance_m
    direction, point = orca_lp.orca_lines(
        rel,
        rel_vel,
        velocity,
        radius,
        options.time_horizon_s,
        time_step_s,
        options.responsibility,
    )
    return orca_lp.solve(direction, point, active, _speed(n, options), preferred)


def _speed(n: int, options: OrcaOptions) -> np.ndarray:
    return np.full(n, options.max_speed_m_s)


class OrcaPlanner(VelocityPlanner):
    """ORCA over N worlds (pure functions of a :class:`CommandState`)."""

    def __init__(self, options: OrcaOptions, context: PlannerContext) -> None:
        super().__init__(options, context)
        self.time_step_s = options.time_step_s or context.control_period_s

    def velocity(
        self, inp: PlannerInput, targets: PathTargets, obstacles: Neighbours
    ) -> tuple[np.ndarray, np.ndarray]:
        """Half-planes and the linear programs; avoiding where the velocity left the preferred."""
        pref = targets.preferred_m_s
        v, _ = orca_velocity(
            inp.pose[:, :2], inp.velocity[:, :2], pref, obstacles, self.ctx.params.radius_m,
            self.o, self.time_step_s,
        )  # fmt: skip
        return v, np.hypot(v[:, 0] - pref[:, 0], v[:, 1] - pref[:, 1]) > CHANGED_M_S


@register_planner("orca", OrcaOptions)
def _orca(options: OrcaOptions, context: PlannerContext) -> OrcaPlanner:
    return OrcaPlanner(options, context)
