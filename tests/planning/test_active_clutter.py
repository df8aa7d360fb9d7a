"""priority_active in static clutter: no detour for a track due after the goal, and no rear
look while something lies near ahead (``static_clutter`` episodes that used to fail)."""

from __future__ import annotations

import dataclasses

import numpy as np
from test_active_behind import _tracks

from mecanav.planning.avoidance import behind
from mecanav.planning.avoidance import sectors as sec
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import apply_overrides, with_methods
from mecanav.sim.simulator import run
from mecanav.types import AVOIDING, STALLED


def _episodes(
    family_name: str,
    family_options: dict,
    cases: list[tuple[int, int]],
    options: dict,
    perception: str = "kalman",
) -> tuple:
    """Episodes (benchmark seed, index) of a family with ``priority_active`` and ``options``,
    run as one batch recorded; (recording, scenarios)."""
    family = make_family(family_name, family_options)
    scenarios = [
        apply_overrides(
            with_methods(family.episode(seed, i).scenario, "priority_active", perception),
            {"avoidance": options},
        )
        for seed, i in cases
    ]
    scenarios = [
        dataclasses.replace(s, simulation=dataclasses.replace(s.simulation, record=True))
        for s in scenarios
    ]
    return run(build_batch(scenarios), scenarios[0].simulation), scenarios


BEFORE_LOOKS = {"look_track": False, "ghost_hold_s": 0.0}
"""Items 16 and 17 (the ghosts of moving tracks that ended and the look at a track, on by
default) off: the method the episodes pinned below were read with."""


def _clutter(cases: list[tuple[int, int]], options: dict, perception: str = "kalman") -> tuple:
    """``static_clutter`` episodes (benchmark seed, index) run as one batch."""
    return _episodes("static_clutter", {}, cases, options, perception)


def _clearance(rec, scenarios) -> np.ndarray:
    """(N,) smallest edge-to-edge distance of each world's robot to any of its discs [m]."""
    xy = rec.channels["state"][:, :, None, :2]
    obs = rec.channels["obstacles"][..., :2]
    out = []
    for w, s in enumerate(scenarios):
        radii = np.array([o.radius_m for o in s.obstacles])
        gaps = np.hypot(*(xy[:, w] - obs[:, w, : len(radii)]).transpose(2, 0, 1))
        out.append((gaps - rec.meta["robot_radius_m"] - radii[None, :]).min())
    return np.array(out)


def test_clutter_cases_that_failed_reach_the_goal_with_clearance() -> None:
    # seed 100 episodes 31 and 50, seed 200 episode 26: a track of a standing disc, seen
    # behind during a rear look with a false speed, made the robot give way at its goal (or
    # just before it) until the time ran out
    cases = [(100, 31), (100, 50), (200, 26)]
    rec, scenarios = _clutter(cases, {})
    assert rec.reached_goal.all()
    assert (_clearance(rec, scenarios) >= 0.10).all()
    modes = rec.channels["mode"]
    for w in range(len(cases)):
        end = int(rec.arrival_index[w])
        assert modes[end - 1, w] not in (AVOIDING, STALLED)


def test_no_look_with_discs_near_ahead_passes_a_gap_that_stalled() -> None:
    # seed 400 episode 13: a look begun with discs 1.3 m ahead had the forward sonars turned
    # away when the avoidance began, and the robot stalled in front of a gap; with
    # rear_clear_m (off by default: on the tuning seeds it did not raise the success) no
    # look begins then and the robot passes. Since close tracks merge only when their
    # velocities agree (the kalman tracker's merge_velocity_chi2), the default passes too.
    rec, scenarios = _clutter([(400, 13)], {"rear_clear_m": 1.5, **BEFORE_LOOKS})
    assert rec.reached_goal[0]
    assert _clearance(rec, scenarios)[0] >= 0.10
    rec_off, scenarios_off = _clutter([(400, 13)], BEFORE_LOOKS)
    assert rec_off.reached_goal[0]
    assert _clearance(rec_off, scenarios_off)[0] > 0.0


def test_a_track_due_after_the_goal_does_not_block() -> None:
    # 1.5 m behind, 0.22 m/s faster than the robot: due at the safety distance in 4.5 s
    tracks = _tracks([(1.5, 0.1)], [(0.5, 0.0)])
    o = ActiveOptions()
    u, normal = np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])
    pose, vel = np.array([[3.0, 0.0, 0.0]]), np.array([[0.28, 0.0, 0.0]])
    safe = np.full((1, 1), 0.5)
    for remaining, blocks in ((None, True), (20.0, True), (5.0, True), (4.0, False), (0.0, False)):
        left = None if remaining is None else np.array([remaining])
        b, *_ = behind.threats(
            tracks, pose[:, :2], u, normal, pose, vel, np.zeros(1), safe, o, left
        )
        assert b[0, 0] == blocks


def test_giving_way_ends_at_the_goal_unless_a_track_blocks() -> None:
    o = ActiveOptions()
    s = behind.GiveWayState(np.ones(2, bool), np.ones(2), np.full(2, 0.8), np.full(2, 30.0))
    lat = np.zeros((2, 2, 1))
    alongside = np.ones((2, 1), bool)
    pass_s = np.full((2, 1), 5.0)
    safe = np.full((2, 1), 0.5)
    args = (lat, alongside, pass_s, safe, np.zeros(2), 10.0, o, np.ones(2, bool))
    arrived = np.array([True, False])
    # alongside and waiting for the pass: the world at its goal stops giving way
    new = behind.give_way_step(s, np.zeros((2, 1), bool), *args, arrived)
    np.testing.assert_array_equal(new.active, [False, True])
    # a blocking track keeps both giving way
    new = behind.give_way_step(s, np.ones((2, 1), bool), *args, arrived)
    np.testing.assert_array_equal(new.active, [True, True])


def test_something_near_ahead_holds_the_look_off() -> None:
    rec = sec.empty_record(3, 48, 5.0)
    pose = np.zeros((3, 3))
    travel = np.tile([1.0, 0.0], (3, 1))
    # world 0: a track 1 m ahead (0.65 m from the rim with its 0.1 m radius); world 1: the
    # same track behind; world 2: no track, a fresh echo 1.2 m out at 20° off the travel
    one = _tracks([(1.0, 0.0)], [(0.0, 0.0)])
    back = _tracks([(-1.0, 0.0)], [(0.0, 0.0)])
    tracks = dataclasses.replace(
        one,
        **{
            f.name: np.concatenate(
                [getattr(one, f.name), getattr(back, f.name), getattr(back, f.name)]
            )
            for f in dataclasses.fields(one)
            if getattr(one, f.name) is not None
        },
    )
    tracks = dataclasses.replace(
        tracks,
        track_id=np.array([[0], [0], [-1]]),
        radius_m=np.array([[0.1], [0.1], [np.nan]]),
    )
    k = int(np.argmin(np.abs(sec.sector_bearings(48) - np.deg2rad(20.0))))
    free, echo = rec.free_m.copy(), rec.echo.copy()
    free[2, k], echo[2, k] = 1.2, True
    rec = sec.SectorRecord(free, np.full((3, 48), 9.5), echo)
    near = behind.near_ahead(tracks, rec, pose, travel, 0.25, 1.5, 10.0, 1.0)
    np.testing.assert_array_equal(near, [True, False, True])
    np.testing.assert_array_equal(
        behind.near_ahead(tracks, rec, pose, travel, 0.25, 0.5, 10.0, 1.0), [False] * 3
    )
    # an echo older than the known time is not what the robot is about to pass
    np.testing.assert_array_equal(
        behind.near_ahead(tracks, rec, pose, travel, 0.25, 1.5, 11.0, 1.0), [True, False, False]
    )
