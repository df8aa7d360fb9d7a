"""The ``oblique`` family: one obstacle on a collision course at a bearing over the front half.

The bearing is drawn uniformly over [-90°, 90°] (0 ahead, positive to the left), so it falls
in the sonar layout's blind sectors as often as their share of the front half. On a collision
course the obstacle is seen at a constant bearing β: its velocity relative to the robot points
straight at the robot, v_obstacle = v_robot - w (cos β, sin β) with closing speed w > 0. For an
obstacle speed v that gives w² - 2 u w cos β + u² - v² = 0 (u the robot's speed), which has a
positive root only if v >= u |sin β|: the speed is drawn from [max(lo, u |sin β|), hi]. When v
is below u both roots are positive (the obstacle comes towards the robot, or the robot catches
up with it at an angle); one of them is drawn with equal odds.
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
    passing_time_s,
    register_family,
    sim_seed,
    straight_scenario,
    uniform,
)
from mecanav.world.obstacles import ObstacleSpec

SPEED_MARGIN_M_S = 0.005
"""Smallest excess of the obstacle speed over u |sin β| (keeps the closing speed away from a
double root) [m/s]."""


@dataclass(frozen=True)
class ObliqueOptions(StraightOptions):
    """Constant-bearing collision courses: bearing, speed, meeting point, size."""

    bearing_deg: tuple[float, float] = (-90.0, 90.0)
    """Range of the approach bearing from the robot's heading, positive left [deg]."""
    speed_m_s: tuple[float, float] = (0.1, 0.5)
    """Obstacle speed range [m/s] (raised to u |sin β| where a course needs it)."""
    meeting_frac: tuple[float, float] = (0.35, 0.65)
    """Where the courses meet, as a fraction of the path's length."""
    radius_m: tuple[float, float] = (0.1, 0.3)
    """Obstacle radius range [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("bearing_deg", self.bearing_deg, -90.0)
        if self.bearing_deg[1] > 90.0:
            raise ValueError(f"bearing_deg: must lie in [-90, 90] (got {self.bearing_deg!r})")
        check_range("speed_m_s", self.speed_m_s, 0.01)
        check_range("meeting_frac", self.meeting_frac)
        if self.meeting_frac[1] > 1.0:
            raise ValueError(f"meeting_frac: must lie in [0, 1] (got {self.meeting_frac!r})")
        check_range("radius_m", self.radius_m, 0.01)


def closing_speeds(u: float, v: float, bearing_rad: float) -> tuple[float, ...]:
    """Positive closing speeds w of a collision course at bearing β (see the module doc)."""
    disc = v * v - (u * math.sin(bearing_rad)) ** 2
    if disc < 0:
        return ()
    root = math.sqrt(disc)
    c = u * math.cos(bearing_rad)
    return tuple(w for w in (c + root, c - root) if w > 1e-9)


def _draw(o: ObliqueOptions, rng: np.random.Generator) -> Episode | None:
    u = o.robot_speed_m_s
    beta_deg = uniform(rng, o.bearing_deg)
    beta = math.radians(beta_deg)
    lo = min(max(o.speed_m_s[0], u * abs(math.sin(beta)) + SPEED_MARGIN_M_S), o.speed_m_s[1])
    v = max(uniform(rng, (lo, o.speed_m_s[1])), u * abs(math.sin(beta)) + SPEED_MARGIN_M_S)
    roots = closing_speeds(u, v, beta)
    pick = int(rng.integers(0, 2))
    w = roots[pick % len(roots)]
    meeting_m = uniform(rng, o.meeting_frac) * o.length_m
    radius = uniform(rng, o.radius_m)
    seed = sim_seed(rng)
    t_meet = passing_time_s(meeting_m, u)
    vel = (u - w * math.cos(beta), -w * math.sin(beta))
    start = (meeting_m - vel[0] * t_meet, -vel[1] * t_meet)
    if not clear_of(start, radius, ((0.0, 0.0),)):
        return None
    obstacle = ObstacleSpec(radius_m=radius, position_m=start, velocity_m_s=vel)
    scenario = straight_scenario(o, (obstacle,), seed)
    params = common_params(scenario.obstacles, u, seed) | {
        "bearing_deg": beta_deg,
        "closing_speed_m_s": w,
        "meeting_m": meeting_m,
        "radius_m": radius,
    }
    return Episode(scenario, params)


@register_family("oblique", ObliqueOptions)
def oblique(options: ObliqueOptions) -> Family:
    """One obstacle on a constant-bearing collision course from anywhere in the front half."""
    return DrawnFamily("oblique", options, _draw)
