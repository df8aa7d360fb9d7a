"""What a scenario asks of the machine, estimated before it runs, and the checks across fields.

:func:`workload` counts what scales memory and time — control ticks, dynamics substeps, path
points, obstacles, sensors, tracks, prediction samples, the planner's colony, cycles and
via-points, the resampled path's points — and turns the counts into a rough estimate of the
peak memory and of the wall time of a run at nominal machine speed. :func:`check_workload`
refuses a run that would need more than :data:`MEMORY_BUDGET_BYTES` or more than
:data:`WALL_BUDGET_S`, with one line saying which setting to change.

The other checks need several sections at once: :func:`check_dynamics` refuses robot
parameters whose wheel damping makes the fixed-step integration diverge at the chosen
``dt_s``; :func:`check_goal` refuses a goal inside a static obstacle's footprint (the robot
could not stand there without touching it) and returns a warning for a goal that a moving
obstacle passes over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mecanav.planning.paths import NAMED_PATHS
from mecanav.scenario.validate import ConfigError
from mecanav.world.obstacles import KIND_CONSTANT_VELOCITY, KIND_PATROL, KIND_STATIC

if TYPE_CHECKING:
    from mecanav.scenario.config import Scenario

MEMORY_BUDGET_BYTES = 4 * 2**30
"""Largest peak memory a run may need (4 GiB)."""
WALL_BUDGET_S = 3600.0
"""Longest estimated wall time of a run (one hour)."""
MAX_HORIZON_S = 3600.0
"""Longest simulated time of a run [s] (``simulation.duration_s`` allows at most this)."""
RK4_STABILITY = 2.78
"""RK4 is stable for a decaying mode of rate lambda while lambda * dt is below about 2.785."""

# Rough costs on an idle machine (about what a run of one world measures: numpy calls on small
# arrays cost microseconds each); they err low, so that a refused run is clearly too much.
_TICK_S = 2e-4
"""Fixed cost of one control tick (planner, controller, bookkeeping) [s]."""
_STEP_S = 2e-4
"""One RK4 dynamics step of a small batch [s]."""
_WORLD_STEP_S = 1e-6
"""Each further world in an RK4 step [s]."""
_SENSE_S = 1e-3
"""Fixed cost of one sonar reading and tracker update [s]."""
_PAIR_S = 2e-8
"""One (world, obstacle or track, sensor) pair of the sonar or the tracker [s]."""
_SAMPLE_S = 5e-8
"""One (world, track, prediction sample) of the avoidance method [s]."""
_EVAL_S = 2e-8
"""One (candidate, segment, obstacle) term of the planner's cost [s]."""
_CYCLE_S = 2e-4
"""Fixed cost of one ABC cycle [s]."""
_BYTES = 8
_RECORD_FLOATS = 40
"""Numbers recorded per world and tick besides obstacles, sensors and tracks."""
_SAMPLE_TEMPORARIES = 14
"""(ticks, path points) arrays alive while the reference is sampled."""
_EXPORT_BYTES = 48
"""Memory of one number of trace.csv while it is written (a Python float in a list)."""


@dataclass(frozen=True)
class Workload:
    """The counts that scale a run's memory and time, and the estimates made from them."""

    horizon_s: float
    """Simulated time [s]."""
    ticks: int
    """Control ticks."""
    substeps: int
    """Dynamics steps per tick."""
    worlds: int
    """Worlds simulated together."""
    path_points: int
    """Vertices of the reference path."""
    obstacles: int
    """Obstacle slots per world."""
    sensors: int
    """Sonars (0 without sensing)."""
    tracks: int
    """Track slots per world (0 without sensing)."""
    prediction_samples: int
    """Samples per track of the avoidance method's prediction."""
    memory_bytes: float
    """Estimated peak memory of the run [B]."""
    wall_s: float
    """Estimated wall time of the run at nominal speed [s]."""
    planner_memory_bytes: float
    """Estimated peak memory of the ABC planner [B] (0 unless the path is optimized)."""
    planner_wall_s: float
    """Estimated wall time of the ABC planner [s] (0 unless the path is optimized)."""


def _path_geometry(scenario: Scenario) -> tuple[np.ndarray, float]:
    """The path's vertices (P, 2) as far as known before planning, and its nominal speed."""
    path = scenario.path
    if path.shape in NAMED_PATHS:
        named = NAMED_PATHS[path.shape]
        return np.asarray(named.points_m, dtype=float), path.speed_m_s or named.speed_for(
            path.blend_s
        )
    from mecanav.scenario.build import DEFAULT_SPEED_M_S

    points = np.asarray(path.points_m, dtype=float).reshape(-1, 2)
    if path.shape == "optimized":  # only start and goal are known before planning
        points = points[[0, -1]]
    return points, path.speed_m_s or DEFAULT_SPEED_M_S


def reference_duration_s(scenario: Scenario) -> float:
    """Duration of the path reference [s] (for an optimized path: of the straight line)."""
    points, speed = _path_geometry(scenario)
    seg = np.hypot(*np.diff(points, axis=0).T)
    seg_t = seg / speed
    return float(seg_t.sum() + min(scenario.path.blend_s, float(seg_t.min())))


def _options_int(obj: Any, *names: str, default: int = 0) -> int:
    """The first integer attribute of ``obj`` (or of its sub-configs) among ``names``."""
    for name in names:
        value = getattr(obj, name, None)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    for sub in vars(obj).values() if hasattr(obj, "__dict__") else ():
        if hasattr(sub, "__dataclass_fields__"):
            found = _options_int(sub, *names, default=-1)
            if found >= 0:
                return found
    return default


def _planner_cost(scenario: Scenario) -> tuple[float, float]:
    """(memory [B], wall time [s]) of planning an optimized path."""
    if scenario.path.shape != "optimized":
        return 0.0, 0.0
    cfg = scenario.planner
    k = max(1, sum(o.kind == KIND_STATIC for o in scenario.obstacles))
    segments = cfg.via_points + 1
    terms = cfg.colony_size * segments * k
    memory = 12.0 * _BYTES * terms + 4.0 * _BYTES * (2 * k) ** 2 * k
    evaluations = cfg.colony_size * (1 + 2 * cfg.max_cycles)
    wall = cfg.max_cycles * _CYCLE_S + evaluations * segments * k * _EVAL_S
    wall += (2 * k) ** 2 * k * _EVAL_S  # the visibility-graph yardstick
    return memory, wall


def workload(scenario: Scenario, n_worlds: int = 1) -> Workload:
    """Counts and estimates of running ``scenario`` (``n_worlds`` copies in one batch).

    A single run simulates the obstacle-free twin as well when there are obstacles; both
    recordings are kept, which the memory estimate counts.
    """
    sim = scenario.simulation
    horizon = sim.duration_s if sim.duration_s is not None else reference_duration_s(scenario) + 10
    ticks = math.floor(horizon / sim.control_period_s + 1e-9) + 1
    substeps = sim.substeps
    points, _ = _path_geometry(scenario)
    n_points = points.shape[0]
    if scenario.path.shape == "optimized":
        n_points = scenario.planner.via_points + 2
    k = len(scenario.obstacles)
    sensing = scenario.sonar.enabled
    s = scenario.sonar.layout.n_sensors if sensing else 0
    t = _options_int(scenario.perception, "max_tracks", default=8) if sensing else 0
    samples = _options_int(scenario.avoidance.options, "horizon_samples")
    runs = 2 if scenario.obstacles else 1
    per_tick = _RECORD_FLOATS + 2 * k + 2 * s + 6 * t
    memory = runs * (
        2.0 * _BYTES * ticks * n_worlds * per_tick
        + _SAMPLE_TEMPORARIES * _BYTES * ticks * n_points
        + _EXPORT_BYTES * ticks * (20 + 2 * k)
    )
    memory += 10.0 * _BYTES * n_worlds * max(t, 1) * max(samples, 1) * 4
    step = _STEP_S + n_worlds * _WORLD_STEP_S
    tick = _TICK_S + (_SENSE_S + n_worlds * (k + t) * s * _PAIR_S if sensing else 0.0)
    tick += n_worlds * t * samples * _SAMPLE_S
    wall = runs * ticks * (tick + substeps * step)
    planner_memory, planner_wall = _planner_cost(scenario)
    return Workload(
        horizon_s=horizon,
        ticks=ticks,
        substeps=substeps,
        worlds=n_worlds,
        path_points=n_points,
        obstacles=k,
        sensors=s,
        tracks=t,
        prediction_samples=samples,
        memory_bytes=memory,
        wall_s=wall,
        planner_memory_bytes=planner_memory,
        planner_wall_s=planner_wall,
    )


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.3g} h" if seconds >= 3600 else f"{seconds / 60:.3g} min"


def check_workload(scenario: Scenario, n_worlds: int = 1) -> Workload:
    """The workload of ``scenario``, after refusing one beyond the memory or time budget.

    Raises:
        ConfigError: one line naming what is too large and what to change.
    """
    path, sim = scenario.path, scenario.simulation
    if sim.duration_s is None:
        ref = reference_duration_s(scenario)
        if ref + 10 > MAX_HORIZON_S:
            speed = "" if path.speed_m_s is None else f" at speed_m_s = {path.speed_m_s:g} m/s"
            raise ConfigError(
                f"path: the reference lasts {ref:.3g} s{speed}, longer than a run may last "
                f"({MAX_HORIZON_S:g} s); raise path.speed_m_s or set a shorter "
                "simulation.duration_s"
            )
    w = workload(scenario, n_worlds)
    if w.memory_bytes > MEMORY_BUDGET_BYTES:
        raise ConfigError(
            f"simulation: the run would need about {_gib(w.memory_bytes)} of memory, more than "
            f"the {_gib(MEMORY_BUDGET_BYTES)} budget ({w.ticks} ticks x {w.path_points} path "
            f"points, {w.obstacles} obstacles, {w.tracks} tracks); shorten "
            "simulation.duration_s, raise simulation.control_period_s or use fewer path points, "
            "obstacles or perception tracks"
        )
    if w.wall_s > WALL_BUDGET_S:
        raise ConfigError(
            f"simulation: the run would take about {_hours(w.wall_s)} ({w.ticks} ticks x "
            f"{w.substeps} dynamics steps), more than the {_hours(WALL_BUDGET_S)} budget; raise "
            "simulation.dt_s or simulation.control_period_s, or shorten simulation.duration_s"
        )
    _check_planner(scenario, w)
    return w


def _check_planner(scenario: Scenario, w: Workload) -> None:
    cfg = scenario.planner
    if w.planner_memory_bytes > MEMORY_BUDGET_BYTES or w.planner_wall_s > WALL_BUDGET_S:
        what = (
            f"about {_gib(w.planner_memory_bytes)} of memory"
            if w.planner_memory_bytes > MEMORY_BUDGET_BYTES
            else f"about {_hours(w.planner_wall_s)}"
        )
        raise ConfigError(
            f"planner: planning would need {what} (colony_size {cfg.colony_size} x max_cycles "
            f"{cfg.max_cycles} x via_points {cfg.via_points}); lower planner.colony_size, "
            "planner.max_cycles or planner.via_points, or use fewer static obstacles"
        )
    if scenario.path.shape == "optimized":
        points, _ = _path_geometry(scenario)
        straight = float(np.hypot(*(points[-1] - points[0])))
        # the planned path is longer than the straight line; allow a factor of 10 for detours
        resampled = 10.0 * straight / cfg.resample_spacing_m
        if 16.0 * resampled * _SAMPLE_TEMPORARIES > MEMORY_BUDGET_BYTES:
            raise ConfigError(
                f"planner.resample_spacing_m: {cfg.resample_spacing_m:g} m would resample the "
                f"path into about {resampled:.3g} points; raise planner.resample_spacing_m"
            )


def check_dynamics(scenario: Scenario) -> None:
    """Refuse robot parameters whose viscous wheel friction diverges at ``dt_s``.

    Viscous friction b_v at every wheel damps the base's translation at the rate
    4 b_v / (r² m̄) and its rotation at 4 b_v L² / (r² Ī) [1/s]; fixed-step RK4 diverges once
    rate · dt exceeds about 2.785. (Coulomb friction and the motor's torque-speed envelope
    are bounded, so at worst they chatter; they cannot make the state grow without bound.)

    Raises:
        ConfigError: naming the rate and the largest ``dt_s`` that keeps the integration stable.
    """
    p, dt = scenario.robot, scenario.simulation.dt_s
    r2 = p.wheel_radius_m**2
    rate = max(
        4 * p.viscous_friction_nm_s / (r2 * p.mass_bar_kg),
        4 * p.viscous_friction_nm_s * p.lever_m**2 / (r2 * p.inertia_bar_kg_m2),
    )
    if rate * dt > RK4_STABILITY:
        raise ConfigError(
            f"robot.viscous_friction_nm_s: {p.viscous_friction_nm_s:g} N m s/rad damps the base "
            f"at {rate:.3g} 1/s, too fast for simulation.dt_s = {dt:g} s (the integration would "
            f"diverge); use dt_s <= {RK4_STABILITY / rate:.3g} s or less friction, more mass "
            "or larger wheels"
        )


def goal_m(scenario: Scenario) -> np.ndarray:
    """The path's goal (2,) [m]: its last vertex."""
    points, _ = _path_geometry(scenario)
    return points[-1]


def check_goal(scenario: Scenario) -> list[str]:
    """Refuse a goal inside a static obstacle's footprint; warn about moving ones over it.

    The footprint is the set of robot positions that touch the obstacle: within obstacle
    radius + robot radius of its centre.

    Returns:
        One line per moving obstacle whose motion passes over the goal's footprint.

    Raises:
        ConfigError: for the first static obstacle whose footprint holds the goal.
    """
    goal = goal_m(scenario)
    robot_r = scenario.robot.radius_m
    optimized = scenario.path.shape == "optimized"
    warnings = []
    for i, o in enumerate(scenario.obstacles, 1):
        reach = o.radius_m + robot_r
        if o.kind == KIND_STATIC and optimized:
            continue  # the planner refuses such a goal itself ("infeasible plan: the goal ...")
        if o.kind == KIND_STATIC:
            gap = float(np.hypot(*(goal - np.asarray(o.position_m)))) - reach
            if gap < 0:
                raise ConfigError(
                    f"obstacles[{i}]: the goal ({goal[0]:g}, {goal[1]:g}) is inside this static "
                    f"obstacle's footprint (the robot there would overlap it by {-gap:.3g} m); "
                    "move the goal or the obstacle"
                )
            continue
        if _passes_over(o, goal, reach):
            warnings.append(
                f"obstacles[{i}]: this moving obstacle passes over the goal ({goal[0]:g}, "
                f"{goal[1]:g}); the robot may have to wait for it there"
            )
    return warnings


def _passes_over(o: Any, goal: np.ndarray, reach: float) -> bool:
    """Whether a patrol's polyline or a constant-velocity ray comes within ``reach`` of goal."""
    if o.kind == KIND_PATROL:
        pts = np.asarray(o.waypoints_m, dtype=float)
        if o.patrol == "loop":
            pts = np.vstack([pts, pts[:1]])
        return _polyline_distance(pts, goal) < reach
    if o.kind == KIND_CONSTANT_VELOCITY:
        p0, v = np.asarray(o.position_m), np.asarray(o.velocity_m_s)
        vv = float(v @ v)
        t = max(0.0, float((goal - p0) @ v) / vv) if vv > 0 else 0.0
        return float(np.hypot(*(p0 + t * v - goal))) < reach
    return False


def _polyline_distance(points: np.ndarray, p: np.ndarray) -> float:
    a, b = points[:-1], points[1:]
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))


MAX_NAME_CHARS = 200
"""Longest scenario name."""


def check_name(name: str) -> str:
    """A scenario name as a label: not empty, printable, at most MAX_NAME_CHARS long.

    The name may hold any printable character (it is turned into a folder name only by
    :func:`mecanav.runner.folder_name`).

    Raises:
        ConfigError: naming what is wrong.
    """
    if not name.strip():
        raise ConfigError("name: must not be empty")
    bad = next((c for c in name if not c.isprintable()), None)
    if bad is not None:
        raise ConfigError(f"name: must be printable text (got the control character {bad!r})")
    if len(name) > MAX_NAME_CHARS:
        raise ConfigError(f"name: must be at most {MAX_NAME_CHARS} characters (got {len(name)})")
    return name


def check_path(scenario: Scenario) -> None:
    """Refuse a named path whose blend leaves it no time (its speed would not be positive)."""
    path = scenario.path
    if path.shape in NAMED_PATHS and path.speed_m_s is None:
        named = NAMED_PATHS[path.shape]
        if not path.blend_s < named.duration_s:
            raise ConfigError(
                f"path.blend_s: must be shorter than the {path.shape} path's "
                f"{named.duration_s:g} s (got {path.blend_s:g}); or set path.speed_m_s"
            )


def check_faults(scenario: Scenario) -> list[str]:
    """Refuse faults of sensors the sonar does not have; warn about faults with no effect.

    Raises:
        ConfigError: naming the fault.
    """
    warnings = []
    n_sensors = scenario.sonar.layout.n_sensors
    odometry = getattr(scenario.perception, "pose_source", "true") == "odometry"
    for i, f in enumerate(scenario.faults, 1):
        if f.sensor is not None:
            if not scenario.sonar.enabled:
                raise ConfigError(f"faults[{i}]: a {f.kind} fault needs [sonar] enabled = true")
            if f.sensor > n_sensors:
                raise ConfigError(
                    f"faults[{i}].sensor: must be in [1, {n_sensors}] (the sonar has "
                    f"{n_sensors} sensors; got {f.sensor})"
                )
        if f.kind == "encoder_bias" and not odometry:
            warnings.append(
                f"faults[{i}]: encoder_bias only affects odometry, which is not used "
                '(perception.pose_source = "true")'
            )
    return warnings


def check_scenario(scenario: Scenario) -> list[str]:
    """Every check across sections: path, dynamics, faults, goal, workload.

    Returns:
        Warnings, one line each (the CLI prints them).

    Raises:
        ConfigError: for the first problem found.
    """
    check_path(scenario)
    check_dynamics(scenario)
    warnings = check_faults(scenario)
    warnings += check_goal(scenario)
    warnings += check_blind(scenario)
    check_workload(scenario)
    return warnings


def check_blind(scenario: Scenario) -> list[str]:
    """A warning when the sonar can hear nothing although there are obstacles to hear.

    A dropped HC-SR04 reading is a missing echo, which no sensor can tell from free space: with
    every reading dropped the robot is blind, and the health monitor has no track to judge the
    sensors against.
    """
    sonar = scenario.sonar
    if scenario.obstacles and sonar.enabled and sonar.dropout_prob >= 1.0:
        return [
            f"{scenario.source}: sonar.dropout_prob = 1 drops every reading: the robot is "
            "blind to every obstacle (lower it, or set sonar.enabled = false to say so)"
        ]
    return []
