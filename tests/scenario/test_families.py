"""Scenario families: registry, seeding, stated ranges, batch sharing, geometry of the courses."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mecanav.registry import REGISTRIES
from mecanav.scenario.build import batch_key, make_reference
from mecanav.scenario.families import (
    SUITES,
    Crossing,
    Episode,
    available_families,
    crossing_scenario,
    crossing_sweep,
    family_entry,
    make_family,
    register_family,
    straight_base,
)
from mecanav.scenario.families.base import DrawnFamily, episode_rng, passing_time_s
from mecanav.world.obstacles import ObstacleField, obstacle_states

FAMILIES = (
    "crossing", "oblique", "head_on", "overtaking", "overtaken", "multi", "static_clutter",
    "circle_crossing", "patrol", "paper",
)  # fmt: skip
N_DRAWN = 40


def episodes(name: str, n: int = N_DRAWN, seed: int = 0, **options) -> list[Episode]:
    family = make_family(name, options or None)
    return [family.episode(seed, i) for i in range(n)]


def test_every_family_is_registered_on_the_shared_registry() -> None:
    assert set(FAMILIES) <= set(available_families())
    assert REGISTRIES["family"].names() == available_families()
    assert SUITES["standard"].family_names() == available_families()
    assert SUITES["quick"].runs < SUITES["standard"].runs


def test_a_duplicate_family_name_is_refused() -> None:
    with pytest.raises(ValueError, match="registered already"):
        register_family("crossing", family_entry("crossing").options)(lambda o: None)


@pytest.mark.parametrize("name", FAMILIES)
def test_episode_depends_only_on_seed_and_index(name: str) -> None:
    family = make_family(name)
    alone = family.episode(7, 5)
    after_others = [make_family(name).episode(7, i) for i in range(6)][5]
    assert alone == after_others
    assert alone.scenario.name == f"{name}_5"
    assert family.episode(8, 5).params != alone.params
    assert family.episode(7, 4).params != alone.params


@pytest.mark.parametrize("name", FAMILIES)
def test_params_record_what_the_report_splits_by(name: str) -> None:
    for ep in episodes(name, 10):
        p = ep.params
        assert p["n_obstacles"] == len(ep.scenario.obstacles) > 0
        assert p["sim_seed"] == ep.scenario.simulation.seed
        assert p["faster_than_robot"] == (p["obstacle_speed_m_s"] > p["robot_speed_m_s"])
        assert all(isinstance(v, float | int | str) for v in p.values())


@pytest.mark.parametrize("name", [f for f in FAMILIES if f != "paper"])
def test_episodes_of_a_family_can_share_one_batch(name: str) -> None:
    keys = {batch_key(ep.scenario) for ep in episodes(name, 10)}
    assert len(keys) == 1


def test_paper_alternates_its_two_examples_on_their_own_paths() -> None:
    eps = episodes("paper", 4)
    assert [e.params["example"] for e in eps] == [1, 2, 1, 2]
    assert eps[0].scenario.path.shape == "question_mark_1"
    assert eps[1].scenario.path.shape == "question_mark_2"
    assert eps[0].scenario.obstacles == eps[2].scenario.obstacles
    assert eps[0].scenario.simulation.seed != eps[2].scenario.simulation.seed
    assert len({batch_key(e.scenario) for e in eps}) == 2


def _speeds(ep: Episode) -> list[float]:
    out = []
    for s in ep.scenario.obstacles:
        out.append(
            s.speed_m_s if s.speed_m_s is not None else math.hypot(*(s.velocity_m_s or (0, 0)))
        )
    return out


@pytest.mark.parametrize(
    ("name", "speed", "radius", "count"),
    [
        ("crossing", (0.1, 0.5), (0.1, 0.3), (1, 1)),
        ("head_on", (0.1, 0.5), (0.1, 0.3), (1, 1)),
        ("overtaking", (0.05, 0.2), (0.1, 0.3), (1, 1)),
        ("overtaken", (0.35, 0.6), (0.1, 0.3), (1, 1)),
        ("multi", (0.1, 0.5), (0.1, 0.3), (3, 6)),
        ("static_clutter", (0.0, 0.0), (0.05, 0.5), (5, 15)),
        ("circle_crossing", (0.1, 0.5), (0.1, 0.3), (3, 6)),
        ("patrol", (0.1, 0.4), (0.1, 0.3), (1, 3)),
    ],
)
def test_draws_stay_in_the_stated_ranges(name, speed, radius, count) -> None:
    eps = episodes(name)
    counts = [len(e.scenario.obstacles) for e in eps]
    assert count[0] <= min(counts) and max(counts) <= count[1]
    speeds = [v for e in eps for v in _speeds(e)]
    radii = [s.radius_m for e in eps for s in e.scenario.obstacles]
    assert speed[0] - 1e-12 <= min(speeds) and max(speeds) <= speed[1] + 1e-12
    assert radius[0] <= min(radii) and max(radii) <= radius[1]
    # the draws spread over the range, not a corner of it
    assert np.ptp(radii) > 0.5 * (radius[1] - radius[0])
    if speed[1] > speed[0]:
        assert np.ptp(speeds) > 0.5 * (speed[1] - speed[0])


@pytest.mark.parametrize(
    "name", ["crossing", "oblique", "head_on", "overtaking", "overtaken", "multi"]
)
def test_no_obstacle_starts_on_the_robot(name: str) -> None:
    for ep in episodes(name):
        for s in ep.scenario.obstacles:
            assert math.dist(s.position_m, (0.0, 0.0)) >= 0.25 + s.radius_m + 0.3 - 1e-9


def _obstacle_at(ep: Episode, t: float) -> np.ndarray:
    field = ObstacleField.from_specs([list(ep.scenario.obstacles)])
    centres, _ = obstacle_states(field, t)
    return centres[0, 0]


@pytest.mark.parametrize("name", ["oblique", "head_on", "overtaking", "overtaken"])
def test_courses_meet_the_reference(name: str) -> None:
    """Without lateral offset, the obstacle's centre is on the reference's when they meet."""
    options = {} if name == "oblique" else {"offset_m": (0.0, 0.0)}
    for ep in episodes(name, 15, **options):
        ref = make_reference(ep.scenario.path)
        t_meet = passing_time_s(ep.params["meeting_m"], ep.params["robot_speed_m_s"])
        robot = ref.sample(t_meet).pose[0, :2]
        np.testing.assert_allclose(_obstacle_at(ep, t_meet), robot, atol=1e-9)


def test_oblique_bearing_is_constant_and_covers_the_front_half() -> None:
    eps = episodes("oblique", 200)
    bearings = np.array([e.params["bearing_deg"] for e in eps])
    assert bearings.min() < -80 and bearings.max() > 80
    # blind sectors of the paper's layout (15° cones at 0, ±45, ±90) are drawn too
    assert np.any((bearings > 10) & (bearings < 35)) and np.any((bearings > 55) & (bearings < 80))
    for ep in eps[:10]:
        ref = make_reference(ep.scenario.path)
        t_meet = passing_time_s(ep.params["meeting_m"], ep.params["robot_speed_m_s"])
        for t in (t_meet - 6.0, t_meet - 3.0):
            rel = _obstacle_at(ep, t) - ref.sample(t).pose[0, :2]
            assert math.degrees(math.atan2(rel[1], rel[0])) == pytest.approx(
                ep.params["bearing_deg"], abs=1e-6
            )
    slow = [e for e in eps if not e.params["faster_than_robot"]]
    assert slow and all(
        e.params["obstacle_speed_m_s"]
        >= 0.28 * abs(math.sin(math.radians(e.params["bearing_deg"])))
        for e in slow
    )


def test_along_path_bearings() -> None:
    assert {e.params["bearing_deg"] for e in episodes("head_on", 5)} == {0.0}
    assert {e.params["bearing_deg"] for e in episodes("overtaking", 5)} == {0.0}
    assert {e.params["bearing_deg"] for e in episodes("overtaken", 5)} == {180.0}
    assert all(e.scenario.obstacles[0].position_m[0] < 0 for e in episodes("overtaken", 10))


def test_static_clutter_is_static_near_and_on_the_path_some_touching() -> None:
    eps = episodes("static_clutter")
    on_path = touching = 0
    for ep in eps:
        obs = ep.scenario.obstacles
        assert all(s.velocity_m_s is None and s.waypoints_m is None for s in obs)
        length = ep.scenario.path.points_m[-1][0]
        for s in obs:
            for end in ((0.0, 0.0), (length, 0.0)):
                assert math.dist(s.position_m, end) >= 0.25 + s.radius_m + 0.3 - 1e-9
        pairs = sum(
            math.isclose(
                math.dist(a.position_m, b.position_m), a.radius_m + b.radius_m, abs_tol=1e-9
            )
            for i, a in enumerate(obs)
            for b in obs[i + 1 :]
        )
        assert pairs >= ep.params["n_touching"]  # each disc placed touching touches one
        assert ep.params["n_on_path"] <= sum(abs(s.position_m[1]) <= 0.1 for s in obs)
        on_path += ep.params["n_on_path"]
        touching += ep.params["n_touching"]
    assert on_path > 0 and touching > 0


def test_circle_crossing_heads_for_the_opposite_point() -> None:
    for ep in episodes("circle_crossing", 20):
        start, goal = ep.scenario.path.points_m
        assert start == (-3.0, 0.0) and goal == (3.0, 0.0)
        for s in ep.scenario.obstacles:
            p, v = np.array(s.position_m), np.array(s.velocity_m_s)
            assert abs(np.hypot(*p) - 3.0) <= 0.2 * math.sqrt(2) + 1e-9
            # the velocity points across the circle, through its middle within the noise
            cos = -p @ v / (np.hypot(*p) * np.hypot(*v))
            assert cos > 0.98
        starts = [s.position_m for s in ep.scenario.obstacles]
        radii = [s.radius_m for s in ep.scenario.obstacles]
        for i in range(len(starts)):
            for j in range(i + 1, len(starts)):
                assert math.dist(starts[i], starts[j]) >= radii[i] + radii[j] + 0.2 - 1e-9


def test_patrols_cross_the_path() -> None:
    for ep in episodes("patrol", 20):
        for s in ep.scenario.obstacles:
            (ax, ay), (bx, by) = s.waypoints_m
            assert ay * by < 0  # the two waypoints lie on either side of the path
            assert 0.2 * 8.0 - 1e-9 <= (ax + bx) / 2 <= 0.8 * 8.0 + 1e-9


def test_options_scale_the_path_and_bad_options_are_refused() -> None:
    ep = make_family("crossing", {"length_m": 3.0}).episode(0, 0)
    assert ep.scenario.path.points_m == ((0.0, 0.0), (3.0, 0.0))
    ref = make_reference(ep.scenario.path)
    assert ep.scenario.simulation.duration_s == pytest.approx(2.0 * ref.duration_s)
    for name, bad in [
        ("crossing", {"speed_m_s": (0.5, 0.1)}),
        ("overtaking", {"speed_m_s": (0.1, 0.3)}),
        ("overtaken", {"speed_m_s": (0.2, 0.5)}),
        ("oblique", {"bearing_deg": (-120.0, 0.0)}),
        ("multi", {"n_obstacles": (0, 3)}),
        ("paper", {"examples": (3,)}),
        ("static_clutter", {"touching_prob": 1.5}),
    ]:
        with pytest.raises(ValueError):
            make_family(name, bad)


def test_unsatisfiable_options_fail_with_a_message() -> None:
    options = {"length_m": 1.0, "spread_m": 0.0, "radius_m": (0.5, 0.5), "n_obstacles": (1, 1)}
    family = make_family("static_clutter", options)
    with pytest.raises(ValueError, match="no episode fits"):
        family.episode(0, 0)


def test_a_new_family_plugs_in_with_one_decorator() -> None:
    @dataclasses.dataclass(frozen=True)
    class ToyOptions:
        n: int = 1

    def draw(options, rng):
        base = straight_base()
        return Episode(base, {"value": float(rng.random())})

    @register_family("toy_family", ToyOptions)
    def toy(options: ToyOptions):
        return DrawnFamily("toy_family", options, draw)

    try:
        assert "toy_family" in available_families()
        ep = make_family("toy_family").episode(3, 2)
        rng = episode_rng("toy_family", 3, 2)
        assert ep.params["value"] == float(rng.random())
    finally:
        REGISTRIES["family"].unregister("toy_family")


def test_crossing_building_blocks_keep_their_behaviour() -> None:
    rng = np.random.default_rng(0)
    sweep = crossing_sweep(3, rng)
    assert [c.radius_m for c in sweep] == [0.15] * 3
    sc = crossing_scenario(straight_base(), Crossing(0.2, 1, 4.0, 0.0, 3))
    (obs,) = sc.obstacles
    assert obs.radius_m == 0.15 and obs.velocity_m_s == (0.0, 0.2)
    t_robot = 0.25 + 4.0 / 0.28
    assert obs.position_m == pytest.approx((4.0, -0.2 * t_robot))
