"""mecanav plan and [path] shape = "optimized": outputs, errors, and following the plan."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cli_helpers import mecanav
from mecanav.planning import optimized
from mecanav.scenario import optimized as scenario_optimized
from mecanav.scenario.build import build_batch, make_reference
from mecanav.scenario.config import load_scenario
from mecanav.scenario.optimized import plan_for
from mecanav.scenario.validate import ConfigError

PLANNER = """
[planner]
colony_size = 20
max_cycles = 80
via_points = 4
clearance_m = 0.10
seed = 3
"""

OBSTACLES = """
[[obstacles]]
radius_m = 0.3
position_m = [1.5, 0.1]
[[obstacles]]
radius_m = 0.25
position_m = [2.6, -0.6]
[[obstacles]]
radius_m = 0.3
position_m = [3.4, 0.5]
"""

SCENARIO = (
    """
name = "plan_test"
[path]
shape = "optimized"
points_m = [[0.0, 0.0], [2.0, 3.0], [5.0, 0.0]]
speed_m_s = 0.4
"""
    + PLANNER
    + OBSTACLES
)

PLAN_KEYS = {
    "length_m", "smoothness_rad", "min_clearance_m", "cost", "evaluations", "yardstick_length_m",
    "length_ratio", "feasible", "waypoints_m", "planner", "wall_time_s",
}  # fmt: skip

TRACKING_TOLERANCE_M = 0.03
"""How far the tracked robot may come inside the planner's clearance."""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_plan_writes_path_json_and_plots(tmp_path: Path) -> None:
    scenario = _write(tmp_path, SCENARIO)
    out = tmp_path / "out"
    res = mecanav("plan", str(scenario), "--out", str(out))
    assert res.returncode == 0, res.stderr
    for name in ("path.csv", "plan.json", "plan.png", "convergence.png"):
        assert (out / name).stat().st_size > 0
    plan = json.loads((out / "plan.json").read_text())
    assert set(plan) >= PLAN_KEYS
    assert plan["feasible"] and plan["min_clearance_m"] >= 0.10 - 1e-9
    assert plan["evaluations"] > 0 and plan["planner"]["colony_size"] == 20
    assert plan["length_ratio"] == pytest.approx(plan["length_m"] / plan["yardstick_length_m"])
    assert 1.0 <= plan["length_ratio"] < 1.3
    with (out / "path.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["x", "y"]
    xy = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(xy[0], [0.0, 0.0])
    np.testing.assert_allclose(xy[-1], [5.0, 0.0])  # the middle point of points_m is ignored
    assert np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)) == pytest.approx(plan["length_m"])
    assert plan["waypoints_m"][0] == [0.0, 0.0] and plan["waypoints_m"][-1] == [5.0, 0.0]
    assert "path length" in res.stdout and "files written to" in res.stdout


@pytest.mark.parametrize(
    ("planner", "needle"),
    [
        ("[planner]\ncolony_size = 0\n", "planner.colony_size: must be > 0"),
        ("[planner]\ncolony = 20\n", "planner.colony: unknown key; did you mean 'colony_size'?"),
        ('[planner]\nmax_cycles = "many"\n', "planner.max_cycles: must be an integer"),
    ],
)
def test_bad_planner_exits_2_with_one_line_and_no_output(
    tmp_path: Path, planner: str, needle: str
) -> None:
    scenario = _write(tmp_path, SCENARIO.replace(PLANNER, planner))
    out = tmp_path / "out"
    res = mecanav("plan", str(scenario), "--out", str(out))
    assert res.returncode == 2
    assert needle in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == [scenario]


def test_infeasible_plan_exits_2_with_one_line(tmp_path: Path) -> None:
    goal_in_obstacle = SCENARIO.replace("[5.0, 0.0]]", "[3.5, 0.4]]")
    scenario = _write(tmp_path, goal_in_obstacle)
    out = tmp_path / "out"
    for command in ("plan", "run"):
        res = mecanav(command, str(scenario), "--out", str(out))
        assert res.returncode == 2, (command, res.stderr)
        assert "infeasible plan: the goal" in res.stderr and "obstacle 3" in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
        assert list(tmp_path.iterdir()) == [scenario]


def test_unreachable_goal_is_an_error(tmp_path: Path) -> None:
    ring = "".join(
        f"[[obstacles]]\nradius_m = 0.3\nposition_m = [{5 + np.cos(a):.4f}, {np.sin(a):.4f}]\n"
        for a in np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    )
    sc = load_scenario(_write(tmp_path, SCENARIO.replace(OBSTACLES, ring)))
    with pytest.raises(ValueError, match="infeasible plan: no path keeping the clearance"):
        plan_for(sc)


def test_optimized_path_needs_start_and_goal(tmp_path: Path) -> None:
    one_point = SCENARIO.replace("[[0.0, 0.0], [2.0, 3.0], [5.0, 0.0]]", "[[0.0, 0.0]]")
    with pytest.raises(ConfigError, match=r"path\.points_m: an optimized path .* two points"):
        load_scenario(_write(tmp_path, one_point))


def test_run_follows_the_optimized_path_without_contact(tmp_path: Path) -> None:
    scenario = _write(tmp_path, SCENARIO + "[sonar]\nenabled = false\n")
    out = tmp_path / "run"
    res = mecanav("run", str(scenario), "--out", str(out))
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached_goal"] and not summary["collided"]
    assert summary["min_clearance_m"] >= 0.10 - TRACKING_TOLERANCE_M
    plan = plan_for(load_scenario(scenario))
    assert summary["reference_length_m"] == pytest.approx(plan.length_m)
    assert summary["extra_length_m"] == pytest.approx(0.0, abs=1e-9)  # the twin shares the path


def test_reference_runs_through_the_waypoints_and_a_batch_plans_once(tmp_path: Path) -> None:
    moving = "[[obstacles]]\nradius_m = 0.2\nposition_m = [0.8, 0.0]\nvelocity_m_s = [0, 0.1]\n"
    sc = load_scenario(_write(tmp_path, SCENARIO.replace("seed = 3", "seed = 4") + moving))
    before = optimized._plan_cached.cache_info().misses
    batch = build_batch([sc.with_seed(i) for i in range(3)])
    assert optimized._plan_cached.cache_info().misses == before + 1
    plan = plan_for(sc)
    np.testing.assert_allclose(batch.reference.points_m, plan.waypoints)
    np.testing.assert_allclose(make_reference(sc.path, sc).points_m, plan.waypoints)
    assert (
        len(scenario_optimized.static_obstacles(sc)) == 3
    )  # the moving obstacle is not planned around
    with pytest.raises(ValueError, match="needs the scenario"):
        make_reference(sc.path)


def test_without_obstacles_the_optimized_path_is_the_straight_line(tmp_path: Path) -> None:
    sc = load_scenario(_write(tmp_path, SCENARIO.replace(OBSTACLES, "")))
    plan = plan_for(sc)
    np.testing.assert_allclose(plan.waypoints, [[0.0, 0.0], [5.0, 0.0]])
    assert plan.length_m == pytest.approx(5.0) and plan.smoothness_rad == 0.0
    np.testing.assert_allclose(plan.path[:, 1], 0.0)
    np.testing.assert_allclose(make_reference(sc.path, sc).points_m, [[0.0, 0.0], [5.0, 0.0]])


def test_plan_help_lists_options_with_defaults() -> None:
    res = mecanav("plan", "--help")
    assert res.returncode == 0
    assert "--out" in res.stdout and "runs/<name>_plan" in res.stdout
    assert "plan" in mecanav("--help").stdout
