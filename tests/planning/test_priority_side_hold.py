"""Keeping the side a standing track near the path is passed on (``side_hold_m`` of
``priority_active``): the side rule itself, the order it gives, and the compiled kernel's
agreement with the numpy one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import assert_kernels_agree, one_track_input, straight_planner

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.priority import ORDER_KEYS
from mecanav.types import AVOIDING

LINE = np.array([[0.0, 0.0], [8.0, 0.0]])
RIGHT, LEFT = ORDER_KEYS.index("static_right"), ORDER_KEYS.index("static_left")


@pytest.mark.parametrize(
    ("y", "held", "expected"),
    [
        (0.05, -1, 1.0),  # not avoiding: the estimate's side
        (0.05, RIGHT, -1.0),  # avoiding on the right, 0.05 m left of the path: kept
        (0.15, RIGHT, 1.0),  # farther than 0.1 m: the estimate's side
        (-0.05, LEFT, 1.0),
        (0.05, ORDER_KEYS.index("left_to_right"), 1.0),  # a crossing order has no side
        (0.05, ORDER_KEYS.index("unknown_right"), -1.0),
        (0.05, ORDER_KEYS.index("escape_right"), -1.0),
    ],
)
def test_a_held_side_is_kept_only_within_the_band(y: float, held: int, expected: float) -> None:
    side = geo.path_side(LINE, np.array([[3.5, y]]), np.array([held]), 0.1)
    assert side[0] == expected
    assert geo.path_side(LINE, np.array([[3.5, y]]))[0] == np.sign(y)


def test_an_avoiding_world_keeps_its_side_across_the_path_line() -> None:
    planner = straight_planner("priority_active").inner
    assert planner.side_hold_m == ActiveOptions().side_hold_m == 0.1
    inp = one_track_input(planner, (3.8, 0.03), age_s=1.5)
    _, pos, _, direction = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    normal, threat = np.array([[0.0, 1.0]]), np.array([0])
    fresh = planner._order_for(inp, threat, pos, direction, normal)
    held = planner._order_for(inp, threat, pos, direction, normal, np.array([RIGHT]))
    assert (ORDER_KEYS[fresh[0]], ORDER_KEYS[held[0]]) == ("static_left", "static_right")
    predictive = straight_planner("priority_predictive")
    assert predictive.side_hold_m == 0.0
    again = predictive._order_for(inp, threat, pos, direction, normal, np.array([RIGHT]))
    assert ORDER_KEYS[again[0]] == "static_left"


@pytest.mark.parametrize("hold_m", [0.1, 0.5])
def test_compiled_tick_equals_the_numpy_tick_with_a_side_hold(hold_m: float) -> None:
    assert_kernels_agree(side_hold_m=hold_m)


@pytest.mark.parametrize(("offset_m", "expected"), [(0.2, "static_right"), (0.05, "static_left")])
def test_the_side_is_held_only_once_the_robot_is_out_on_it(offset_m: float, expected: str) -> None:
    planner = straight_planner("priority_active").inner
    inp = one_track_input(planner, (3.8, 0.03), age_s=1.5)
    _, pos, _, direction = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    state = dataclasses.replace(
        planner.init(1),
        mode=np.array([AVOIDING], dtype=np.int8),
        order=np.array([RIGHT]),  # passing on the left of a track right of the path
        offset_m=np.array([offset_m]),
        held_s=np.array([10.0]),  # due to choose again
    )
    feasible = np.ones((1, len(planner.names)), dtype=bool)
    new = planner._transition(
        state, np.array([True]), np.array([0]), feasible, np.array([False]), inp, pos,
        direction, np.array([[0.0, 1.0]]),
    )  # fmt: skip
    assert ORDER_KEYS[new.order[0]] == expected
