"""A planned path between two points around static circles: ABC (path_optimization.py), checked.

The caller gives start, goal, the static obstacles as (x, y, radius) rows, the robot radius and
the planner configuration; nothing here knows where they came from. A plan is refused when the
start or the goal lies inside an obstacle's margin, or when the best path found does not keep
the clearance.

Plans are cached on their inputs, so a batch of many worlds sharing one optimized path (and
the obstacle-free twin of a run) plans once.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from mecanav.planning.path_optimization import PlannerConfig, PlanResult, plan_path

Point = tuple[float, float]
Circle = tuple[float, float, float]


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
