"""Turn validated scenarios into a simulator batch of N worlds, and plan a scenario's twin.

Whatever a scenario needs planned before it runs is planned here: the reference of an
optimized path (ABC around the static obstacles) and the obstacle-free twin that a run's extra
length and time are measured against.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from mecanav.control.reallocation import WheelMonitor
from mecanav.control.registry import make_controller
from mecanav.perception import make_tracker
from mecanav.perception.health import SensorHealthMonitor
from mecanav.planning.avoidance.base import PlannerContext, make_planner
from mecanav.planning.paths import NAMED_PATHS
from mecanav.planning.reference import TimedPolyline
from mecanav.scenario.config import PathConfig, Scenario
from mecanav.scenario.optimized import plan_for, static_obstacles
from mecanav.sensing import make_sensor
from mecanav.sensing.base import Sensor
from mecanav.sim.faults import FaultSchedule
from mecanav.sim.simulator import Batch, start_state
from mecanav.world.obstacles import ObstacleField

DEFAULT_SPEED_M_S = 0.28
"""Nominal speed of a polyline without ``speed_m_s`` [m/s] (the paper's mean ≈ 0.28 m/s)."""


def make_reference(path: PathConfig, scenario: Scenario | None = None) -> TimedPolyline:
    """The timed reference of a ``[path]`` table.

    With ``shape = "optimized"`` the reference runs through the ABC plan's waypoints (start,
    kept via-points, goal; the timed polyline blends the corners itself) at ``speed_m_s`` or
    the default speed. The plan goes around the scenario's static obstacles only: moving
    obstacles are ignored by the planner and left to the avoidance method.

    Args:
        path: The ``[path]`` table.
        scenario: The scenario the path belongs to; required for shape = "optimized" (its
            static obstacles, robot radius and ``[planner]``), unused otherwise.

    Raises:
        ValueError: for an optimized path without a scenario, or whose plan is infeasible.
    """
    if path.shape in NAMED_PATHS:
        named = NAMED_PATHS[path.shape]
        points = named.points_m
        speed = path.speed_m_s or named.speed_for(path.blend_s)
    elif path.shape == "optimized":
        if scenario is None:
            raise ValueError('make_reference: shape = "optimized" needs the scenario')
        points = np.array(plan_for(dataclasses.replace(scenario, path=path)).waypoints)
        speed = path.speed_m_s or DEFAULT_SPEED_M_S
    else:
        points = path.points_m
        speed = path.speed_m_s or DEFAULT_SPEED_M_S
    return TimedPolyline(
        points_m=np.asarray(points, dtype=float),
        speed_m_s=speed,
        blend_s=path.blend_s,
        heading=path.heading,
        fixed_heading_rad=float(np.deg2rad(path.heading_deg)),
        heading_blend_s=path.heading_blend_s,
    )


def obstacle_free_twin(scenario: Scenario) -> Scenario:
    """The obstacle-free twin of a scenario: the same run with no obstacles and no sensing.

    An optimized path is planned first (around this scenario's static obstacles) and the twin
    follows its waypoints as a polyline, so both runs share one reference. The twin keeps the
    robot, controller, clock, seed, pose source and avoidance method, and turns the sonars off:
    without obstacles no sonar has an echo, the tracker holds no track and the avoidance method
    never leaves its path, so the twin's states are bit for bit those it would have with
    sensing on, without the cost of sensing and tracking. (A method that looks round when it
    has sensors, as ``priority_active`` does, moves differently with them; its twin is then the
    run without that looking, so the extra time and length against it include what looking
    round costs.)

    Raises:
        ValueError: if the path is optimized and its plan is infeasible.
    """
    path = scenario.path
    if path.shape == "optimized":
        waypoints = tuple((float(x), float(y)) for x, y in plan_for(scenario).waypoints)
        path = dataclasses.replace(path, shape="polyline", points_m=waypoints)
    return dataclasses.replace(
        scenario,
        name=f"{scenario.name}_free",
        obstacles=(),
        path=path,
        sonar=dataclasses.replace(scenario.sonar, enabled=False),
    )


def world_seeds(seed: int, n_worlds: int) -> np.ndarray:
    """Per-world seeds (N,) derived from one run seed; world i's seed does not depend on N."""
    return np.array(
        [
            np.random.SeedSequence([seed, i]).generate_state(1, np.uint64)[0]
            for i in range(n_worlds)
        ],
        dtype=np.uint64,
    )


def _shared_key(s: Scenario) -> tuple:
    clock = (s.simulation.dt_s, s.simulation.control_period_s)
    key = (s.robot, s.controller, s.path, s.sonar, s.perception, s.avoidance, s.health, clock)
    if s.path.shape == "optimized":  # the planned reference depends on these too
        key += (s.planner, static_obstacles(s).tobytes())
    return key


def batch_key(scenario: Scenario) -> tuple:
    """What scenarios must have in common to run in one :func:`build_batch` call."""
    return _shared_key(scenario)


def build_batch(scenarios: Sequence[Scenario]) -> Batch:
    """One batch whose world i is ``scenarios[i]``.

    The worlds must share robot, controller, path and clock; obstacles, start pose and seed
    may differ, except that with an optimized path they must share ``[planner]`` and the
    static obstacles (the plan is made once, around the static obstacles only).

    Raises:
        ValueError: if the scenarios do not share what a batch shares.
    """
    if not scenarios:
        raise ValueError("build_batch: no scenarios")
    first = scenarios[0]
    if any(_shared_key(s) != _shared_key(first) for s in scenarios[1:]):
        raise ValueError(
            "build_batch: worlds must share robot, controller, path and time steps "
            "(and, for an optimized path, planner and static obstacles)"
        )
    ref = make_reference(first.path, first)
    states = np.concatenate(
        [
            start_state(ref, 1, None if s.initial_pose is None else _offset(ref, s))
            for s in scenarios
        ]
    )
    sensing = first.sonar.enabled
    obstacles = None
    if sensing or any(s.obstacles for s in scenarios):
        obstacles = ObstacleField.from_specs([list(s.obstacles) for s in scenarios])
    seeds = np.array([world_seeds(s.simulation.seed, 1)[0] for s in scenarios], dtype=np.uint64)
    sensor = make_sensor("sonar", first.sonar) if sensing else None
    layout = sensor.layout if sensor is not None else None
    context = PlannerContext(
        ref,
        first.robot,
        layout,
        first.simulation.control_period_s,
        obstacle_radius_m=getattr(first.perception.options, "obstacle_radius_m", 0.15),
        sonar_fov_deg=first.sonar.fov_deg,
        sonar_range_max_m=sensor.range_max_m if sensor is not None else None,
    )
    return Batch(
        params=first.robot,
        reference=ref,
        controller=make_controller(first.controller.method, first.controller.options, first.robot),
        initial_state=states,
        obstacles=obstacles,
        seeds=seeds,
        sensor=sensor,
        tracker=(make_tracker(first.perception, sensor, first.robot.radius_m) if sensing else None),
        planner=make_planner(first.avoidance.method, first.avoidance.options, context),
        odometry=first.perception.pose_source == "odometry",
        encoder_noise_std_rad_s=first.perception.encoder_noise_std_rad_s,
        faults=FaultSchedule.from_specs([s.faults for s in scenarios]),
        monitor=_monitor(first),
        health=_health(first, sensor),
        meta={
            "name": [s.name for s in scenarios],
            "seed": np.array([s.simulation.seed for s in scenarios]),
        },
    )


def _health(s: Scenario, sensor: Sensor | None) -> SensorHealthMonitor | None:
    """The sensor health monitor of the scenario, or None without sensing or when it is off."""
    if sensor is None or not s.health.enabled:
        return None
    return SensorHealthMonitor(
        s.health, sensor.layout, math.radians(s.sonar.fov_deg), sensor.range_max_m
    )


def _monitor(s: Scenario) -> WheelMonitor | None:
    """The wheel monitor of the shared controller settings, or None when it is off."""
    options = s.controller.reallocation
    if not options.enabled:
        return None
    return WheelMonitor(
        options, s.robot, s.simulation.control_period_s, s.simulation.kernels == "compiled"
    )


def _offset(ref: TimedPolyline, s: Scenario) -> np.ndarray:
    start = np.append(ref.points_m[0], ref.initial_heading_rad)
    return np.asarray(s.initial_pose, dtype=float) - start
