"""The mecanav command: outputs, exit codes, one-line errors, no partial output."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cli_helpers import mecanav

SHORT = """
name = "cli"
[path]
shape = "polyline"
points_m = [[0, 0], [1.0, 0], [1.0, 0.6]]
speed_m_s = 0.3
[[obstacles]]
radius_m = 0.15
position_m = [0.5, 0.6]
velocity_m_s = [0.0, -0.05]
"""

SUMMARY_KEYS = {
    "name", "seed", "reached_goal", "collided", "min_clearance_m", "path_length_m", "duration_s",
    "reference_length_m", "reference_duration_s", "tracking_error_rms_m", "tracking_error_max_m",
    "heading_error_rms_rad", "smoothness_rad", "sim_steps", "wall_time_s",
}  # fmt: skip


def test_run_writes_every_promised_file(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT)
    out = tmp_path / "out"
    res = mecanav("run", str(scenario), "--out", str(out), "--seed", "7")
    assert res.returncode == 0, res.stderr
    for name in ("summary.json", "trace.csv", "path.png", "tracking_error.png", "wheels.png"):
        assert (out / name).stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_KEYS
    assert summary["seed"] == 7 and summary["name"] == "cli" and summary["reached_goal"]
    with (out / "trace.csv").open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:18] == [
        "t",
        "x",
        "y",
        "theta",
        "vx",
        "vy",
        "omega",
        "x_ref",
        "y_ref",
        "theta_ref",
        "w1",
        "w2",
        "w3",
        "w4",
        "tau1",
        "tau2",
        "tau3",
        "tau4",
    ]
    assert header[18:20] == ["obs1_x", "obs1_y"]
    assert len(rows) - 1 == round(summary["duration_s"] / 0.02) + 1  # one row per control tick
    assert "files written to" in res.stdout


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("", "empty file"),
        ("name = [", "not valid TOML"),
        ('name = "x"\n[robot]\nradius_m = -1\n', "robot.radius_m"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_output(
    tmp_path: Path, content: str, needle: str
) -> None:
    scenario = tmp_path / "bad.toml"
    scenario.write_text(content)
    out = tmp_path / "out"
    res = mecanav("run", str(scenario), "--out", str(out))
    assert res.returncode == 2
    assert needle in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [scenario]


def test_missing_file_and_bad_option(tmp_path: Path) -> None:
    res = mecanav("run", str(tmp_path / "missing.toml"))
    assert res.returncode == 2 and "no such file" in res.stderr
    res = mecanav("run", "--seed", "abc")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def test_help_lists_options_with_units_and_defaults() -> None:
    res = mecanav("run", "--help")
    assert res.returncode == 0
    assert "--out" in res.stdout and "runs/<name>" in res.stdout and "--seed" in res.stdout
    res = mecanav("--help")
    assert res.returncode == 0 and "run" in res.stdout
