"""The optimized path of a scenario: its start, goal and static obstacles handed to the planner.

Start and goal are the first and last of ``[path] points_m`` (intermediate points are ignored),
the obstacles are the scenario's static ``[[obstacles]]`` and the robot radius is
``[robot] radius_m``; ``[planner]`` sets the budget, weights, clearance and seed. Moving
obstacles are ignored: the plan goes around the static ones only, and whatever moves is left to
the avoidance method. The planning itself (and its cache) is
:func:`mecanav.planning.optimized.plan_between`.
"""

from __future__ import annotations

import numpy as np

from mecanav.planning.optimized import plan_between
from mecanav.planning.path_optimization import PlanResult
from mecanav.scenario.config import Scenario
from mecanav.world.obstacles import KIND_STATIC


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
