"""``priority_active``'s error floor: a moving track's disc grows with the time since its echo."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import assert_active_ticks_agree, one_track_input, straight_planner

from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import PlannerInput
from mecanav.planning.avoidance.priority import PriorityPlanner
from mecanav.planning.avoidance.priority_active_error import (
    ErrorFloorPlanner,
    error_floor,
    moving_run,
)
from mecanav.planning.avoidance.priority_active_margin import MarginPlanner

OFF = {"track_error_m": 0.0, "track_error_rate_m_s": 0.0}
"""The error floor (on by default) off."""
SURE = np.diag([1e-4, 1e-4, 1e-4, 1e-4])[None, None]
"""(1, 1, 4, 4) a covariance that says the track is known to 1 cm and 1 cm/s."""


def _table(speed: float, since_s: float, t_s: float, cov: np.ndarray = SURE):
    """One track along +x at ``speed`` [m/s], its latest echo ``since_s`` before ``t_s``."""
    planner = straight_planner("priority_active")
    tracks = one_track_input(planner.inner, (3.9, 0.55), 2.0).tracks
    vel = np.zeros_like(tracks.velocity_m_s)
    vel[0, 0, 0] = speed
    return dataclasses.replace(
        tracks, velocity_m_s=vel, covariance=cov, last_seen_s=np.array([[t_s - since_s]])
    )


def test_error_floor_grows_with_the_time_since_the_echo_up_to_its_cap() -> None:
    t = 10.0
    assert error_floor(_table(0.2, 0.0, t), t, 0.05, 0.1, 0.3, 0.1)[0, 0] == pytest.approx(0.05)
    assert error_floor(_table(0.2, 1.5, t), t, 0.05, 0.1, 0.3, 0.1)[0, 0] == pytest.approx(0.2)
    assert error_floor(_table(0.2, 9.0, t), t, 0.05, 0.1, 0.3, 0.1)[0, 0] == pytest.approx(0.3)
    # a standing track gets none unless every track is asked for; (N,) times are taken too
    assert error_floor(_table(0.05, 1.5, t), t, 0.05, 0.1, 0.3, 0.1)[0, 0] == 0.0
    got = error_floor(_table(0.05, 1.5, t), np.array([t]), 0.05, 0.1, 0.3, None)
    assert got[0, 0] == pytest.approx(0.2)
    # moving_k 2: 0.2 m/s against a velocity's RMS σ of 0.15 m/s is not surely moving
    loose = np.diag([1e-4, 1e-4, 0.0225, 0.0225])[None, None]
    assert error_floor(_table(0.2, 1.5, t, loose), t, 0.05, 0.1, 0.3, 0.1, 2.0)[0, 0] == 0.0
    assert error_floor(_table(0.2, 1.5, t, loose), t, 0.05, 0.1, 0.3, 0.1, 1.0)[
        0, 0
    ] == pytest.approx(0.2)
    # faster than max_speed_m_s: none (with the moving test), every one with "all"
    assert error_floor(_table(0.8, 1.5, t), t, 0.05, 0.1, 0.3, 0.1, 0.0, 0.6)[0, 0] == 0.0
    assert error_floor(_table(0.5, 1.5, t), t, 0.05, 0.1, 0.3, 0.1, 0.0, 0.6)[
        0, 0
    ] == pytest.approx(0.2)
    assert error_floor(_table(0.8, 1.5, t), t, 0.05, 0.1, 0.3, None, 0.0, 0.6)[
        0, 0
    ] == pytest.approx(0.2)
    # no covariance (the oracle's tracks, the remembered discs): no margin
    nan = np.full((1, 1, 4, 4), np.nan)
    assert error_floor(_table(0.2, 1.5, t, nan), t, 0.05, 0.1, 0.3, None)[0, 0] == 0.0


def test_the_error_floor_planner_is_used_only_when_asked_for() -> None:
    off = straight_planner("priority_active", **OFF)
    on = straight_planner("priority_active", track_error_m=0.0, track_error_moving_k=0.0)
    both = straight_planner(
        "priority_active", track_error_rate_m_s=0.0, track_error_moving_k=0.0,
        uncertainty_sigma=2.0,
    )  # fmt: skip
    assert type(off.inner) is PriorityPlanner
    assert isinstance(on.inner, ErrorFloorPlanner)
    assert all(isinstance(p, ErrorFloorPlanner) for p in on.detours.planners.values())
    assert isinstance(both.inner, MarginPlanner)  # the covariance margin added too
    tracks = _table(0.2, 1.0, 5.0)
    on.inner.at(5.0)
    both.inner.at(5.0)
    assert on.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.1)
    sigma = MarginPlanner.extra_radius(both.inner, tracks)[0, 0]  # reported radius + 2 σ
    assert both.inner.extra_radius(tracks)[0, 0] == pytest.approx(sigma + 0.1)


def _decide(speed: float, since_s: float, kernel: str, **options: object) -> tuple[np.ndarray, int]:
    """Reference velocity and choice after 3 ticks with one track 0.55 m off the path, 0.9 m
    ahead, moving along x at ``speed`` (robot 0.25 + assumed 0.15 + clearance 0.1 = 0.5 m:
    just clear), its latest echo ``since_s`` before each tick."""
    planner = straight_planner("priority_active", kernel=kernel, **options)
    inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
    state = planner.init(1)
    for _ in range(3):
        tracks = _table(speed, since_s, inp.t_s)
        state, out = planner.plan(state, dataclasses.replace(inp, tracks=tracks))
    return out.reference.velocity[0], int(state.inner.choice[0])


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_a_track_without_an_echo_for_long_moves_the_robot_aside(kernel: str) -> None:
    rate = {"track_error_m": 0.0, "track_error_rate_m_s": 0.1, "track_error_moving_k": 0.0}
    v_off, c_off = _decide(-0.15, 2.0, kernel, **OFF)
    v_fresh, c_fresh = _decide(-0.15, 0.0, kernel, **rate)
    v_stale, c_stale = _decide(-0.15, 2.0, kernel, **rate)
    v_stand, c_stand = _decide(0.0, 2.0, kernel, **rate)
    v_all, c_all = _decide(0.0, 2.0, kernel, track_error_tracks="all", **rate)
    v_base, c_base = _decide(-0.15, 0.0, kernel, **{**rate, "track_error_m": 0.2})
    # off, or an echo this tick with no base margin: straight on
    assert v_off[1] == 0.0 and c_fresh == c_off and v_fresh[1] == 0.0
    # 2 s without an echo: 0.2 m of margin, the disc reaches the path's band, the robot moves
    # away from it
    assert c_stale != c_off and v_stale[1] < -0.01
    # a standing track is widened only with "all"; a base margin widens a fresh track
    assert c_stand == c_off and v_stand[1] == 0.0
    assert c_all != c_off and v_all[1] < -0.01
    assert c_base != c_off and v_base[1] < -0.01


def test_compiled_and_numpy_ticks_agree_with_the_error_floor() -> None:
    """Over the check problem, with echo times that change every tick, the kernel equals the
    reference (no stale cached margin)."""
    rng = np.random.default_rng(5)
    opts = {"track_error_m": 0.05, "track_error_rate_m_s": 0.2, "track_error_max_m": 0.4}

    def modify(inp: PlannerInput) -> PlannerInput:
        shape = inp.tracks.track_id.shape
        cov = np.broadcast_to(np.eye(4) * 1e-4, (*shape, 4, 4)).copy()
        seen = inp.t_s - rng.uniform(0.0, 2.0, shape)
        tracks = dataclasses.replace(inp.tracks, covariance=cov, last_seen_s=seen)
        return dataclasses.replace(inp, tracks=tracks)

    assert_active_ticks_agree(opts, modify, 1e-9)


@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("track_error_m", -0.01),
        ("track_error_m", 10.5),
        ("track_error_rate_m_s", -0.1),
        ("track_error_rate_m_s", 10.5),
        ("track_error_max_m", -0.01),
        ("track_error_max_m", 10.5),
        ("track_error_moving_k", -1.0),
        ("track_error_moving_k", 101.0),
    ],
)
def test_error_floor_options_out_of_range_are_refused(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=field):
        ActiveOptions(**{field: bad})


def test_error_floor_options_defaults_and_bounds() -> None:
    default = ActiveOptions()  # on by default: 0.1 m + 0.1 m/s on surely moving tracks
    assert (default.track_error_m, default.track_error_rate_m_s) == (0.1, 0.1)
    assert (default.track_error_max_m, default.track_error_tracks) == (0.3, "moving")
    assert default.track_error_moving_k == 3.0
    # not at a standing disc's place; the other conditions off
    assert default.track_error_standing_m == 0.1 and default.track_error_hold_s == 0.0
    assert (default.track_error_max_speed_m_s, default.track_error_stale_s) == (10.0, 100.0)
    o = ActiveOptions(track_error_m=10.0, track_error_rate_m_s=10.0, track_error_max_m=0.0)
    assert o.track_error_m == 10.0 and o.track_error_max_m == 0.0
    with pytest.raises(ValueError, match="track_error_tracks"):
        ActiveOptions(track_error_tracks="standing")


def test_moving_run_goes_on_while_the_same_track_stays_surely_moving() -> None:
    def table(track_id: int, speed: float):
        return dataclasses.replace(_table(speed, 0.0, 0.0), track_id=np.array([[track_id]]))

    run = moving_run(None, table(4, 0.2), 1.0, 0.1, 3.0)
    assert run.since_s[0, 0] == 1.0
    run = moving_run(run, table(4, 0.25), 1.5, 0.1, 3.0)
    assert run.since_s[0, 0] == 1.0  # goes on
    assert np.isnan(moving_run(run, table(4, 0.05), 2.0, 0.1, 3.0).since_s[0, 0])  # stands
    assert moving_run(run, table(5, 0.2), 2.0, 0.1, 3.0).since_s[0, 0] == 2.0  # a new track
    assert np.isnan(moving_run(run, table(4, 0.9), 2.0, 0.1, 3.0, 0.6).since_s[0, 0])  # too fast
    # ended, then surely moving again: a new run
    ended = moving_run(run, table(4, 0.05), 2.0, 0.1, 3.0)
    assert moving_run(ended, table(4, 0.2), 2.5, 0.1, 3.0).since_s[0, 0] == 2.5
    # the hold: the floor only after hold_s of surely moving ticks (NaN: not moving)
    t = table(4, 0.2)
    got = [
        error_floor(t, 2.0, 0.1, 0.0, 0.3, 0.1, 3.0, moving_for_s=np.array([[m]]), hold_s=1.0)
        for m in (0.5, 1.0, np.nan)
    ]
    assert [g[0, 0] for g in got] == [0.0, pytest.approx(0.1), 0.0]


def test_the_hold_widens_a_track_only_after_it_has_moved_that_long_in_the_planner() -> None:
    """Through ``priority_active``: with ``track_error_hold_s`` 1 s a track surely moving since
    the first tick is widened from 1 s on (the run kept in the planner's state), and a slot
    that changes its track starts again."""
    planner = straight_planner(
        "priority_active", track_error_m=0.1, track_error_rate_m_s=0.0, track_error_hold_s=1.0
    )
    inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
    state = planner.init(1)
    t0 = inp.t_s
    extra = []
    for k, track_id in enumerate([0, 0, 0, 0, 1, 1]):
        t = t0 + 0.5 * k
        tracks = dataclasses.replace(_table(0.2, 0.0, t), track_id=np.array([[track_id]]))
        state, _ = planner.plan(state, dataclasses.replace(inp, t_s=t, tracks=tracks))
        assert state.moving is not None and state.moving.track_id[0, 0] == track_id
        extra.append(float(planner.inner.extra_radius(tracks)[0, 0]))
    assert extra == [0.0, 0.0, pytest.approx(0.1), pytest.approx(0.1), 0.0, 0.0]
    # off by default: no run kept
    state = straight_planner("priority_active").init(1)
    assert state.moving is None


def test_a_track_at_a_standing_place_is_not_widened() -> None:
    """``at`` hands the floor the tracks at a standing disc's place: those get no floor, the
    others theirs; a table of other worlds (or a missing mask) leaves every track widened."""
    planner = straight_planner("priority_active", track_error_moving_k=0.0)
    tracks = _table(0.2, 1.0, 5.0)
    planner.inner.at(5.0, None, np.array([[True]]))
    assert planner.inner.extra_radius(tracks)[0, 0] == 0.0
    planner.inner.at(5.0, None, np.array([[False]]))
    assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.2)
    planner.inner.at(5.0, None, np.array([[True], [True]]))  # two worlds: not this table's
    assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("track_error_hold_s", -0.1),
        ("track_error_hold_s", 61.0),
        ("track_error_standing_m", -1.5),
        ("track_error_standing_m", 10.5),
        ("track_error_max_speed_m_s", -0.1),
        ("track_error_stale_s", -1.0),
    ],
)
def test_the_floors_conditions_out_of_range_are_refused(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=field):
        ActiveOptions(**{field: bad})
