"""The ``multi`` family: 3-6 moving obstacles on random courses through the path's middle.

Each obstacle aims at a point near the path (within ``aim_offset_m`` of it, between 20 % and
80 % of its length) and reaches it ``lead_s`` before or after the obstacle-free reference
passes there, from a heading drawn over the full circle. Courses that would start on the
robot are drawn again; obstacles may pass through each other.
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
    passing_time_s,
    register_family,
    sim_seed,
    straight_scenario,
    uniform,
)
from mecanav.world.obstacles import ObstacleSpec


@dataclass(frozen=True)
class MultiOptions(StraightOptions):
    """Several moving obstacles: count, speeds, sizes, aim points and timing drawn uniformly."""

    n_obstacles: tuple[int, int] = (3, 6)
    """Range of the number of obstacles (both ends included)."""
    speed_m_s: tuple[float, float] = (0.1, 0.5)
    """Obstacle speed range [m/s]."""
    radius_m: tuple[float, float] = (0.1, 0.3)
    """Obstacle radius range [m]."""
    aim_frac: tuple[float, float] = (0.2, 0.8)
    """Where along the path the aim points lie, as a fraction of its length."""
    aim_offset_m: float = 0.3
    """Largest lateral distance of an aim point from the path [m]."""
    lead_s: tuple[float, float] = (-2.0, 2.0)
    """How much earlier than the reference an obstacle reaches its aim point [s]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("n_obstacles", self.n_obstacles, 1)
        check_range("speed_m_s", self.speed_m_s, 0.01)
        check_range("radius_m", self.radius_m, 0.01)
        check_range("aim_frac", self.aim_frac)
        if self.aim_frac[1] > 1.0:
            raise ValueError(f"aim_frac: must lie in [0, 1] (got {self.aim_frac!r})")
        if not self.aim_offset_m >= 0:
            raise ValueError(f"aim_offset_m: must be >= 0 (got {self.aim_offset_m!r})")
        check_range("lead_s", self.lead_s, -float("inf"))


def _course(o: MultiOptions, rng: np.random.Generator) -> ObstacleSpec | None:
    v = uniform(rng, o.speed_m_s)
    heading = uniform(rng, (-math.pi, math.pi))
    radius = uniform(rng, o.radius_m)
    aim_x = uniform(rng, o.aim_frac) * o.length_m
    aim_y = uniform(rng, (-o.aim_offset_m, o.aim_offset_m))
    t_aim = max(passing_time_s(aim_x, o.robot_speed_m_s) - uniform(rng, o.lead_s), 0.0)
    vel = (v * math.cos(heading), v * math.sin(heading))
    start = (aim_x - vel[0] * t_aim, aim_y - vel[1] * t_aim)
    if not clear_of(start, radius, ((0.0, 0.0),)):
        return None
    return ObstacleSpec(radius_m=radius, position_m=start, velocity_m_s=vel)


def _draw(o: MultiOptions, rng: np.random.Generator) -> Episode | None:
    n = integer(rng, o.n_obstacles)
    obstacles = tuple(_course(o, rng) for _ in range(n))
    if any(s is None for s in obstacles):
        return None
    seed = sim_seed(rng)
    scenario = straight_scenario(o, obstacles, seed)  # type: ignore[arg-type]
    speeds = [math.hypot(*s.velocity_m_s) for s in scenario.obstacles if s.velocity_m_s]
    params = common_params(scenario.obstacles, o.robot_speed_m_s, seed) | {
        "mean_speed_m_s": float(np.mean(speeds)),
        "n_faster": sum(v > o.robot_speed_m_s for v in speeds),
        "max_radius_m": max(s.radius_m for s in scenario.obstacles),
    }
    return Episode(scenario, params)


@register_family("multi", MultiOptions)
def multi(options: MultiOptions) -> Family:
    """Three to six moving obstacles on random courses through the middle of the path."""
    return DrawnFamily("multi", options, _draw)
