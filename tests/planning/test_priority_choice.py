"""Priority avoidance: Table 1's orders, the choice among feasible candidates, stopping, and
the improved variant's orders (backing off from a track first seen close ahead)."""

from __future__ import annotations

import numpy as np
import pytest
from priority_helpers import one_track_input, straight_planner

from mecanav.planning.avoidance.base import available_planners, make_planner
from mecanav.planning.avoidance.priority import ORDER_KEYS, STOP
from mecanav.reproduce import VARIANTS

TABLE_VARIANTS = tuple(m for m in VARIANTS if m != "priority_active")
"""The reproduced methods that are a priority table themselves (priority_active wraps one)."""

TABLE_1 = {  # priority of each direction, as printed in the paper
    "right_to_left": {90.0: 4, 45.0: 5, 0.0: 1, -45.0: 2, -90.0: 3, STOP: 6},
    "left_to_right": {90.0: 3, 45.0: 2, 0.0: 1, -45.0: 5, -90.0: 4, STOP: 6},
}


@pytest.mark.parametrize("row", list(TABLE_1))
def test_table_1_order_when_all_feasible(row: str) -> None:
    planner = straight_planner()
    order = np.array([ORDER_KEYS.index(row)])
    feasible = np.ones((1, len(planner.names)), dtype=bool)
    ranked = [planner.names[i] for i in planner.orders[order[0]]]
    assert ranked == sorted(TABLE_1[row], key=TABLE_1[row].get)
    assert planner.names[planner._choose(order, feasible)[0]] == 0.0


@pytest.mark.parametrize("row", list(TABLE_1))
def test_table_1_skips_infeasible_candidates(row: str) -> None:
    planner = straight_planner()
    order = np.array([ORDER_KEYS.index(row)])
    by_priority = sorted(TABLE_1[row], key=TABLE_1[row].get)
    for k in range(1, len(by_priority)):
        feasible = np.ones((1, len(planner.names)), dtype=bool)
        for blocked in by_priority[:k]:
            feasible[0, planner.names.index(blocked)] = False
        assert planner.names[planner._choose(order, feasible)[0]] == by_priority[k]


def test_stop_when_nothing_is_feasible() -> None:
    for method in TABLE_VARIANTS:
        planner = straight_planner(method)
        feasible = np.zeros((len(ORDER_KEYS), len(planner.names)), dtype=bool)
        chosen = planner._choose(np.arange(len(ORDER_KEYS)), feasible)
        assert all(planner.names[c] == STOP for c in chosen)


def test_improved_variant_takes_the_least_bad_candidate_when_none_is_feasible() -> None:
    """With nothing feasible the faithful variant stops (Table 1); the improved one takes the
    candidate whose predicted closest approach is largest, the first in the order on a tie."""
    faithful, improved = straight_planner("priority"), straight_planner("priority_predictive")
    order = np.array([ORDER_KEYS.index("right_to_left")] * 2)
    for planner, expected in ((faithful, (STOP, STOP)), (improved, (-90.0, 0.0))):
        feasible = np.zeros((2, len(planner.names)), dtype=bool)
        score = np.full((2, len(planner.names)), -0.3)
        score[0, planner.names.index(-90.0)] = -0.05
        chosen = planner._choose(order, feasible, score)
        assert tuple(planner.names[c] for c in chosen) == expected


def test_registry_lists_the_methods() -> None:
    assert {"none", "priority", "priority_predictive"} <= set(available_planners())
    with pytest.raises(ValueError, match="unknown avoidance method"):
        make_planner("no_such_method", {}, None)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("xy", "age_s", "expected"),
    [
        ((3.45, 0.25), 0.2, "escape_left"),  # first seen 0.11 m from the rim, ahead left
        ((3.45, -0.25), 0.8, "escape_right"),  # still young enough
        ((3.45, 0.25), 1.5, "static_left"),  # old enough to trust
        ((3.9, 0.25), 0.2, "unknown_left"),  # young but not close
        ((2.55, 0.25), 0.2, "unknown_left"),  # close but behind
    ],
)
def test_improved_variant_backs_off_from_a_track_first_seen_close_ahead(xy, age_s, expected):
    planner = straight_planner("priority_predictive")
    inp = one_track_input(planner, xy, age_s)
    _, pos, _, direction = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    order = planner._order_for(inp, np.array([0]), pos, direction, np.array([[0.0, 1.0]]))
    assert ORDER_KEYS[order[0]] == expected
    if expected.startswith("escape"):
        assert planner.names[planner.orders[order[0]][0]] == "back"
    faithful = straight_planner("priority")
    order = faithful._order_for(inp, np.array([0]), pos, direction, np.array([[0.0, 1.0]]))
    assert not ORDER_KEYS[order[0]].startswith("escape")
