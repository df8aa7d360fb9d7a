"""Scenario files: every bad-input case gives one line naming file and field."""

from __future__ import annotations

from pathlib import Path

import pytest

from mecanav.scenario.config import default_scenario, load_scenario
from mecanav.scenario.validate import ConfigError


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def test_full_scenario_parses(tmp_path: Path) -> None:
    text = """
name = "full"
[simulation]
dt_s = 0.01
control_period_s = 0.02
duration_s = 50
seed = 3
initial_pose = [0.0, 0.1, 0.0]
[robot]
radius_m = 0.25
platform_mass_kg = 12
[controller]
method = "backstepping"
k1_xy_1_s = 3
[path]
shape = "polyline"
points_m = [[0, 0], [2, 0], [2, 2]]
speed_m_s = 0.3
heading = "fixed"
heading_deg = 30
[[obstacles]]
radius_m = 0.15
position_m = [1, 1]
velocity_m_s = [0, -0.2]
[[obstacles]]
radius_m = 0.2
position_m = [3, 3]
"""
    sc = load_scenario(_write(tmp_path, text))
    assert sc.name == "full" and sc.simulation.seed == 3 and sc.simulation.dt_s == 0.01
    assert sc.robot.platform_mass_kg == 12.0 and sc.controller.options.k1_xy_1_s == 3.0
    assert sc.path.points_m == ((0.0, 0.0), (2.0, 0.0), (2.0, 2.0))
    assert len(sc.obstacles) == 2 and sc.obstacles[0].velocity_m_s == (0.0, -0.2)
    assert sc.initial_pose == (0.0, 0.1, 0.0)


BAD = [
    ("", "empty file"),
    ("name = ", "not valid TOML"),
    ('name = "x"\n[robot]\nradius = 0.2\n', "robot.radius: unknown key; did you mean 'radius_m'?"),
    ('name = "x"\n[simulaton]\n', "simulaton: unknown key; did you mean 'simulation'?"),
    ('name = "x"\n[robot]\nradius_m = "big"\n', "robot.radius_m: must be a number"),
    ('name = "x"\n[robot]\nradius_m = -0.2\n', "robot.radius_m: must be > 0 (got -0.2)"),
    (
        'name = "x"\n[[obstacles]]\nradius_m = 0.1\nposition_m=[0,1]\n'
        "[[obstacles]]\nradius_m = -0.1\nposition_m=[0,1]\n",
        "obstacles[2].radius_m: must be",
    ),
    (
        'name = "x"\n[[obstacles]]\nradius_m = 0.1\nposition_m=[0,1]\nvelocty_m_s=[0,1]\n',
        "obstacles[1].velocty_m_s: unknown key; did you mean 'velocity_m_s'?",
    ),
    (
        'name = "x"\n[path]\nshape = "polyline"\npoints_m = [[0, 0]]\n',
        "path.points_m: a polyline needs at least two points",
    ),
    ('name = "x"\n[path]\nspeed_m_s = 0\n', "path.speed_m_s: must be > 0"),
    ('name = "x"\n[path]\nshape = "circle"\n', "path.shape: must be one of"),
    ('name = "x"\n[simulation]\ndt_s = -1\n', "simulation.dt_s: must be > 0"),
    ('name = "x"\n[simulation]\nseed = 1.5\n', "simulation.seed: must be an integer"),
    ('name = "x"\n[controller]\nmethod = "pid"\n', "controller.method: unknown controller 'pid'"),
    ('name = "x"\n[controller]\nk1 = 2\n', "controller.k1: unknown key"),
    ('name = "x"\n[perception]\nmethod = "foo"\n', "perception.method: unknown tracker 'foo'"),
    (
        'name = "x"\n[avoidance]\nmethod = "orcaa"\n',
        "avoidance.method: unknown avoidance method 'orcaa'",
    ),
    (
        'name = "x"\n[avoidance]\nmethod = "priority"\ntrigger_distanc_m = 1\n',
        "avoidance.trigger_distanc_m: unknown key; did you mean 'trigger_distance_m'?",
    ),
    ('name = "x"\n[sonar]\nfov_deg = -3\n', "sonar.fov_deg: must be in (0, 180)"),
    ('name = "x"\n[sonar]\nlayout = [[1, 2, 3]]\n', "sonar.layout[0]: must have 2 elements"),
    (
        'name = "x"\n[[obstacles]]\nradius_m = 0.1\nwaypoints_m = [[0, 0], [1, 1]]\n',
        "obstacles[1].speed_m_s: required with waypoints_m",
    ),
    ("[path]\n", "name: required"),
    (
        'name = "x"\n[simulation]\ninitial_pose = [0, 1]\n',
        "simulation.initial_pose: must have 3 elements",
    ),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_input_names_file_and_field(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ")
    assert message in text
    assert "\n" not in text


def test_missing_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "nope.toml")
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ConfigError, match=r"cannot read|not valid TOML"):
        load_scenario(binary)


def test_default_is_example_one() -> None:
    sc = default_scenario()
    assert sc.path.shape == "question_mark_1" and sc.obstacles == ()
