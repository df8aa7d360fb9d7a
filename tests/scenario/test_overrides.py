"""``--set section.key=value``: parsed as TOML, validated like the file, one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from cli_helpers import mecanav
from mecanav.scenario.config import default_scenario, scenario_from_dict
from mecanav.scenario.overrides import apply_overrides, parse_overrides, parse_value
from mecanav.scenario.validate import ConfigError


def test_values_are_read_as_toml_or_bare_strings() -> None:
    assert parse_value("0.3") == 0.3 and parse_value("3") == 3
    assert parse_value("true") is True
    assert parse_value("[1, 2.5]") == [1, 2.5]
    assert parse_value('"quoted"') == "quoted" and parse_value("kalman") == "kalman"
    assert parse_overrides(["a.b=1", "a.c=x", "a.b=2"]) == {"a": {"b": 2, "c": "x"}}


def test_overrides_equal_the_same_values_in_the_file() -> None:
    table = {
        "name": "t",
        "simulation": {"dt_s": 0.01, "control_period_s": 0.03, "initial_pose": [0.1, 0, 0]},
        "sonar": {"fov_deg": 21.0, "layout": [[0, 0], [90, 90]]},
        "perception": {"method": "two_point", "gate_m": 0.5},
        "avoidance": {"method": "priority"},
        "robot": {"radius_m": 0.3},
        "path": {"shape": "question_mark_2"},
        "health": {"enabled": False},
        "controller": {"reallocation": {"min_fit": 0.8}},
    }
    from_file = scenario_from_dict(table)
    items = [
        "simulation.dt_s=0.01", "simulation.control_period_s=0.03",
        "simulation.initial_pose=[0.1, 0, 0]", "sonar.fov_deg=21", "sonar.layout=[[0, 0], [90, 90]]",
        "perception.method=two_point", "perception.gate_m=0.5", "avoidance.method=priority",
        "robot.radius_m=0.3", "path.shape=question_mark_2", "health.enabled=false",
        "controller.reallocation.min_fit=0.8",
    ]  # fmt: skip
    from_set = apply_overrides(scenario_from_dict({"name": "t"}), parse_overrides(items))
    assert from_set == from_file


def test_method_options_follow_the_method() -> None:
    sc = apply_overrides(default_scenario(), parse_overrides(["avoidance.method=priority"]))
    assert sc.avoidance.method == "priority"
    assert type(sc.avoidance.options).__name__ != "NoOptions"
    sonar = apply_overrides(default_scenario(), parse_overrides(["sonar.mount_radius_m=0.2"]))
    assert sonar.sonar.layout.mount_radius_m == 0.2
    assert sonar.sonar.layout.mount_angle_rad == default_scenario().sonar.layout.mount_angle_rad
    assert math.isclose(sonar.sonar.fov_deg, default_scenario().sonar.fov_deg)


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("sonar.fov_dg=20", "--set sonar.fov_dg: unknown key; did you mean 'fov_deg'?"),
        ("sonar.fov_deg=abc", "--set sonar.fov_deg: must be a number (got str 'abc')"),
        ("sonar.fov_deg=200", "--set sonar.fov_deg: must be in (0, 180)"),
        ("simulation.control_period_s=0.03", "whole multiple of dt_s"),
        ("avoidance.method=priorty", "unknown avoidance method 'priorty'"),
        ("avoidance.gain=1", "the avoidance method 'none' has no options"),
        ("perception.method=kalmn", "unknown tracker 'kalmn'"),
        ("robt.radius_m=1", "--set robt: unknown key; did you mean 'robot'?"),
        ("obstacles.radius_m=1", "obstacles: cannot be set with --set"),
        ("fov_deg=20", "expected section.key=value"),
        ("sonar.fov_deg", "expected section.key=value"),
        ("controller.reallocation.min_fit=2", "--set controller.reallocation.min_fit: must be"),
        ("controller.reallocation.a.b=1", "expected section.key=value"),
        ("health.enabled=maybe", "--set health.enabled: must be true or false"),
    ],
)
def test_bad_overrides_name_the_key(item: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(default_scenario(), parse_overrides([item]))
    assert message in str(info.value) and "\n" not in str(info.value)


SHORT = """
name = "set_test"
[path]
shape = "polyline"
points_m = [[0, 0], [0.6, 0]]
speed_m_s = 0.3
"""


def test_run_and_plan_take_set(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT)
    out = tmp_path / "out"
    res = mecanav("run", str(scenario), "--out", str(out), "--set", "simulation.seed=11",
                  "--set", "path.speed_m_s=0.2")  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 11
    assert summary["reference_duration_s"] == pytest.approx(0.6 / 0.2 + 0.5)

    bad = mecanav("run", str(scenario), "--out", str(tmp_path / "bad"), "--set", "path.sped_m_s=1")
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "mecanav: error: --set path.sped_m_s: unknown key; did you mean 'speed_m_s'?"
    ]
    assert not (tmp_path / "bad").exists()

    plan = tmp_path / "p.toml"
    plan.write_text(SHORT.replace('"polyline"', '"optimized"') + "[planner]\nmax_cycles = 5\n")
    res = mecanav("plan", str(plan), "--out", str(tmp_path / "plan"), "--set", "planner.colony_size=8",
                  "--set", "planner.seed=4")  # fmt: skip
    assert res.returncode == 0, res.stderr
    planner = json.loads((tmp_path / "plan" / "plan.json").read_text())["planner"]
    assert planner["colony_size"] == 8 and planner["seed"] == 4 and planner["max_cycles"] == 5
    bad = mecanav("plan", str(plan), "--set", "planner.colony_size=-3")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
