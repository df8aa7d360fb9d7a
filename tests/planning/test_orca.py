"""``orca``: the planner contract, options, scenarios, and its choice against one obstacle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from planner_checks import (
    check_crossing_passed,
    check_doc_page,
    check_obstacle_free_run,
    check_planner,
    context,
    planner_input,
    scenario,
    tracks_table,
)

from cli_helpers import mecanav
from mecanav.planning.avoidance import make_planner
from mecanav.planning.avoidance.command import CommandOptions
from mecanav.planning.avoidance.neighbours import ObstacleOptions
from mecanav.planning.avoidance.orca import OrcaOptions
from mecanav.scenario.validate import ConfigError
from mecanav.types import AVOIDING


def test_planner_contract() -> None:
    check_planner("orca")


def test_planner_contract_without_echo_points() -> None:
    check_planner("orca", {"echo_points": False, "responsibility": 0.5})


def test_default_responsibility_is_full_because_obstacles_do_not_react() -> None:
    assert OrcaOptions().responsibility == 1.0


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"responsibility": 0.0}, "avoidance.responsibility: must be in (0, 1]"),
        ({"time_horizon_s": -1.0}, "avoidance.time_horizon_s: must be > 0"),
        ({"max_neighbors": 0}, "avoidance.max_neighbors: must be an integer >= 1"),
        ({"time_horizn_s": 2.0}, "did you mean 'time_horizon_s'?"),
    ],
)
def test_bad_options_name_the_field(options: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        scenario("orca", options)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_bad_option_on_the_command_line_is_one_line_and_exit_2(tmp_path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\n[avoidance]\nmethod = "orca"\nresponsibility = 1.5\n')
    res = mecanav("run", str(path), "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "avoidance.responsibility" in res.stderr
    assert not (tmp_path / "out").exists()


def _decide(obstacle_xy: tuple[float, float]) -> tuple[np.ndarray, int]:
    """orca's chosen velocity and mode for a robot at (1, 0) cruising along +x at 0.28 m/s
    toward a standing obstacle at ``obstacle_xy``."""
    ctx = context()
    planner = make_planner("orca", {}, ctx)
    state = planner.init(1)
    state = dataclasses.replace(state, progress_s=np.array([0.25 + 1.0 / 0.28]))  # in cruise
    pose, vel = np.array([[1.0, 0.0, 0.0]]), np.array([[0.28, 0.0, 0.0]])
    tracks = tracks_table(np.array([[obstacle_xy]]), np.zeros((1, 1, 2)))
    new, out = planner.plan(state, planner_input(ctx, 5.0, pose, vel, tracks))
    return new.command[0, :2], int(out.mode[0])


def test_obstacle_dead_ahead_slows_to_contact_one_horizon_away() -> None:
    v, mode = _decide((2.0, 0.0))
    # the cut-off circle: contact after exactly the 3 s horizon, (1 m - 0.5 m) / 3 s
    assert mode == AVOIDING
    np.testing.assert_allclose(v, [0.5 / 3.0, 0.0], atol=1e-12)


def test_obstacle_off_the_path_is_passed_on_its_far_side_with_clearance() -> None:
    v, mode = _decide((2.0, 0.1))
    assert mode == AVOIDING and v[1] < -0.01  # it steers right, away from the obstacle
    rel = np.array([1.0, 0.1])
    t = np.clip(rel @ v / (v @ v), 0.0, 3.0)
    assert np.hypot(*(rel - v * t)) >= 0.25 + 0.15 + 0.1 - 1e-9


def test_obstacle_free_run_tracks_what_none_tracks() -> None:
    check_obstacle_free_run("orca")


def test_crossing_obstacle_is_given_way_without_contact() -> None:
    check_crossing_passed("orca")


def test_doc_page_lists_every_option_with_its_default() -> None:
    check_doc_page("orca.md", OrcaOptions, (CommandOptions, ObstacleOptions))
