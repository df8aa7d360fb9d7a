"""Avoidance: Table 1's orders, feasibility, stop, scenarios, the twin, and reproduce."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from mecanav.model.params import RobotParams
from mecanav.planning.avoidance.base import PlannerContext, available_planners, make_planner
from mecanav.planning.avoidance.priority import ORDER_KEYS, STOP, PriorityPlanner
from mecanav.planning.reference import TimedPolyline
from mecanav.reproduce import VARIANTS, with_method
from mecanav.runner import full_summary, simulate
from mecanav.scenario.config import scenario_from_dict
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.sensing.sonar import SonarLayout
from mecanav.types import MODES

TABLE_1 = {  # priority of each direction, as printed in the paper
    "right_to_left": {90.0: 4, 45.0: 5, 0.0: 1, -45.0: 2, -90.0: 3, STOP: 6},
    "left_to_right": {90.0: 3, 45.0: 2, 0.0: 1, -45.0: 5, -90.0: 4, STOP: 6},
}


def _planner(method: str = "priority") -> PriorityPlanner:
    ref = TimedPolyline(np.array([[0.0, 0.0], [8.0, 0.0]]), speed_m_s=0.28)
    ctx = PlannerContext(ref, RobotParams(), SonarLayout.paper(), 0.02)
    return make_planner(method, {}, ctx)


@pytest.mark.parametrize("row", list(TABLE_1))
def test_table_1_order_when_all_feasible(row: str) -> None:
    planner = _planner()
    order = np.array([ORDER_KEYS.index(row)])
    feasible = np.ones((1, len(planner.names)), dtype=bool)
    ranked = [planner.names[i] for i in planner.orders[order[0]]]
    assert ranked == sorted(TABLE_1[row], key=TABLE_1[row].get)
    assert planner.names[planner._choose(order, feasible)[0]] == 0.0


@pytest.mark.parametrize("row", list(TABLE_1))
def test_table_1_skips_infeasible_candidates(row: str) -> None:
    planner = _planner()
    order = np.array([ORDER_KEYS.index(row)])
    by_priority = sorted(TABLE_1[row], key=TABLE_1[row].get)
    for k in range(1, len(by_priority)):
        feasible = np.ones((1, len(planner.names)), dtype=bool)
        for blocked in by_priority[:k]:
            feasible[0, planner.names.index(blocked)] = False
        assert planner.names[planner._choose(order, feasible)[0]] == by_priority[k]


def test_stop_when_nothing_is_feasible() -> None:
    for method in VARIANTS:
        planner = _planner(method)
        feasible = np.zeros((len(ORDER_KEYS), len(planner.names)), dtype=bool)
        chosen = planner._choose(np.arange(len(ORDER_KEYS)), feasible)
        assert all(planner.names[c] == STOP for c in chosen)


def test_improved_variant_takes_the_least_bad_candidate_when_none_is_feasible() -> None:
    """With nothing feasible the faithful variant stops (Table 1); the improved one takes the
    candidate whose predicted closest approach is largest, the first in the order on a tie."""
    faithful, improved = _planner("priority"), _planner("priority_predictive")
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
        make_planner("rrt", {}, None)  # type: ignore[arg-type]


def test_feasibility_predicts_contact() -> None:
    """Straight on into an obstacle standing on the path is infeasible; sideways is not."""
    from mecanav.perception.base import Tracks
    from mecanav.planning.avoidance.base import PlannerInput

    planner = _planner()
    state = dataclasses.replace(planner.init(1), progress_s=np.array([5.0]))
    tracks = Tracks(
        track_id=np.array([[0]]), position_m=np.array([[[1.0, 0.0]]]), velocity_m_s=np.zeros((1, 1, 2)),
        covariance=np.full((1, 1, 4, 4), np.nan), age_s=np.array([[2.0]]), n_readings=np.array([[10]]),
        last_seen_s=np.array([[0.0]]), direction=np.zeros((1, 1), dtype=np.int8),
    )  # fmt: skip
    ref = planner.ctx.reference.sample(5.0)
    inp = PlannerInput(5.0, np.array([[0.3, 0.0, 0.0]]), np.zeros((1, 3)), ref, np.array([[1.0, 0.0]]), tracks,
                       np.full((1, 6), np.nan))  # fmt: skip
    valid, pos, vel, _ = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    base = planner.ctx.reference.sample(state.progress_s)
    _, normal = planner._frame(base)
    cand_v = planner._candidate_velocities(base.velocity, normal)
    closest, _ = planner._closest(inp.pose[:, :2], cand_v, pos, vel)
    now = np.linalg.norm(pos - inp.pose[:, None, :2], axis=2)
    feasible = planner._clear(closest, now, valid, 0.0)[0]
    names = planner.names
    assert not feasible[names.index(0.0)]
    assert feasible[names.index(90.0)] and feasible[names.index(-90.0)]
    assert feasible[names.index(STOP)]


def _one_track_input(planner: PriorityPlanner, xy: tuple[float, float], age_s: float):
    """Planner input with the robot at (3, 0) facing +x and one static track at xy."""
    from mecanav.perception.base import Tracks
    from mecanav.planning.avoidance.base import PlannerInput

    tracks = Tracks(
        track_id=np.array([[0]]), position_m=np.array([[xy]]), velocity_m_s=np.zeros((1, 1, 2)),
        covariance=np.full((1, 1, 4, 4), np.nan), age_s=np.array([[age_s]]), n_readings=np.array([[3]]),
        last_seen_s=np.array([[0.0]]), direction=np.zeros((1, 1), dtype=np.int8),
    )  # fmt: skip
    ref = planner.ctx.reference.sample(3.0 / 0.28)
    return PlannerInput(3.0 / 0.28, np.array([[3.0, 0.0, 0.0]]), np.zeros((1, 3)), ref,
                        np.array([[1.0, 0.0]]), tracks, np.full((1, 6), np.nan))  # fmt: skip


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
    planner = _planner("priority_predictive")
    inp = _one_track_input(planner, xy, age_s)
    _, pos, _, direction = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    order = planner._order_for(inp, np.array([0]), pos, direction, np.array([[0.0, 1.0]]))
    assert ORDER_KEYS[order[0]] == expected
    if expected.startswith("escape"):
        assert planner.names[planner.orders[order[0]][0]] == "back"
    faithful = _planner("priority")
    order = faithful._order_for(inp, np.array([0]), pos, direction, np.array([[0.0, 1.0]]))
    assert not ORDER_KEYS[order[0]].startswith("escape")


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


def test_twin_equals_a_run_without_obstacles() -> None:
    sc = crossing_scenario(with_method(straight_base(), "priority"), Crossing(0.2, 1, 4.0, 1.0, 5))
    twin = simulate(sc.without_obstacles())
    plain = simulate(
        dataclasses.replace(with_method(straight_base(), "priority"), simulation=sc.simulation)
    )
    for key in ("state", "ref", "torque"):
        np.testing.assert_array_equal(twin.channels[key], plain.channels[key])
    assert np.all(twin.channels["mode"] == MODES.index("tracking"))


def test_reproduce_writes_every_promised_file(tmp_path: Path) -> None:
    from mecanav.reproduce import reproduce

    _, files = reproduce(tmp_path / "rep")
    names = {p.relative_to(tmp_path / "rep").as_posix() for p in files}
    for n in (1, 2):
        for run in ("free", *VARIANTS):
            for f in ("summary.json", "trace.csv", "path.png", "tracking_error.png", "wheels.png"):
                assert f"example{n}/{run}/{f}" in names
    for f in ("report.md", "reproduce.json", "fig7_example1_tracking_error.png", "fig8_example1_paths.png",
              "fig9_example2_tracking_error.png", "fig10_example2_paths.png"):  # fmt: skip
        assert f in names
    report = (tmp_path / "rep" / "report.md").read_text()
    assert "Table 2" in report and "Table 3" in report and "0.368" in report and "0.626" in report
    data = json.loads((tmp_path / "rep" / "reproduce.json").read_text())
    for n in (1, 2):
        for m in VARIANTS:
            s = data[f"example{n}"][m]
            assert {
                "extra_length_m",
                "extra_time_s",
                "encounters",
                "collisions",
                "mode_time_s",
            } <= set(s)
