"""What every scenario family shares: the registry, the episode, seeding and the straight path.

A family is a seeded generator of scenarios of one kind of situation. It is registered by name
with :func:`register_family` together with the dataclass of its options; the factory takes the
options and returns an object whose ``episode(seed, index)`` gives episode ``index`` of the
family for a benchmark seed. Episode i depends only on (seed, index) and the options, never on
how many episodes are asked for: its random generator is derived from
``SeedSequence([seed, index, family constant])``.

Every episode of a family shares what a simulator batch must share (robot, controller, path,
clock), except where a family says otherwise (``paper``: one path per example).
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mecanav.registry import Registry
from mecanav.scenario.config import PathConfig, Scenario
from mecanav.sim.simulator import SimConfig
from mecanav.world.obstacles import ObstacleSpec

ParamValue = float | int | str
"""A value an episode records about what was drawn."""

ROBOT_RADIUS_M = 0.25
"""Body radius of the default robot [m], used to keep drawn obstacles off the start and goal."""
START_CLEARANCE_M = 0.3
"""Smallest edge-to-edge distance of a drawn obstacle from the robot's start and goal [m]."""
MAX_DRAWS = 100
"""Draws an episode may take before its options are declared unsatisfiable."""
MAX_PLACEMENTS = 20
"""Tries per obstacle of a draw that places obstacles one by one."""


@dataclass(frozen=True)
class Episode:
    """One drawn scenario of a family and what was drawn for it.

    ``params`` always holds ``sim_seed``, ``n_obstacles``, ``obstacle_speed_m_s`` (the fastest
    obstacle's speed, 0 for static ones), ``robot_speed_m_s`` and ``faster_than_robot``; a
    family whose obstacle approaches from one direction adds ``bearing_deg``.
    """

    scenario: Scenario
    params: dict[str, ParamValue]


class Family(Protocol):
    """A seeded generator of episodes."""

    name: str
    options: Any

    def episode(self, seed: int, index: int) -> Episode:
        """Episode ``index`` for benchmark seed ``seed``."""
        ...


FamilyFactory = Callable[[Any], Family]
FAMILIES: Registry[FamilyFactory] = Registry("family")

register_family = FAMILIES.register
family_entry = FAMILIES.entry
available_families = FAMILIES.names


def make_family(name: str, options: Any = None) -> Family:
    """Build the family ``name`` from its options object, a dict of options, or the defaults.

    Raises:
        ValueError: for an unknown name, listing the registered ones.
    """
    entry = family_entry(name)
    return FAMILIES.make(name, entry.options() if options is None else options)


def family_constant(name: str) -> int:
    """The family-specific constant of the seed sequence (CRC-32 of the name)."""
    return zlib.crc32(name.encode("utf-8"))


def episode_rng(name: str, seed: int, index: int) -> np.random.Generator:
    """The generator of episode ``index`` of family ``name`` for benchmark seed ``seed``."""
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be >= 0 (got {seed}, {index})")
    return np.random.default_rng(np.random.SeedSequence([seed, index, family_constant(name)]))


@dataclass(frozen=True)
class DrawnFamily:
    """A family whose episodes come from ``draw(options, rng)`` with the episode's generator."""

    name: str
    options: Any
    draw: Callable[[Any, np.random.Generator], Episode | None]
    """One draw from the generator; None rejects it (e.g. an obstacle on the start) and the
    next draw from the same generator is taken."""

    def episode(self, seed: int, index: int) -> Episode:
        """Episode ``index`` for benchmark seed ``seed``, named ``<family>_<index>``.

        Raises:
            ValueError: if the options let no draw through.
        """
        rng = episode_rng(self.name, seed, index)
        for _ in range(MAX_DRAWS):
            ep = self.draw(self.options, rng)
            if ep is not None:
                scenario = dataclasses.replace(ep.scenario, name=f"{self.name}_{index}")
                return Episode(scenario, ep.params)
        raise ValueError(f"{self.name}: no episode fits the options in {MAX_DRAWS} draws")


def clear_of(
    position_m: tuple[float, float], radius_m: float, points: tuple[tuple[float, float], ...]
) -> bool:
    """Whether a disc keeps START_CLEARANCE_M from the robot's body at each of ``points``."""
    reach = ROBOT_RADIUS_M + radius_m + START_CLEARANCE_M
    return all(math.dist(position_m, p) >= reach for p in points)


def check_range(name: str, value: tuple[float, float], low: float = 0.0) -> None:
    """Raise ValueError unless ``value`` is a finite (lo, hi) pair with low <= lo <= hi."""
    lo, hi = value
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi):
        raise ValueError(f"{name}: must be a range [lo, hi] with {low} <= lo <= hi (got {value!r})")


def uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """A float drawn uniformly from [lo, hi]."""
    return float(rng.uniform(bounds[0], bounds[1]))


def integer(rng: np.random.Generator, bounds: tuple[int, int]) -> int:
    """An integer drawn uniformly from lo..hi, both included."""
    return int(rng.integers(bounds[0], bounds[1] + 1))


def sim_seed(rng: np.random.Generator) -> int:
    """The simulation seed of an episode (its sonar noise and dropouts)."""
    return int(rng.integers(0, 2**31))


@dataclass(frozen=True)
class StraightOptions:
    """A straight path along +x from the origin, followed at a constant nominal speed."""

    length_m: float = 8.0
    """Length of the path [m]."""
    robot_speed_m_s: float = 0.28
    """Nominal speed of the path reference [m/s] (the paper's mean)."""
    time_limit_factor: float = 2.0
    """Time limit of an episode as a multiple of the reference's duration."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m >= 1.0):
            raise ValueError(f"length_m: must be >= 1 m (got {self.length_m!r})")
        if not 0 < self.robot_speed_m_s <= 1.0:
            raise ValueError(f"robot_speed_m_s: must be in (0, 1] (got {self.robot_speed_m_s!r})")
        if not self.time_limit_factor >= 1.0:
            raise ValueError(f"time_limit_factor: must be >= 1 (got {self.time_limit_factor!r})")


BLEND_S = PathConfig().blend_s
"""Velocity blend of the path reference at its start and stop [s]."""


def reference_duration_s(length_m: float, speed_m_s: float) -> float:
    """Duration of a straight reference of ``length_m`` at ``speed_m_s`` with its blends [s]."""
    return length_m / speed_m_s + BLEND_S


def passing_time_s(distance_m: float, speed_m_s: float) -> float:
    """Time at which the straight reference passes ``distance_m`` from its start [s].

    The start blend is symmetric, so after it the reference runs on the nominal timeline shifted
    by half a blend.
    """
    return BLEND_S / 2 + distance_m / speed_m_s


def line_scenario(
    start_m: tuple[float, float],
    goal_m: tuple[float, float],
    speed_m_s: float,
    time_limit_factor: float,
    obstacles: tuple[ObstacleSpec, ...],
    seed: int,
) -> Scenario:
    """A scenario on the straight path from ``start_m`` to ``goal_m``, with a time limit."""
    path = PathConfig(shape="polyline", points_m=(start_m, goal_m), speed_m_s=speed_m_s)
    length = math.dist(start_m, goal_m)
    limit = time_limit_factor * reference_duration_s(length, speed_m_s)
    sim = SimConfig(duration_s=limit, seed=seed)
    return Scenario(name="episode", simulation=sim, path=path, obstacles=obstacles)


def straight_scenario(
    options: StraightOptions, obstacles: tuple[ObstacleSpec, ...], seed: int
) -> Scenario:
    """A scenario on the straight path of ``options`` with these obstacles."""
    return line_scenario(
        (0.0, 0.0),
        (options.length_m, 0.0),
        options.robot_speed_m_s,
        options.time_limit_factor,
        obstacles,
        seed,
    )


def approach_bearing_deg(robot_velocity: np.ndarray, obstacle_velocity: np.ndarray) -> float:
    """Bearing from which an obstacle on a collision course is seen, robot frame [deg].

    On a collision course the obstacle sits, at every instant, along the robot's velocity
    relative to the obstacle, v_robot - v_obstacle: that direction's angle from the robot's
    heading (+x, positive to the left) is the constant bearing of the approach.
    """
    rel = np.asarray(robot_velocity, dtype=float) - np.asarray(obstacle_velocity, dtype=float)
    return float(np.degrees(np.arctan2(rel[1], rel[0])))


def obstacle_speed(spec: ObstacleSpec) -> float:
    """An obstacle's (initial or patrol) speed [m/s]; 0 for a static one."""
    if spec.speed_m_s is not None:
        return float(spec.speed_m_s)
    if spec.velocity_m_s is not None:
        return float(math.hypot(*spec.velocity_m_s))
    return 0.0


def common_params(
    obstacles: tuple[ObstacleSpec, ...], robot_speed_m_s: float, seed: int
) -> dict[str, ParamValue]:
    """The parameters every episode records: seed, count, fastest speed, faster than robot."""
    fastest = max((obstacle_speed(s) for s in obstacles), default=0.0)
    return {
        "sim_seed": seed,
        "n_obstacles": len(obstacles),
        "obstacle_speed_m_s": fastest,
        "robot_speed_m_s": robot_speed_m_s,
        "faster_than_robot": bool(fastest > robot_speed_m_s),
    }


@dataclass(frozen=True)
class Suite:
    """A named set of families with a number of runs each and option overrides.

    ``options`` maps a family name to option values; the key ``"family"`` applies to every
    family that has the option.
    """

    runs: int
    families: tuple[str, ...] | None = None
    """Family names; None: every registered family."""
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    description: str = ""

    def family_names(self) -> tuple[str, ...]:
        """The suite's families, in registry order when it takes them all."""
        return self.families if self.families is not None else available_families()


SUITES: dict[str, Suite] = {
    "standard": Suite(runs=100, description="every family, 100 runs each, default options"),
    "quick": Suite(
        runs=2,
        options={"family": {"length_m": 4.0}, "circle_crossing": {"circle_radius_m": 2.0}},
        description="every family, 2 runs each, 4 m paths: for tests and demos",
    ),
}
"""The benchmark's suites by name."""


@dataclass(frozen=True)
class AlongOptions(StraightOptions):
    """One obstacle moving along the path's line: speed, lateral offset, meeting point, size."""

    speed_m_s: tuple[float, float] = (0.1, 0.5)
    """Obstacle speed range [m/s]."""
    offset_m: tuple[float, float] = (-0.2, 0.2)
    """Lateral offset of the obstacle's line from the path, positive left [m]."""
    meeting_frac: tuple[float, float] = (0.35, 0.65)
    """Where the robot meets (or catches, or is caught by) the obstacle, as a fraction of the
    path's length, timed by the obstacle-free reference."""
    radius_m: tuple[float, float] = (0.1, 0.3)
    """Obstacle radius range [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("speed_m_s", self.speed_m_s, 0.01)
        check_range("offset_m", self.offset_m, -float("inf"))
        check_range("meeting_frac", self.meeting_frac)
        if self.meeting_frac[1] > 1.0:
            raise ValueError(f"meeting_frac: must lie in [0, 1] (got {self.meeting_frac!r})")
        check_range("radius_m", self.radius_m, 0.01)


def along_path_episode(o: AlongOptions, rng: np.random.Generator, direction: int) -> Episode | None:
    """An obstacle moving along +x (``direction`` +1) or -x (-1) that meets the reference.

    The obstacle is at (meeting point, offset) when the obstacle-free reference passes the
    meeting point, so with a zero offset the two are on a collision course. None if it would
    start on the robot.
    """
    u = o.robot_speed_m_s
    v = uniform(rng, o.speed_m_s)
    offset = uniform(rng, o.offset_m)
    meeting_m = uniform(rng, o.meeting_frac) * o.length_m
    radius = uniform(rng, o.radius_m)
    seed = sim_seed(rng)
    t_meet = passing_time_s(meeting_m, u)
    vel = (direction * v, 0.0)
    start = (meeting_m - vel[0] * t_meet, offset)
    if not clear_of(start, radius, ((0.0, 0.0),)):
        return None
    obstacle = ObstacleSpec(radius_m=radius, position_m=start, velocity_m_s=vel)
    scenario = straight_scenario(o, (obstacle,), seed)
    params = common_params(scenario.obstacles, u, seed) | {
        "bearing_deg": approach_bearing_deg((u, 0.0), vel),
        "offset_m": offset,
        "meeting_m": meeting_m,
        "radius_m": radius,
    }
    return Episode(scenario, params)
