"""A short recorded run folder for the tests of what reads run folders (animation, export)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mecanav.runner import full_summary, simulate, write_json, write_outputs
from mecanav.scenario.config import scenario_from_dict
from mecanav.sim.export import write_run_json, write_sonar_csv, write_trace_csv, write_tracks_csv


def scenario_table(**perception: Any) -> dict[str, Any]:
    """An L-shaped path of 1.6 m crossed by one moving obstacle, with the priority method."""
    return {
        "name": "recorded",
        "simulation": {"seed": 3},
        "path": {"shape": "polyline", "points_m": [[0, 0], [1.0, 0], [1.0, 0.6]], "speed_m_s": 0.3},
        "avoidance": {"method": "priority"},
        "perception": perception,
        "obstacles": [{"radius_m": 0.15, "position_m": [0.5, 0.6], "velocity_m_s": [0.0, -0.05]}],
    }


def write_run(folder: Path, **perception: Any) -> Path:
    """Simulate the short scenario and write the files a run folder holds, without its plots
    (which nothing reads back); returns the folder."""
    rec = simulate(scenario_from_dict(scenario_table(**perception)))
    summary = full_summary(rec, None)
    write_outputs(
        folder,
        [
            lambda d: write_json(d / "summary.json", summary),
            lambda d: write_trace_csv(rec, d / "trace.csv"),
            lambda d: write_sonar_csv(rec, d / "sonar.csv"),
            lambda d: write_tracks_csv(rec, d / "tracks.csv"),
            lambda d: write_run_json(rec, d / "run.json"),
        ],
    )
    return folder
