"""``vo``: candidates, time to collision, the choice, the planner contract and scenarios."""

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

from mecanav.planning.avoidance.command import CommandOptions
from mecanav.planning.avoidance.neighbours import Neighbours, ObstacleOptions
from mecanav.planning.avoidance.vo import VoOptions, candidates, time_to_collision, vo_velocity
from mecanav.scenario.validate import ConfigError


def test_planner_contract() -> None:
    check_planner("vo")
    check_planner("vo", {"echo_points": True})


def test_candidates_start_with_the_preferred_velocity_and_rest() -> None:
    o = VoOptions(n_speeds=3, n_angles=8, max_speed_m_s=0.6)
    pref = np.array([[0.0, 0.28]])
    c = candidates(pref, o)
    assert c.shape == (1, 2 + 3 * 8, 2)
    np.testing.assert_array_equal(c[0, 0], pref[0])
    np.testing.assert_array_equal(c[0, 1], [0.0, 0.0])
    np.testing.assert_allclose(c[0, 2], [0.0, 0.2], atol=1e-15)  # first ring, along pref
    assert np.hypot(*c[0].T).max() == pytest.approx(0.6)


def test_time_to_collision_cases() -> None:
    rel = np.array([[[2.0, 0.0], [2.0, 0.0], [2.0, 0.0], [0.3, 0.0]]])[:, None]
    rel_vel = np.array([[[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]]])
    radius = np.full((1, 1, 4), 0.5)
    ttc = time_to_collision(rel, rel_vel, radius, np.ones((1, 4), dtype=bool))
    # head on at 1 m/s: contact after 1.5 m; moving apart; passing 2 m off; overlapping
    np.testing.assert_allclose(ttc[0, 0], [1.5, np.inf, np.inf, 0.0])
    off = time_to_collision(rel, rel_vel, radius, np.zeros((1, 4), dtype=bool))
    assert np.isinf(off).all()


def _obstacle(xy, v=(0.0, 0.0)) -> Neighbours:
    return Neighbours(
        np.array([[xy]], dtype=float), np.array([[v]], dtype=float), np.array([[0.15]]),
        np.array([[True]]),
    )  # fmt: skip


def test_clear_preferred_velocity_is_kept_and_a_blocked_one_is_not() -> None:
    o = VoOptions()
    pref = np.array([[0.28, 0.0]])
    v, engaged = vo_velocity(np.zeros((1, 2)), pref, _obstacle((0.0, 1.5)), 0.25, o)
    np.testing.assert_array_equal(v, pref)
    assert not engaged[0]
    v, engaged = vo_velocity(np.zeros((1, 2)), pref, _obstacle((0.6, 0.0)), 0.25, o)
    assert engaged[0]
    # the cheapest candidate that never collides (the preferred one would after 0.1 m)
    rel = np.array([[[0.6, 0.0]]])[:, None]
    radius = np.full((1, 1, 1), 0.5)
    ttc = time_to_collision(rel, v[:, None, None, :], radius, np.ones((1, 1), dtype=bool))
    assert np.isinf(ttc[0, 0, 0])


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"n_angles": 0}, "avoidance.n_angles: must be an integer >= 1"),
        ({"ttc_weight_m": -1.0}, "avoidance.ttc_weight_m: must be >= 0"),
        ({"ttc_wieght_m": 1.0}, "did you mean 'ttc_weight_m'?"),
    ],
)
def test_bad_options_name_the_field(options: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        scenario("vo", options)
    assert needle in str(err.value)


def test_obstacle_free_run_tracks_what_none_tracks() -> None:
    check_obstacle_free_run("vo")


def test_crossing_obstacle_is_given_way_without_contact() -> None:
    check_crossing_passed("vo")


def test_doc_page_lists_every_option_with_its_default() -> None:
    check_doc_page("vo.md", VoOptions, (CommandOptions, ObstacleOptions))
