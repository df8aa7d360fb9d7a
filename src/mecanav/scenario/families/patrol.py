"""The ``patrol`` family: obstacles patrolling back and forth across the path.

Each patrol runs at constant speed between two waypoints on either side of the path, through a
crossing point between 20 % and 80 % of its length, at an angle of 45°-135° to it, so that it
crosses the path again and again. Each starts at a random point of its back-and-forth cycle,
going either way; starts on the robot are drawn again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.scenario.families.base import (
    DrawnFamily,
    Episode,
    Family,
    StraightOptions,
    check_range,
    clear_of,
    common_params,
    integer,
    register_family,
    sim_seed,
    straight_scenario,
    uniform,
)
from mecanav.world.obstacles import ObstacleSpec


@dataclass(frozen=True)
class PatrolOptions(StraightOptions):
    """Patrols across the path: count, speed, size, crossing point and angle, reach."""

    n_obstacles: tuple[int, int] = (1, 3)
    """Range of the number of patrols (both ends included)."""
    speed_m_s: tuple[float, float] = (0.1, 0.4)
    """Patrol speed range [m/s]."""
    radius_m: tuple[float, float] = (0.1, 0.3)
    """Obstacle radius range [m]."""
    crossing_frac: tuple[float, float] = (0.2, 0.8)
    """Where a patrol crosses the path, as a fraction of its length."""
    angle_deg: tuple[float, float] = (45.0, 135.0)
    """Angle of a patrol's line to the path [deg]."""
    half_length_m: tuple[float, float] = (1.0, 2.0)
    """Distance of each waypoint from the crossing point [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("n_obstacles", self.n_obstacles, 1)
        check_range("speed_m_s", self.speed_m_s, 0.01)
        check_range("radius_m", self.radius_m, 0.01)
        check_range("crossing_frac", self.crossing_frac)
        if self.crossing_frac[1] > 1.0:
            raise ValueError(f"crossing_frac: must lie in [0, 1] (got {self.crossing_frac!r})")
        check_range("angle_deg", self.angle_deg, 1.0)
        if self.angle_deg[1] > 179.0:
            raise ValueError(f"angle_deg: must lie in [1, 179] (got {self.angle_deg!r})")
        check_range("half_length_m", self.half_length_m, 0.1)


def _patrol(o: PatrolOptions, rng: np.random.Generator) -> ObstacleSpec | None:
    x_c = uniform(rng, o.crossing_frac) * o.length_m
    angle = math.radians(uniform(rng, o.angle_deg))
    h = uniform(rng, o.half_length_m)
    d = (math.cos(angle), math.sin(angle))
    a, b = (x_c - h * d[0], -h * d[1]), (x_c + h * d[0], h * d[1])
    if rng.random() < 0.5:
        a, b = b, a
    s0 = uniform(rng, (0.0, 2 * h))
    position = (a[0] + s0 * (b[0] - a[0]) / (2 * h), a[1] + s0 * (b[1] - a[1]) / (2 * h))
    radius = uniform(rng, o.radius_m)
    speed = uniform(rng, o.speed_m_s)
    if not clear_of(position, radius, ((0.0, 0.0),)):
        return None
    return ObstacleSpec(radius_m=radius, position_m=position, waypoints_m=(a, b), speed_m_s=speed)


def _draw(o: PatrolOptions, rng: np.random.Generator) -> Episode | None:
    n = integer(rng, o.n_obstacles)
    patrols = tuple(_patrol(o, rng) for _ in range(n))
    if any(p is None for p in patrols):
        return None
    seed = sim_seed(rng)
    scenario = straight_scenario(o, patrols, seed)  # type: ignore[arg-type]
    params = common_params(scenario.obstacles, o.robot_speed_m_s, seed) | {
        "max_radius_m": max(s.radius_m for s in scenario.obstacles),
    }
    return Episode(scenario, params)


@register_family("patrol", PatrolOptions)
def patrol(options: PatrolOptions) -> Family:
    """One to three obstacles patrolling back and forth across the path."""
    return DrawnFamily("patrol", options, _draw)
