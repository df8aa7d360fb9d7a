"""A benchmark batch end to end: drawn episodes, their twins, rows and kept trajectories."""

from __future__ import annotations

import json

import pytest
from bench_helpers import TINY_SET

from mecanav.bench import BatchSpec, resolve, run_batch
from mecanav.bench.episodes import EXAMPLE_EPISODES
from mecanav.scenario.overrides import parse_overrides


def test_tracking_only_runs_into_a_head_on_obstacle() -> None:
    """Without avoidance a collision-course family collides every time, on the twin's path."""
    cfg = resolve(
        families=["head_on"],
        methods=["none"],
        perceptions=["kalman"],
        runs=1,
        overrides=parse_overrides([*TINY_SET, "head_on.offset_m=[0, 0]"]),
    )
    setup = cfg.families[0]
    spec = BatchSpec("head_on", setup.options, setup.options_hash, "none", "kalman", 5,
                     (0, 1, EXAMPLE_EPISODES + 1), cfg.overrides)  # fmt: skip
    result = run_batch(spec)
    assert [r["episode"] for r in result.rows] == [0, 1, EXAMPLE_EPISODES + 1]
    for row in result.rows:
        assert row["collided"] and not row["success"] and row["contacts"] >= 1
        assert row["min_clearance_m"] < 0 and row["danger_time_s"] > 0
        assert not row["timeout"] and row["time_to_goal_s"] > 0
        assert row["path_length_ratio"] == pytest.approx(1.0, abs=1e-3)  # no detour
        assert row["encounters"] == 0 and row["bearing_deg"] == 0.0
        assert json.loads(row["params_json"])["offset_m"] == 0.0
        assert row["wall_time_s"] > 0
    assert [t["episode"] for t in result.trajectories] == [0, 1]
    data = json.loads(result.trajectories[0]["data"])
    assert data["path_m"] == [[0.0, 0.0], [1.0, 0.0]]
    assert len(data["obstacles_m"]) == 1 and data["obstacle_radius_m"][0] > 0
    assert data["robot_m"][-1][0] == pytest.approx(1.0, abs=0.02)
