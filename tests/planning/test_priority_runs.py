"""Priority avoidance in closed loop: crossings, an obstacle out of the blind sector, and a
static obstacle, each passed without contact and followed by the return to the path."""

from __future__ import annotations

import pytest

from mecanav.reproduce import VARIANTS, with_method
from mecanav.runner import full_summary, simulate
from mecanav.scenario.config import scenario_from_dict
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.types import MODES

BLIND_SECTOR = [  # crossings at the robot's speed whose obstacle stays between the forward and
    # the ±45° cones until it is inside the trigger distance (seeded sweep, seed 0)
    Crossing(0.14758606496580706, -1, 4.370851730870028, 0.13239029459730212, 916884473),
    Crossing(0.14977143929373976, 1, 3.3136200482858977, 0.1554569726788173, 1323369081),
]


@pytest.mark.parametrize("crossing", BLIND_SECTOR)
def test_improved_variant_survives_an_obstacle_out_of_the_blind_sector(crossing, twin) -> None:
    rec = simulate(crossing_scenario(with_method(straight_base(), "priority_predictive"), crossing))
    s = full_summary(rec, twin)
    assert not s["collided"] and s["min_clearance_m"] > 0.0
    assert s["reached_goal"]


CASES = [  # (speed, side, lead): crossings both variants must pass
    (0.1, 1, 2.0), (0.1, -1, 2.0), (0.2, 1, 2.0), (0.2, -1, 2.0), (0.25, 1, 1.5), (0.25, -1, 1.5),
]  # fmt: skip


@pytest.fixture(scope="module")
def twin():
    return simulate(straight_base())


@pytest.mark.parametrize("method", VARIANTS)
@pytest.mark.parametrize(("speed", "side", "lead"), CASES)
def test_single_crossing_no_collision_and_return(method, speed, side, lead, twin) -> None:
    sc = crossing_scenario(
        with_method(straight_base(), method), Crossing(speed, side, 4.0, lead, 3)
    )
    rec = simulate(sc)
    s = full_summary(rec, twin)
    assert not s["collided"] and s["min_clearance_m"] > 0.0
    assert s["reached_goal"]
    assert rec.channels["mode"][-1, 0] == MODES.index("tracking")  # back on the path
    assert s["extra_length_m"] < 1.0


@pytest.mark.parametrize("method", VARIANTS)
def test_static_obstacle_is_passed_with_clearance(method, twin) -> None:
    base = with_method(straight_base(), method)
    sc = scenario_from_dict({"name": "static", "path": {"shape": "polyline", "points_m": [[0, 0], [8, 0]],
                                                        "speed_m_s": 0.28},
                             "avoidance": {"method": method},
                             "obstacles": [{"radius_m": 0.15, "position_m": [4.0, 0.05]}]})  # fmt: skip
    assert sc.avoidance.method == base.avoidance.method
    rec = simulate(sc)
    s = full_summary(rec, twin)
    assert not s["collided"] and s["min_clearance_m"] >= 0.05
    assert s["reached_goal"] and len(s["encounters"]) == 1
    assert 0.0 < s["extra_length_m"] < 0.6
    assert rec.channels["mode"][-1, 0] == MODES.index("tracking")
