"""ABC path planning: clearance on the dense path, straight lines, honesty, config validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.planning.path_optimization import (
    PlannerConfig,
    PlanResult,
    build_problem,
    plan_path,
    resample_polyline,
    total_turning,
)
from mecanav.planning.visibility import segment_point_distance, shortest_path_length
from mecanav.viz.plan_plots import plot_convergence, plot_plan

ROBOT_M = 0.25
START = np.array([0.0, 0.0])
GOAL = np.array([10.0, 0.0])
SMALL = PlannerConfig(colony_size=20, limit=40, max_cycles=150, via_points=5)
"""A small budget (about 6,000 evaluations) that keeps these tests fast."""


def random_obstacles(seed: int) -> np.ndarray:
    """5-15 obstacles of radius 0.15-0.5 m between START and GOAL, ends clear of the margins."""
    rng = np.random.default_rng(seed)
    while True:
        k = int(rng.integers(5, 16))
        obs = np.column_stack(
            [rng.uniform(1.0, 9.0, k), rng.uniform(-1.5, 1.5, k), rng.uniform(0.15, 0.5, k)]
        )
        inflated = obs[:, 2] + ROBOT_M + SMALL.clearance_m
        ends = np.linalg.norm(np.stack([START, GOAL])[:, None] - obs[None, :, :2], axis=-1)
        if np.all(ends > inflated):
            return obs


def dense_gap(result: PlanResult, obstacles: np.ndarray) -> float:
    """Smallest edge-to-edge robot-obstacle gap along the resampled path, segments included."""
    p = result.path
    d = segment_point_distance(p[:-1, None], p[1:, None], obstacles[None, :, :2])
    return float(np.min(d - obstacles[:, 2] - ROBOT_M))


@pytest.mark.parametrize("seed", range(6))
def test_planned_path_keeps_the_margin_on_random_maps(seed: int) -> None:
    obstacles = random_obstacles(seed)
    cfg = dataclasses.replace(SMALL, seed=seed)
    res = plan_path(START, GOAL, obstacles, ROBOT_M, cfg)
    assert res.feasible
    gap = dense_gap(res, obstacles)
    assert gap >= cfg.clearance_m - 1e-9
    assert res.min_clearance_m == pytest.approx(gap, abs=1e-9)
    # the resampled path is the same polyline, finely split, from start to goal
    np.testing.assert_array_equal(res.path[0], START)
    np.testing.assert_array_equal(res.path[-1], GOAL)
    assert np.max(np.linalg.norm(np.diff(res.path, axis=0), axis=1)) <= cfg.resample_spacing_m
    total = np.sum(np.linalg.norm(np.diff(res.path, axis=0), axis=1))
    assert total == pytest.approx(res.length_m, rel=1e-12)
    # no path beats the exact optimum with the same inflation, and ABC gets near it
    assert res.yardstick_length_m <= res.length_m + 1e-9
    assert res.length_m <= 1.15 * res.yardstick_length_m
    assert res.history.shape == (cfg.max_cycles,)
    assert res.evaluations >= cfg.colony_size * (1 + 2 * cfg.max_cycles)


def test_no_obstacles_gives_the_exact_straight_segment() -> None:
    goal = np.array([3.0, 4.0])
    res = plan_path(START, goal, np.zeros((0, 3)), ROBOT_M, SMALL)
    np.testing.assert_array_equal(res.waypoints, [START, goal])
    assert res.length_m == 5.0
    assert res.smoothness_rad == 0.0
    assert res.min_clearance_m == np.inf
    assert res.feasible and res.evaluations == 0 and res.history.size == 0
    assert res.yardstick_length_m == 5.0
    cross = res.path[:, 0] * goal[1] - res.path[:, 1] * goal[0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)


def test_obstacles_off_the_line_give_the_straight_segment() -> None:
    obstacles = np.array([[5.0, 2.0, 0.3], [3.0, -1.5, 0.4]])
    res = plan_path(START, GOAL, obstacles, ROBOT_M, SMALL)
    np.testing.assert_array_equal(res.waypoints, [START, GOAL])
    assert res.length_m == 10.0 and res.feasible
    assert res.yardstick_length_m == 10.0


def test_single_obstacle_close_to_optimum() -> None:
    obstacles = np.array([[5.0, 0.0, 0.4]])
    res = plan_path(START, GOAL, obstacles, ROBOT_M, dataclasses.replace(SMALL, max_cycles=300))
    r = 0.4 + ROBOT_M + SMALL.clearance_m
    exact = 2 * np.sqrt(25 - r**2) + r * (np.pi - 2 * np.arccos(r / 5))
    assert res.yardstick_length_m == pytest.approx(exact, rel=1e-12)
    assert res.feasible
    assert exact <= res.length_m <= 1.01 * exact


def test_same_seed_same_result() -> None:
    obstacles = random_obstacles(11)
    a = plan_path(START, GOAL, obstacles, ROBOT_M, SMALL)
    b = plan_path(START, GOAL, obstacles, ROBOT_M, SMALL)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.history, b.history)
    c = plan_path(START, GOAL, obstacles, ROBOT_M, dataclasses.replace(SMALL, seed=1))
    assert not np.array_equal(a.history, c.history)


def test_unreachable_goal_is_reported_infeasible() -> None:
    ang = np.linspace(0.0, 2.0 * np.pi, 10, endpoint=False)
    ring = np.column_stack([5 + 1.6 * np.cos(ang), 1.6 * np.sin(ang), np.full(10, 0.3)])
    cfg = dataclasses.replace(SMALL, max_cycles=20)
    res = plan_path(START, np.array([5.0, 0.0]), ring, ROBOT_M, cfg)
    assert not res.feasible
    assert res.yardstick_length_m == np.inf
    assert res.min_clearance_m < cfg.clearance_m


def test_start_inside_the_margin_is_reported_infeasible() -> None:
    obstacles = np.array([[0.5, 0.0, 0.2]])  # edge gap at the start 0.05 m < 0.10 m
    res = plan_path(START, GOAL, obstacles, ROBOT_M, dataclasses.replace(SMALL, max_cycles=20))
    assert not res.feasible
    assert np.isnan(res.yardstick_length_m)
    assert res.min_clearance_m < SMALL.clearance_m


def test_penalty_sees_segments_not_just_vertices() -> None:
    """A segment through an obstacle whose ends are both clear must be penalized."""
    problem = build_problem(START, GOAL, np.array([[5.0, 0.0, 0.3]]), ROBOT_M, SMALL)
    straight = np.stack([START, [2.0, 0.0], [8.0, 0.0], GOAL])[None]
    assert problem.penalty(straight)[0] >= SMALL.penalty_per_hit + SMALL.penalty_per_m * 0.65
    around = np.stack([START, [2.0, 1.5], [8.0, 1.5], GOAL])[None]
    assert problem.penalty(around)[0] == 0.0


def test_smoothness_is_total_turning_and_invariant() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    assert total_turning(square) == pytest.approx(np.pi)
    assert total_turning(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])) == 0.0
    c, s = np.cos(1.1), np.sin(1.1)
    rotated = square @ np.array([[c, s], [-s, c]])
    assert total_turning(rotated) == pytest.approx(np.pi)
    assert total_turning(square[::-1]) == pytest.approx(np.pi)
    repeated = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert total_turning(repeated) == pytest.approx(0.0)  # a zero-length segment adds nothing


def test_resample_keeps_vertices_and_spacing() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.33]])
    out = resample_polyline(pts, 0.1)
    for p in pts:
        assert np.min(np.linalg.norm(out - p, axis=1)) == 0.0
    assert np.max(np.linalg.norm(np.diff(out, axis=0), axis=1)) <= 0.1 + 1e-15
    assert out.shape == (10 + 4 + 1, 2)


def test_via_points_are_kept_in_order_along_the_axis() -> None:
    problem = build_problem(START, GOAL, np.array([[5.0, 0.0, 0.3]]), ROBOT_M, SMALL)
    x = np.array([[8.0, 1.0, 2.0, -1.0, 5.0, 0.0, 1.0, 1.0, 9.0, 0.0]])
    out = problem.repair(x).reshape(-1, 2)
    assert np.all(np.diff(out[:, 0]) >= 0.0)
    assert sorted(map(tuple, out)) == sorted(map(tuple, x.reshape(-1, 2)))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("colony_size", 0),
        ("limit", -1),
        ("max_cycles", 0),
        ("via_points", 0),
        ("w_length", 0.0),
        ("resample_spacing_m", 0.0),
        ("penalty_per_m", -1.0),
        ("w_smoothness", -0.1),
        ("clearance_m", -0.01),
    ],
)
def test_bad_config_raises(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"{field}: must be"):
        PlannerConfig(**{field: value})


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="robot_radius_m"):
        plan_path(START, GOAL, np.zeros((0, 3)), -0.1, SMALL)
    with pytest.raises(ValueError, match="radius"):
        plan_path(START, GOAL, np.array([[5.0, 0.0, 0.0]]), ROBOT_M, SMALL)


def test_yardstick_uses_the_same_inflation() -> None:
    obstacles = random_obstacles(3)
    res = plan_path(START, GOAL, obstacles, ROBOT_M, dataclasses.replace(SMALL, max_cycles=10))
    circles = obstacles.copy()
    circles[:, 2] += ROBOT_M + SMALL.clearance_m
    assert res.yardstick_length_m == shortest_path_length(START, GOAL, circles)


def test_plots_are_written(tmp_path) -> None:
    obstacles = random_obstacles(4)
    res = plan_path(START, GOAL, obstacles, ROBOT_M, dataclasses.replace(SMALL, max_cycles=30))
    plan_png = plot_plan(
        res, START, GOAL, obstacles, ROBOT_M, SMALL.clearance_m, tmp_path / "p.png"
    )
    conv_png = plot_convergence(res.history, tmp_path / "c.png")
    assert plan_png.stat().st_size > 1000 and conv_png.stat().st_size > 1000
    assert plot_convergence(np.zeros(0), tmp_path / "e.png").exists()
