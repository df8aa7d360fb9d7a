"""``apf``: attraction, repulsion, the tangential escape, the planner contract and scenarios."""

from __future__ import annotations

import numpy as np
import pytest
from planner_checks import (
    check_crossing_passed,
    check_doc_page,
    check_obstacle_free_run,
    check_planner,
    scenario,
)

from mecanav.metrics.run_metrics import summarize
from mecanav.planning.avoidance.apf import ApfOptions, apf_velocity
from mecanav.planning.avoidance.command import CommandOptions
from mecanav.planning.avoidance.neighbours import Neighbours, ObstacleOptions
from mecanav.runner import simulate
from mecanav.scenario.validate import ConfigError

ALONG_X = np.array([[1.0, 0.0]])


def test_planner_contract() -> None:
    check_planner("apf")
    check_planner("apf", {"echo_points": True, "prediction_s": 0.0})


def _obstacle(xy, v=(0.0, 0.0)) -> Neighbours:
    return Neighbours(
        np.array([[xy]], dtype=float), np.array([[v]], dtype=float), np.array([[0.15]]),
        np.array([[True]]),
    )  # fmt: skip


def test_no_obstacle_within_the_influence_leaves_the_attraction() -> None:
    pref = np.array([[0.28, 0.0]])
    v, engaged = apf_velocity(np.zeros((1, 2)), pref, ALONG_X, _obstacle((0.0, 2.0)), 0.25,
                              ApfOptions())  # fmt: skip
    np.testing.assert_array_equal(v, pref)
    assert not engaged[0]


def test_repulsion_pushes_away_and_grows_closer_in() -> None:
    o = ApfOptions(tangential_gain=0.0, prediction_s=0.0, max_speed_m_s=100.0)
    zero = np.zeros((1, 2))
    far, _ = apf_velocity(zero, zero, ALONG_X, _obstacle((0.0, 0.9)), 0.25, o)
    near, _ = apf_velocity(zero, zero, ALONG_X, _obstacle((0.0, 0.7)), 0.25, o)
    assert far[0, 0] == pytest.approx(0.0) and far[0, 1] < 0.0  # straight away from it
    assert near[0, 1] < far[0, 1]
    gap = 0.7 - 0.25 - 0.15 - o.clearance_m
    expected = o.repulsive_gain_m3_s * (1 / gap - 1 / o.influence_m) / gap**2
    assert -near[0, 1] == pytest.approx(expected)


def test_tangential_term_escapes_the_local_minimum_ahead() -> None:
    """A standing obstacle dead ahead: without the tangential term the field stays on the
    line (the local minimum); with it the robot turns to ``static_side``."""
    pref = np.array([[0.28, 0.0]])
    ahead = _obstacle((0.8, 0.0))
    plain, _ = apf_velocity(np.zeros((1, 2)), pref, ALONG_X, ahead, 0.25,
                            ApfOptions(tangential_gain=0.0))  # fmt: skip
    assert plain[0, 1] == pytest.approx(0.0)
    left, _ = apf_velocity(np.zeros((1, 2)), pref, ALONG_X, ahead, 0.25, ApfOptions())
    right, _ = apf_velocity(np.zeros((1, 2)), pref, ALONG_X, ahead, 0.25,
                            ApfOptions(static_side=-1))  # fmt: skip
    assert left[0, 1] > 0.01 and right[0, 1] < -0.01
    # once the robot is beside it, it keeps going round that side
    beside, _ = apf_velocity(np.array([[0.0, -0.1]]), pref, ALONG_X, ahead, 0.25, ApfOptions())
    assert beside[0, 1] < -0.01


def test_a_moving_obstacle_is_passed_behind() -> None:
    pref = np.array([[0.28, 0.0]])
    crossing = _obstacle((0.9, -0.3), v=(0.0, 0.3))  # coming from the right, moving left
    v, engaged = apf_velocity(np.zeros((1, 2)), pref, ALONG_X, crossing, 0.25, ApfOptions())
    assert engaged[0] and v[0, 1] < 0.0  # toward the side it comes from


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"influence_m": 0.0}, "avoidance.influence_m: must be > 0"),
        ({"static_side": 0}, "avoidance.static_side: must be 1 or -1"),
        ({"clearance_m": -0.1}, "avoidance.clearance_m: must be >= 0"),
    ],
)
def test_bad_options_name_the_field(options: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        scenario("apf", options)
    assert needle in str(err.value)


def test_obstacle_free_run_tracks_what_none_tracks() -> None:
    check_obstacle_free_run("apf")


def test_crossing_obstacle_is_given_way_without_contact() -> None:
    check_crossing_passed("apf")


def test_doc_page_lists_every_option_with_its_default() -> None:
    check_doc_page("apf.md", ApfOptions, (CommandOptions, ObstacleOptions))


def test_standing_obstacle_on_the_path_is_gone_round() -> None:
    """Closed loop: the robot goes round an obstacle that stands on its path and arrives."""
    path = {"shape": "polyline", "points_m": [[0.0, 0.0], [2.4, 0.0]]}
    obstacle = {"radius_m": 0.15, "position_m": [1.2, 0.0]}
    rec = simulate(scenario("apf", path=path, obstacles=[obstacle]))
    assert rec.reached_goal[0] and not summarize(rec)["collided"]
