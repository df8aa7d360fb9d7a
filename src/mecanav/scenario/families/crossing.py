"""The ``crossing`` family: one obstacle crossing a straight path perpendicularly.

Also the building blocks the crossing benchmarks use directly: :class:`Crossing`,
:func:`crossing_scenario`, :func:`straight_base` and :func:`crossing_sweep`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mecanav.scenario.config import PathConfig, Scenario
from mecanav.scenario.families.base import (
    DrawnFamily,
    Episode,
    Family,
    StraightOptions,
    approach_bearing_deg,
    check_range,
    clear_of,
    common_params,
    register_family,
    sim_seed,
    straight_scenario,
    uniform,
)
from mecanav.world.obstacles import ObstacleSpec


@dataclass(frozen=True)
class Crossing:
    """One perpendicular crossing of a straight path by one obstacle."""

    speed_m_s: float
    """Obstacle speed [m/s]."""
    side: int
    """+1: the obstacle comes from the path's right and moves to its left; -1: the reverse."""
    crossing_m: float
    """Where along the path it crosses, from the start [m]."""
    lead_s: float
    """How much earlier than the robot it reaches the crossing point [s] (negative: later)."""
    seed: int
    radius_m: float = 0.15
    """Obstacle radius [m]."""


def crossing_scenario(base: Scenario, c: Crossing) -> Scenario:
    """``base`` on a straight path along +x with one obstacle crossing it as ``c`` says.

    The obstacle is timed by the obstacle-free reference: it reaches (crossing_m, 0) lead_s
    before the reference does, so lead_s = 0 is a collision course.
    """
    ref_speed = base.path.speed_m_s or 0.28
    t_robot = base.path.blend_s / 2 + c.crossing_m / ref_speed
    t_obst = max(t_robot - c.lead_s, 0.0)
    y0 = -c.side * c.speed_m_s * t_obst
    obstacle = ObstacleSpec(
        radius_m=c.radius_m,
        position_m=(c.crossing_m, y0),
        velocity_m_s=(0.0, c.side * c.speed_m_s),
    )
    sim = dataclasses.replace(base.simulation, seed=c.seed)
    name = f"crossing_v{c.speed_m_s:.2f}_{'rl' if c.side > 0 else 'lr'}_x{c.crossing_m:.1f}_lead{c.lead_s:+.1f}"
    return dataclasses.replace(base, name=name, simulation=sim, obstacles=(obstacle,))


def straight_base(length_m: float = 8.0, speed_m_s: float = 0.28) -> Scenario:
    """A straight path along +x for crossing families."""
    path = PathConfig(shape="polyline", points_m=((0.0, 0.0), (length_m, 0.0)), speed_m_s=speed_m_s)
    return Scenario(name="straight", path=path)


def crossing_sweep(
    n: int,
    rng: np.random.Generator,
    speeds: tuple[float, float] = (0.1, 0.5),
    crossing_m: tuple[float, float] = (2.5, 5.5),
    lead_s: tuple[float, float] = (-1.0, 2.0),
) -> list[Crossing]:
    """``n`` random crossings: speed, side, crossing point and timing drawn uniformly."""
    return [
        Crossing(
            speed_m_s=float(rng.uniform(*speeds)),
            side=int(rng.choice([-1, 1])),
            crossing_m=float(rng.uniform(*crossing_m)),
            lead_s=float(rng.uniform(*lead_s)),
            seed=int(rng.integers(0, 2**31)),
        )
        for _ in range(n)
    ]


@dataclass(frozen=True)
class CrossingOptions(StraightOptions):
    """Perpendicular crossings: speed, side, crossing point, timing and size drawn uniformly."""

    speed_m_s: tuple[float, float] = (0.1, 0.5)
    """Obstacle speed range [m/s]."""
    crossing_frac: tuple[float, float] = (0.3, 0.7)
    """Where the obstacle crosses, as a fraction of the path's length."""
    lead_s: tuple[float, float] = (-1.0, 2.0)
    """How much earlier than the reference the obstacle reaches the crossing point [s]."""
    radius_m: tuple[float, float] = (0.1, 0.3)
    """Obstacle radius range [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("speed_m_s", self.speed_m_s, 0.01)
        check_range("crossing_frac", self.crossing_frac)
        if self.crossing_frac[1] > 1.0:
            raise ValueError(f"crossing_frac: must lie in [0, 1] (got {self.crossing_frac!r})")
        check_range("lead_s", self.lead_s, -float("inf"))
        check_range("radius_m", self.radius_m, 0.01)


def _draw(o: CrossingOptions, rng: np.random.Generator) -> Episode | None:
    c = Crossing(
        speed_m_s=uniform(rng, o.speed_m_s),
        side=int(rng.choice([-1, 1])),
        crossing_m=uniform(rng, o.crossing_frac) * o.length_m,
        lead_s=uniform(rng, o.lead_s),
        seed=sim_seed(rng),
        radius_m=uniform(rng, o.radius_m),
    )
    scenario = crossing_scenario(straight_scenario(o, (), c.seed), c)
    if not clear_of(scenario.obstacles[0].position_m, c.radius_m, ((0.0, 0.0),)):
        return None
    bearing = approach_bearing_deg((o.robot_speed_m_s, 0.0), (0.0, c.side * c.speed_m_s))
    params = common_params(scenario.obstacles, o.robot_speed_m_s, c.seed) | {
        "side": c.side,
        "crossing_m": c.crossing_m,
        "lead_s": c.lead_s,
        "radius_m": c.radius_m,
        "bearing_deg": bearing,
    }
    return Episode(scenario, params)


@register_family("crossing", CrossingOptions)
def crossing(options: CrossingOptions) -> Family:
    """One obstacle crosses the straight path perpendicularly, from either side."""
    return DrawnFamily("crossing", options, _draw)
