"""The ``static_clutter`` family: 5-15 static discs near and on the path, some touching.

Discs lie between 10 % and 90 % of the path's length, within ``spread_m`` of it; a share of
them sit on the path itself (within 0.1 m) and a share touch a disc placed before them (their
edges meet at a random angle). No disc comes within 0.3 m of the robot at its start or goal.
There are no walls: the robot can always go round the clutter.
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

ON_PATH_M = 0.1
"""Largest distance of an on-path disc's centre from the path [m]."""


@dataclass(frozen=True)
class StaticClutterOptions(StraightOptions):
    """Static discs: count, sizes, spread, shares on the path and touching."""

    n_obstacles: tuple[int, int] = (5, 15)
    """Range of the number of discs (both ends included)."""
    radius_m: tuple[float, float] = (0.05, 0.5)
    """Disc radius range [m]."""
    spread_m: float = 1.0
    """Largest lateral distance of a disc centre from the path [m]."""
    on_path_prob: float = 0.3
    """Probability that a disc sits on the path."""
    touching_prob: float = 0.3
    """Probability that a disc (after the first) touches one placed before it."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("n_obstacles", self.n_obstacles, 1)
        check_range("radius_m", self.radius_m, 0.01)
        if not self.spread_m >= 0:
            raise ValueError(f"spread_m: must be >= 0 (got {self.spread_m!r})")
        for name in ("on_path_prob", "touching_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}: must be in [0, 1] (got {getattr(self, name)!r})")


def _disc(
    o: StaticClutterOptions, rng: np.random.Generator, placed: list[ObstacleSpec]
) -> tuple[ObstacleSpec, str]:
    radius = uniform(rng, o.radius_m)
    if placed and rng.random() < o.touching_prob:
        other = placed[int(rng.integers(0, len(placed)))]
        assert other.position_m is not None
        angle = uniform(rng, (-math.pi, math.pi))
        d = other.radius_m + radius
        pos = (other.position_m[0] + d * math.cos(angle), other.position_m[1] + d * math.sin(angle))
        return ObstacleSpec(radius_m=radius, position_m=pos), "touching"
    x = uniform(rng, (0.1 * o.length_m, 0.9 * o.length_m))
    if rng.random() < o.on_path_prob:
        return ObstacleSpec(
            radius_m=radius, position_m=(x, uniform(rng, (-ON_PATH_M, ON_PATH_M)))
        ), "on_path"
    return ObstacleSpec(
        radius_m=radius, position_m=(x, uniform(rng, (-o.spread_m, o.spread_m)))
    ), "near"


def _draw(o: StaticClutterOptions, rng: np.random.Generator) -> Episode | None:
    n = integer(rng, o.n_obstacles)
    ends = ((0.0, 0.0), (o.length_m, 0.0))
    placed: list[ObstacleSpec] = []
    kinds: list[str] = []
    for _ in range(MAX_PLACEMENTS * n):
        if len(placed) == n:
            break
        disc, kind = _disc(o, rng, placed)
        assert disc.position_m is not None
        if clear_of(disc.position_m, disc.radius_m, ends):
            placed.append(disc)
            kinds.append(kind)
    if len(placed) < n:
        return None
    seed = sim_seed(rng)
    scenario = straight_scenario(o, tuple(placed), seed)
    params = common_params(scenario.obstacles, o.robot_speed_m_s, seed) | {
        "n_on_path": kinds.count("on_path"),
        "n_touching": kinds.count("touching"),
        "max_radius_m": max(s.radius_m for s in placed),
        "min_radius_m": min(s.radius_m for s in placed),
    }
    return Episode(scenario, params)


@register_family("static_clutter", StaticClutterOptions)
def static_clutter(options: StaticClutterOptions) -> Family:
    """Five to fifteen static discs of many sizes near and on the path, some touching."""
    return DrawnFamily("static_clutter", options, _draw)
