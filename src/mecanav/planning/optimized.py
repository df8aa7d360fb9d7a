"""The optimized path of a scenario: ABC (path_optimization.py) around its static obstacles.

Start and goal are the first and last of ``[path] points_m`` (intermediate points are ignored),
the obstacles are the scenario's static ``[[obstacles]]`` and the robot radius is
``[robot] radius_m``; ``[planner]`` sets the budget, weights, clearance and seed. Moving
obstacles are ignored: the plan goes around the static ones only, and whatever moves is left to
the avoidance method.

Plans are cached on their inputs, so a batch of many worlds sharing one optimized path (and
the obstacle-free twin of a run) plans once.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from mecanav.planning.path_optimization import PlannerConfig, PlanResult, plan_path
from mecanav.world.obstacles import KIND_STATIC

if TYPE_CHECKING:
    from mecanav.scenario.config import Scenario

Point = tuple[float, float]
Circle = tuple[float, float, float]


def static_obstacles(scenario: Scenario) -> np.ndarray:
    """The scenario's static obstacles as (K, 3) rows (x, y, radius) [m]; K may be 0."""
    rows = [
        (o.position_m[0], o.position_m[1], o.radius_m)
        for o in scenario.obstacles
        if o.kind == KIND_STATIC and o.position_m is not None
    ]
    return np.array(rows, dtype=float).reshape(-1, 3)


def endpoints(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (2,) [m]: the first and last of ``[path] points_m``.

    Raises:
        ValueError: if ``points_m`` has fewer than two points.
    """
    points = scenario.path.points_m
    if points is None or len(points) < 2:
        n = 0 if points is None else len(points)
        raise ValueError(
            f"path.points_m: planning needs a start and a goal (at least two points, got {n})"
        )
    return np.asarray(points[0], dtype=float), np.asarray(points[-1], dtype=float)


def _check_endpoints(
    start: np.ndarray, goal: np.ndarray, obstacles: np.ndarray, margin_m: float
) -> None:
    """Raise if start or goal lies inside an obstacle's inflated margin (no plan can exist)."""
    for label, point in (("start", start), ("goal", goal)):
        for i, (x, y, r) in enumerate(obstacles, 1):
            gap = float(np.hypot(point[0] - x, point[1] - y)) - (r + margin_m)
            if gap < 0:
                raise ValueError(
                    f"infeasible plan: the {label} ({point[0]:g}, {point[1]:g}) is inside the "
                    f"margin of static obstacle {i} (radius {r:g} m + robot radius + clearance "
                    f"= {r + margin_m:g} m, {-gap:.3g} m too close)"
                )


def _readonly(result: PlanResult) -> PlanResult:
    """Freeze the arrays of a cached plan so that no caller can change the shared copy."""
    for arr in (result.waypoints, result.path, result.history):
        arr.flags.writeable = False
    return result


@lru_cache(maxsize=32)
def _plan_cached(
    start: Point,
    goal: Point,
    obstacles: tuple[Circle, ...],
    robot_radius_m: float,
    config: PlannerConfig,
) -> PlanResult:
    result = plan_path(
        np.array(start), np.array(goal), np.array(obstacles).reshape(-1, 3), robot_radius_m, config
    )
    return _readonly(result)


def plan_between(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray,
    robot_radius_m: float,
    config: PlannerConfig,
) -> PlanResult:
    """A feasible plan from start to goal around static obstacles (cached on its inputs).

    Args:
        start: Start position (2,) [m].
        goal: Goal position (2,) [m].
        obstacles: Static obstacles (K, 3) rows (x, y, radius) [m].
        robot_radius_m: Robot body radius [m].
        config: Planner configuration.

    Returns:
        The plan; its arrays are read-only (they are shared by every caller).

    Raises:
        ValueError: if start or goal is inside an obstacle's margin, or no path keeping the
            clearance was found.
    """
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if np.allclose(start, goal):
        raise ValueError("infeasible plan: start and goal are the same point")
    _check_endpoints(start, goal, obstacles, robot_radius_m + config.clearance_m)
    result = _plan_cached(
        (float(start[0]), float(start[1])),
        (float(goal[0]), float(goal[1])),
        tuple((float(x), float(y), float(r)) for x, y, r in obstacles),
        float(robot_radius_m),
        config,
    )
    if not result.feasible:
        raise ValueError(
            "infeasible plan: no path keeping the clearance was found "
            f"(best path comes {-result.min_clearance_m + config.clearance_m:.3g} m into an "
            "obstacle's margin); the goal may be unreachable, or try a larger "
            "[planner] max_cycles or via_points or a smaller clearance_m"
        )
    return result


def plan_for(scenario: Scenario) -> PlanResult:
    """The optimized path of a scenario (see the module docstring; moving obstacles ignored).

    Args:
        scenario: A scenario whose ``[path] points_m`` gives start (first) and goal (last).

    Returns:
        A feasible plan around the scenario's static obstacles.

    Raises:
        ValueError: if there is no start and goal, or the plan is infeasible.
    """
    start, goal = endpoints(scenario)
    return plan_between(
        start, goal, static_obstacles(scenario), scenario.robot.radius_m, scenario.planner
    )
