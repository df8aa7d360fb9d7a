"""A moving track that hardly crosses the path is passed by its side (``cross_speed_m_s`` of
``priority_active``): the order it gives, the compiled kernel's agreement with the numpy one,
and a head-on episode whose side flipped with the noise of the track's crossing velocity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import assert_kernels_agree, one_track_input, straight_planner

from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.priority import ORDER_KEYS, PriorityPlanner
from mecanav.runner import full_summary, simulate
from mecanav.scenario.families import family_entry, make_family
from mecanav.scenario.overrides import apply_overrides, with_methods

CROSS_M_S = 0.1
"""The crossing speed below which an oncoming track is passed by its side here [m/s]."""


def _moving(planner: PriorityPlanner, velocity: tuple[float, float]):
    """One track 0.8 m ahead and 0.1 m right of the path, moving at ``velocity``, well known."""
    inp = one_track_input(planner, (3.8, -0.1), age_s=3.0)
    cov = np.zeros((1, 1, 4, 4))
    cov[0, 0, 2, 2] = cov[0, 0, 3, 3] = 0.02**2
    tracks = dataclasses.replace(
        inp.tracks, velocity_m_s=np.array([[velocity]]), covariance=cov,
        n_readings=np.array([[20]]),
    )  # fmt: skip
    return dataclasses.replace(inp, tracks=tracks)


def _order(planner: PriorityPlanner, velocity: tuple[float, float]) -> str:
    inp = _moving(planner, velocity)
    _, pos, _, direction = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    order = planner._order_for(inp, np.array([0]), pos, direction, np.array([[0.0, 1.0]]))
    return ORDER_KEYS[order[0]]


@pytest.mark.parametrize("vy", [0.04, -0.04])
def test_a_head_on_track_is_passed_on_the_side_away_from_its_centre(vy: float) -> None:
    assert ActiveOptions().cross_speed_m_s == 0.0  # off by default
    active = straight_planner("priority_active", cross_speed_m_s=CROSS_M_S).inner
    assert active.cross_speed_m_s == CROSS_M_S > abs(vy)
    assert _order(active, (-0.22, vy)) == "static_right"  # centre right of the path: pass left
    predictive = straight_planner("priority_predictive")
    assert predictive.cross_speed_m_s == 0.0
    # the sign of the noise decides: right to left (vy > 0) or left to right
    assert _order(predictive, (-0.22, vy)) == ("right_to_left" if vy > 0 else "left_to_right")


def test_a_crossing_track_keeps_its_crossing_order() -> None:
    active = straight_planner("priority_active", cross_speed_m_s=CROSS_M_S).inner
    assert _order(active, (0.0, 0.15)) == "right_to_left"
    assert _order(active, (-0.1, -0.15)) == "left_to_right"


@pytest.mark.parametrize("cross_m_s", [0.06, 0.3])
def test_compiled_tick_equals_the_numpy_tick_with_a_crossing_speed(cross_m_s: float) -> None:
    assert_kernels_agree(cross_speed_m_s=cross_m_s)


def test_head_on_episode_passes_with_clearance() -> None:
    """``head_on`` episode 57 of benchmark seed 100 with an obstacle no faster than the robot
    (kalman): the 0.10 m disc comes 0.07 m right of the path at 0.21 m/s. With the side from the
    sign of the crossing velocity the robot went right, left, right and left again and passed at
    0.023 m edge to edge; by the side of the track's centre it passes at 0.15 m."""
    options = dataclasses.replace(family_entry("head_on").options(), speed_m_s=(0.1, 0.28))
    episode = make_family("head_on", options).episode(100, 57)
    scenario = with_methods(episode.scenario, "priority_active", "kalman")
    scenario = apply_overrides(scenario, {"avoidance": {"cross_speed_m_s": CROSS_M_S}})
    summary = full_summary(simulate(scenario), None)
    assert summary["collisions"] == 0
    assert summary["reached_goal"]
    assert summary["min_clearance_m"] >= 0.10
