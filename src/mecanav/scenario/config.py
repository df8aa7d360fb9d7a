"""Scenario files (TOML) -> validated, typed configuration.

Sections (all SI, names carry units; every key has a default except what a scenario must say)::

    name = "example"
    [simulation]   # dt_s, control_period_s, duration_s, goal_tolerance_m, seed, initial_pose
    [robot]        # any RobotParams field
    [controller]   # method = "backstepping" and its gains
    [path]         # shape, points_m, speed_m_s, heading, heading_deg, blend_s, heading_blend_s
    [[obstacles]]  # radius_m, position_m, velocity_m_s, waypoints_m, speed_m_s, patrol, ...
    [sonar]        # enabled, fov_deg, range_min_m, range_max_m, noise..., firing, groups, layout
    [perception]   # method = "kalman" | "two_point" | "oracle", its options, pose_source, ...
    [avoidance]    # method = "none" | ... and its options
    [planner]      # ABC path planner of shape = "optimized": colony_size, limit, max_cycles,
                   # via_points, w_length, w_smoothness, clearance_m, seed, ...
    [[faults]]     # kind, sensor or wheel, start_s, end_s, value (see mecanav.sim.faults)

Every number is finite and within its field's declared range; the checks across sections
(budgets, the goal against static obstacles, the integration's stability) are in
:mod:`mecanav.scenario.limits`.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.bounds import bounded, check_bounds
from mecanav.control.backstepping import BacksteppingGains
from mecanav.control.reallocation import ReallocationOptions
from mecanav.control.registry import controller_entry
from mecanav.model.params import RobotParams
from mecanav.perception import PerceptionConfig
from mecanav.perception.config import option_names, owners_of, tracker_entry
from mecanav.perception.health import HealthOptions
from mecanav.planning.avoidance.base import NoOptions, planner_entry
from mecanav.planning.path_optimization import PlannerConfig
from mecanav.planning.paths import NAMED_PATHS
from mecanav.scenario.limits import check_name, check_scenario
from mecanav.scenario.validate import (
    ConfigError,
    build,
    check_keys,
    check_range,
    coerce,
    unknown_key_error,
)
from mecanav.sensing.sonar import SonarConfig, SonarLayout
from mecanav.sim.faults import FaultSpec
from mecanav.sim.simulator import SimConfig
from mecanav.world.obstacles import ObstacleSpec

PATH_SHAPES = (*NAMED_PATHS, "polyline", "optimized")


MIN_SEGMENT_M = 1e-6
"""Shortest segment of a polyline path [m]: consecutive points must be farther apart."""


def _check_distinct(points: Any) -> None:
    """ValueError naming the first pair of consecutive points closer than MIN_SEGMENT_M."""
    for i in range(1, len(points)):
        (x0, y0), (x1, y1) = points[i - 1], points[i]
        if math.hypot(x1 - x0, y1 - y0) <= MIN_SEGMENT_M:
            raise ValueError(
                f"points_m[{i}]: consecutive points must differ (point {i} repeats point "
                f"{i - 1}, ({x1:g}, {y1:g}))"
            )


@dataclass(frozen=True)
class PathConfig:
    """The ``[path]`` table: which path, how fast, and how the heading is held.

    With shape = "optimized" the path is planned by ABC (``[planner]``) from the first to the
    last of ``points_m`` around the scenario's static obstacles (moving ones are ignored by the
    planner); intermediate points are ignored.
    """

    shape: str = "question_mark_1"
    """A named shape (question_mark_1, question_mark_2), "polyline" or "optimized"."""
    points_m: tuple[tuple[float, float], ...] | None = bounded(None, "[-10000, 10000]", "m")
    """Vertices [m] for shape = "polyline"; start (first) and goal (last) for "optimized"."""
    speed_m_s: float | None = bounded(None, "(0, 10]", "m/s")
    """Nominal speed [m/s]; default: the named path's duration, or 0.28 m/s."""
    heading: str = "tangent"
    """"tangent" (face along the path) or "fixed"."""
    heading_deg: float = bounded(0.0, "[-360, 360]", "deg")
    """Desired heading when heading = "fixed" [deg]."""
    blend_s: float = bounded(0.5, "(0, 60]", "s")
    """Velocity blend at the start, each corner and the stop [s]."""
    heading_blend_s: float = bounded(2.0, "(0, 60]", "s")
    """Time over which the tangent heading turns at a corner [s]."""

    def __post_init__(self) -> None:
        if self.shape not in PATH_SHAPES:
            raise ValueError(f"shape: must be one of {list(PATH_SHAPES)} (got {self.shape!r})")
        if self.shape in ("polyline", "optimized") and (
            self.points_m is None or len(self.points_m) < 2
        ):
            n = 0 if self.points_m is None else len(self.points_m)
            what = "a polyline" if self.shape == "polyline" else "an optimized path (start, goal)"
            raise ValueError(f"points_m: {what} needs at least two points (got {n})")
        if self.shape == "polyline":
            _check_distinct(self.points_m)
        if self.speed_m_s is not None and not self.speed_m_s > 0:
            raise ValueError(f"speed_m_s: must be > 0 (got {self.speed_m_s})")
        if self.heading not in ("tangent", "fixed"):
            raise ValueError(f"heading: must be 'tangent' or 'fixed' (got {self.heading!r})")
        for name in ("blend_s", "heading_blend_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 (got {getattr(self, name)})")
        check_bounds(self)


@dataclass(frozen=True)
class ControllerConfig:
    """The ``[controller]`` table: a registered method and its options, and the
    ``[controller.reallocation]`` sub-table (wheel fault detection and torque reallocation)."""

    method: str = "backstepping"
    options: Any = field(default_factory=BacksteppingGains)
    reallocation: ReallocationOptions = field(default_factory=ReallocationOptions)


@dataclass(frozen=True)
class AvoidanceConfig:
    """The ``[avoidance]`` table: a registered avoidance method and its options."""

    method: str = "none"
    options: Any = field(default_factory=NoOptions)


@dataclass(frozen=True)
class Scenario:
    """A whole validated scenario."""

    name: str
    simulation: SimConfig = field(default_factory=SimConfig)
    initial_pose: tuple[float, float, float] | None = bounded(None, "[-10000, 10000]")
    """Start pose [m, m, rad]; default: the path's start and initial heading."""
    robot: RobotParams = field(default_factory=RobotParams)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    path: PathConfig = field(default_factory=PathConfig)
    obstacles: tuple[ObstacleSpec, ...] = ()
    sonar: SonarConfig = field(default_factory=SonarConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    """ABC planner of ``[path] shape = "optimized"`` (unused by other shapes)."""
    faults: tuple[FaultSpec, ...] = ()
    """Sensor and wheel faults (``[[faults]]``)."""
    health: HealthOptions = field(default_factory=HealthOptions)
    """The sensor health monitor (``[health]``)."""
    source: str = "<built-in>"

    def with_seed(self, seed: int) -> Scenario:
        """The same scenario with another simulation seed."""
        return dataclasses.replace(self, simulation=dataclasses.replace(self.simulation, seed=seed))


_SCENARIO_FIELDS = {f.name: f for f in dataclasses.fields(Scenario)}

SECTIONS = (
    "name", "simulation", "robot", "controller", "path", "obstacles", "sonar", "perception", "avoidance",
    "planner", "faults", "health",
)  # fmt: skip


def _method_options(table: Any, where: str, default: str, lookup: Any) -> tuple[str, Any]:
    """(method, options) of a table with a registered ``method`` and that method's options."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: must be a table")
    method = coerce(str, table.get("method", default), f"{where}.method")
    try:
        entry = lookup(method)
    except ValueError as exc:
        raise ConfigError(f"{where}.{exc}") from exc
    options = {k: v for k, v in table.items() if k != "method"}
    return method, build(entry.options, options, where)


def _controller(table: Any) -> ControllerConfig:
    """``[controller]``: the method, its options and the ``reallocation`` sub-table."""
    if not isinstance(table, Mapping):
        raise ConfigError("controller: must be a table")
    table = dict(table)
    realloc = build(ReallocationOptions, table.pop("reallocation", {}), "controller.reallocation")
    method, options = _method_options(table, "controller", "backstepping", controller_entry)
    return ControllerConfig(method, options, realloc)


def _faults(value: Any) -> tuple[FaultSpec, ...]:
    if not isinstance(value, list):
        raise ConfigError("faults: must be an array of tables ([[faults]])")
    return tuple(build(FaultSpec, item, f"faults[{i}]") for i, item in enumerate(value, 1))


def _sonar(table: Any) -> SonarConfig:
    """``[sonar]``; ``layout = [[mount_deg, pointing_deg], ...]`` and ``mount_radius_m``."""
    if not isinstance(table, Mapping):
        raise ConfigError("sonar: must be a table")
    table = dict(table)
    layout = table.pop("layout", None)
    radius = table.pop("mount_radius_m", None)
    valid = {f.name for f in dataclasses.fields(SonarConfig)} | {"mount_radius_m"}
    check_keys(table, valid, "sonar")
    if layout is not None or radius is not None:
        pairs = (
            coerce(tuple[tuple[float, float], ...], layout, "sonar.layout")
            if layout is not None
            else None
        )
        r = 0.25 if radius is None else coerce(float, radius, "sonar.mount_radius_m")
        try:
            default = SonarLayout.paper()
            if pairs is None:
                pairs = tuple(
                    zip(
                        np.rad2deg(default.mount_angle_rad),
                        np.rad2deg(default.pointing_angle_rad),
                        strict=True,
                    )
                )
            table["layout"] = SonarLayout.from_degrees(pairs, mount_radius_m=r)
        except ValueError as exc:
            raise ConfigError(f"sonar.layout: {exc}") from exc
    return _build_with_objects(SonarConfig, table, "sonar")


def _perception(table: Any) -> PerceptionConfig:
    """``[perception]``: the shared settings and the tracker method's options in one table."""
    if not isinstance(table, Mapping):
        raise ConfigError("perception: must be a table")
    shared = set(PerceptionConfig.shared_names())
    rest = {k: v for k, v in table.items() if k not in shared or k == "method"}
    method = coerce(str, rest.get("method", "kalman"), "perception.method")
    try:
        tracker_entry(method)
    except ValueError as exc:
        raise ConfigError(f"perception.{exc}") from exc
    valid = option_names(method)
    for key in rest:
        if key != "method" and key not in valid:
            others = [m for m in owners_of(key) if m != method]
            if others:
                raise ConfigError(
                    f"perception.{key}: not an option of tracker {method!r} "
                    f"(an option of {', '.join(others)})"
                )
            raise unknown_key_error("perception", key, shared | set(valid))
    method, options = _method_options(rest, "perception", "kalman", tracker_entry)
    common = {k: v for k, v in table.items() if k in shared and k != "method"}
    return build(PerceptionConfig, {**common, "method": method, "options": options}, "perception")


def _build_with_objects(cls: type, table: dict[str, Any], where: str) -> Any:
    """``build`` for a table some of whose values are already built objects."""
    ready = {k: v for k, v in table.items() if dataclasses.is_dataclass(v)}
    rest = {k: v for k, v in table.items() if k not in ready}
    base = build(cls, rest, where)
    try:
        return dataclasses.replace(base, **ready) if ready else base
    except ValueError as exc:
        raise ConfigError(f"{where}.{exc}") from exc


def _simulation(table: Mapping[str, Any]) -> tuple[SimConfig, tuple[float, float, float] | None]:
    if not isinstance(table, Mapping):
        raise ConfigError("simulation: must be a table")
    table = dict(table)
    pose = table.pop("initial_pose", None)
    if pose is not None:
        pose = coerce(tuple[float, float, float], pose, "simulation.initial_pose")
        check_range(_SCENARIO_FIELDS["initial_pose"], pose, "simulation.initial_pose")
    valid = {f.name for f in dataclasses.fields(SimConfig)} | {"initial_pose"}
    check_keys(table, valid, "simulation")
    return build(SimConfig, table, "simulation"), pose


def _obstacles(value: Any) -> tuple[ObstacleSpec, ...]:
    if not isinstance(value, list):
        raise ConfigError("obstacles: must be an array of tables ([[obstacles]])")
    # counted from 1, like the obs<i> columns of trace.csv and the plots' legends
    return tuple(build(ObstacleSpec, item, f"obstacles[{i}]") for i, item in enumerate(value, 1))


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a parsed scenario table.

    Raises:
        ConfigError: naming the first offending field.
    """
    check_keys(data, SECTIONS, "")
    if "name" not in data:
        raise ConfigError("name: required (a short name for the run)")
    name = check_name(coerce(str, data["name"], "name"))
    sim, pose = _simulation(data.get("simulation", {}))
    scenario = Scenario(
        name=name,
        simulation=sim,
        initial_pose=pose,
        robot=build(RobotParams, data.get("robot", {}), "robot"),
        controller=_controller(data.get("controller", {})),
        path=build(PathConfig, data.get("path", {}), "path"),
        obstacles=_obstacles(data.get("obstacles", [])),
        sonar=_sonar(data.get("sonar", {})),
        perception=_perception(data.get("perception", {})),
        avoidance=AvoidanceConfig(
            *_method_options(data.get("avoidance", {}), "avoidance", "none", planner_entry)
        ),
        planner=build(PlannerConfig, data.get("planner", {}), "planner"),
        health=build(HealthOptions, data.get("health", {}), "health"),
        faults=_faults(data.get("faults", [])),
        source=source,
    )
    check_scenario(scenario)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        ConfigError: with the file name and the offending field in the message.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: no such file") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc})") from exc
    if not text.strip():
        raise ConfigError(f"{path}: empty file (expected a TOML scenario)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc
    try:
        return scenario_from_dict(data, source=str(path))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def default_scenario() -> Scenario:
    """The built-in default: the paper's Example 1 path without obstacles."""
    return Scenario(name="question_mark_1", source="<built-in>")
