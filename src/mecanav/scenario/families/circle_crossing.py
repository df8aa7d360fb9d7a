"""The ``circle_crossing`` family: CrowdNav's circle crossing, scaled to this robot.

K obstacles start on a circle (plus a little noise) and each heads for the point opposite its
start at constant velocity, passing through the middle; the robot crosses the same circle along
its diameter on the x axis. CrowdNav puts five 0.3 m humans as fast as a 0.3 m robot on a 4 m
circle; here the circle is scaled by the robot's size (0.25 / 0.3 × 4 m ≈ 3.3 m, rounded to
3 m) and the speeds straddle the robot's. Obstacles start 0.2 m or more apart (edge to edge)
and away from the robot's start and goal, as CrowdNav redraws overlapping starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.scenario.families.base import (
    MAX_PLACEMENTS,
    DrawnFamily,
    Episode,
    Family,
    check_range,
    clear_of,
    common_params,
    integer,
    line_scenario,
    register_family,
    sim_seed,
    uniform,
)
from mecanav.world.obstacles import ObstacleSpec

SEPARATION_M = 0.2
"""Smallest edge-to-edge distance between two obstacles' starts [m]."""
END_SECTOR_DEG = 20.0
"""No obstacle starts within this angle of the robot's start or goal on the circle [deg]."""


@dataclass(frozen=True)
class CircleCrossingOptions:
    """Obstacles crossing a circle the robot crosses too."""

    circle_radius_m: float = 3.0
    """Radius of the circle; the robot's path is its diameter along x [m]."""
    robot_speed_m_s: float = 0.28
    """Nominal speed of the path reference [m/s]."""
    time_limit_factor: float = 2.0
    """Time limit as a multiple of the reference's duration."""
    n_obstacles: tuple[int, int] = (3, 6)
    """Range of the number of obstacles K (both ends included)."""
    speed_m_s: tuple[float, float] = (0.1, 0.5)
    """Obstacle speed range [m/s]."""
    radius_m: tuple[float, float] = (0.1, 0.3)
    """Obstacle radius range [m]."""
    position_noise_m: float = 0.2
    """Largest displacement of a start (and of its opposite point) from the circle [m]."""

    def __post_init__(self) -> None:
        if not self.circle_radius_m >= 1.0:
            raise ValueError(f"circle_radius_m: must be >= 1 m (got {self.circle_radius_m!r})")
        if not 0 < self.robot_speed_m_s <= 1.0:
            raise ValueError(f"robot_speed_m_s: must be in (0, 1] (got {self.robot_speed_m_s!r})")
        if not self.time_limit_factor >= 1.0:
            raise ValueError(f"time_limit_factor: must be >= 1 (got {self.time_limit_factor!r})")
        check_range("n_obstacles", self.n_obstacles, 1)
        check_range("speed_m_s", self.speed_m_s, 0.01)
        check_range("radius_m", self.radius_m, 0.01)
        if not self.position_noise_m >= 0:
            raise ValueError(f"position_noise_m: must be >= 0 (got {self.position_noise_m!r})")


def _start(o: CircleCrossingOptions, rng: np.random.Generator) -> tuple[float, float, float]:
    """(x, y, angle) of a start on the circle, away from the robot's start and goal."""
    span = math.pi - 2 * math.radians(END_SECTOR_DEG)
    angle = math.radians(END_SECTOR_DEG) + uniform(rng, (0.0, span))
    if rng.random() < 0.5:
        angle = -angle
    noise = rng.uniform(-o.position_noise_m, o.position_noise_m, size=2)
    r = o.circle_radius_m
    return r * math.cos(angle) + float(noise[0]), r * math.sin(angle) + float(noise[1]), angle


def _draw(o: CircleCrossingOptions, rng: np.random.Generator) -> Episode | None:
    r = o.circle_radius_m
    ends = ((-r, 0.0), (r, 0.0))
    n = integer(rng, o.n_obstacles)
    placed: list[ObstacleSpec] = []
    for _ in range(MAX_PLACEMENTS * n):
        if len(placed) == n:
            break
        x, y, _angle = _start(o, rng)
        radius = uniform(rng, o.radius_m)
        v = uniform(rng, o.speed_m_s)
        goal = np.array([-x, -y]) + rng.uniform(-o.position_noise_m, o.position_noise_m, size=2)
        d = goal - np.array([x, y])
        vel = (float(v * d[0] / np.hypot(*d)), float(v * d[1] / np.hypot(*d)))
        apart = all(
            math.dist((x, y), s.position_m) >= s.radius_m + radius + SEPARATION_M  # type: ignore[arg-type]
            for s in placed
        )
        if apart and clear_of((x, y), radius, ends):
            placed.append(ObstacleSpec(radius_m=radius, position_m=(x, y), velocity_m_s=vel))
    if len(placed) < n:
        return None
    seed = sim_seed(rng)
    scenario = line_scenario(
        (-r, 0.0), (r, 0.0), o.robot_speed_m_s, o.time_limit_factor, tuple(placed), seed
    )
    speeds = [math.hypot(*s.velocity_m_s) for s in placed if s.velocity_m_s]
    params = common_params(scenario.obstacles, o.robot_speed_m_s, seed) | {
        "mean_speed_m_s": float(np.mean(speeds)),
        "n_faster": sum(v > o.robot_speed_m_s for v in speeds),
        "max_radius_m": max(s.radius_m for s in placed),
    }
    return Episode(scenario, params)


@register_family("circle_crossing", CircleCrossingOptions)
def circle_crossing(options: CircleCrossingOptions) -> Family:
    """K obstacles cross a circle through its middle while the robot crosses its diameter."""
    return DrawnFamily("circle_crossing", options, _draw)
