"""A moving track near the robot that moves away from it may turn round (``reverse_range_m``,
``reverse_lag_s`` of ``priority_active``): which tracks are held, how, and a patrol episode
whose disc turned round beside the robot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.priority_active_reverse import held, reversal_mask
from mecanav.runner import full_summary, simulate
from mecanav.scenario.families import family_entry, make_family
from mecanav.scenario.overrides import apply_overrides, with_methods

ROBOT_R = 0.25


def _tracks(xy: list[tuple[float, float]], v: list[tuple[float, float]]) -> Tracks:
    """One world, one well-known track (0.15 m, 2 s old, 20 readings) per centre and velocity."""
    t = len(xy)
    cov = np.zeros((1, t, 4, 4))
    cov[..., 2, 2] = cov[..., 3, 3] = 0.02**2
    return Tracks(
        track_id=np.arange(t)[None], position_m=np.array([xy], float),
        velocity_m_s=np.array([v], float), covariance=cov, age_s=np.full((1, t), 2.0),
        n_readings=np.full((1, t), 20), last_seen_s=np.zeros((1, t)),
        direction=np.zeros((1, t), dtype=np.int8), radius_m=np.full((1, t), 0.15),
    )  # fmt: skip


def _mask(tracks: Tracks, robot_v: tuple[float, float] = (0.0, 0.0)) -> list[bool]:
    """Which tracks are held with the robot at the origin moving at ``robot_v`` (1 m range)."""
    o = ActiveOptions()
    return reversal_mask(
        tracks, np.zeros((1, 2)), np.array([robot_v]), ROBOT_R, 1.0,
        o.reverse_opening_m_s, o.static_speed_m_s, o.min_track_readings, o.min_track_age_s,
    )[0].tolist()  # fmt: skip


def test_only_moving_tracks_near_the_robot_that_move_away_are_held() -> None:
    tracks = _tracks(
        [(0.8, 0.3), (0.8, 0.3), (0.8, 0.3), (2.5, 0.3), (0.0, -0.7)],
        [(0.0, 0.2), (0.0, -0.2), (0.0, 0.05), (0.0, 0.2), (0.1, -0.2)],
    )
    # away, toward, too slow (standing already), too far (2.5 m - rims > 1 m), away behind-right
    assert _mask(tracks) == [True, False, False, False, True]


def test_a_track_keeping_pace_beside_the_robot_is_not_held() -> None:
    """Moving away in the world frame, but at the robot's own velocity: it does not move away
    from the robot."""
    tracks = _tracks([(0.3, -0.7), (0.3, -0.7)], [(0.26, -0.1), (0.26, -0.35)])
    assert _mask(tracks) == [True, True]
    # the second still moves away from the robot, at 0.25 m/s to its right
    assert _mask(tracks, robot_v=(0.26, -0.1)) == [False, True]


def test_young_or_uncertain_tracks_are_not_held() -> None:
    tracks = _tracks([(0.8, 0.3), (0.8, 0.3)], [(0.0, 0.2), (0.0, 0.2)])
    young = dataclasses.replace(tracks, age_s=np.array([[0.2, 2.0]]))
    cov = tracks.covariance.copy()
    cov[0, 1, 2, 2] = cov[0, 1, 3, 3] = 0.15**2  # velocity std 0.15 m/s: 0.2 m/s not trusted
    assert _mask(dataclasses.replace(young, covariance=cov)) == [False, False]


def test_a_held_track_stands_grown_by_its_lag() -> None:
    tracks = _tracks([(0.8, 0.3), (0.8, -0.3)], [(0.0, 0.2), (0.1, -0.2)])
    tracks = dataclasses.replace(tracks, direction=np.array([[1, -1]], dtype=np.int8))
    out = held(tracks, np.array([[True, False]]), 1.5, 0.15)
    np.testing.assert_array_equal(out.velocity_m_s, [[[0.0, 0.0], [0.1, -0.2]]])
    np.testing.assert_allclose(out.radius_m, [[0.15 + 0.2 * 1.5, 0.15]], rtol=0, atol=1e-12)
    assert out.direction.tolist() == [[0, -1]]
    np.testing.assert_array_equal(out.position_m, tracks.position_m)
    # a table without radii: the assumed radius, grown alike
    bare = held(dataclasses.replace(tracks, radius_m=None), np.array([[True, False]]), 1.0, 0.15)
    np.testing.assert_allclose(bare.radius_m, [[0.35, 0.15]], rtol=0, atol=1e-12)


def _patrol_summary(reverse_range_m: float | None, extra: dict | None = None) -> dict:
    options = dataclasses.replace(family_entry("patrol").options(), speed_m_s=(0.1, 0.28))
    episode = make_family("patrol", options).episode(100, 34)
    scenario = with_methods(episode.scenario, "priority_active", "kalman")
    avoidance = dict(extra or {})
    if reverse_range_m is not None:
        avoidance["reverse_range_m"] = reverse_range_m
    if avoidance:
        scenario = apply_overrides(scenario, {"avoidance": avoidance})
    return full_summary(simulate(scenario), None)


@pytest.mark.parametrize("reverse_range_m", [None, 1.0])
def test_patrol_episode_turning_round_beside_the_robot(reverse_range_m: float | None) -> None:
    """``patrol`` episode 34 of benchmark seed 100, patrols no faster than the robot (kalman):
    a 0.11 m disc patrolling at 0.22 m/s turns round at the end of its beat 0.2 m from the
    robot's rim. Its track kept the old velocity, away from the robot, for over a second
    while the disc came back, and ran into the robot. Held where it is, the disc is passed
    with clearance (``reverse_range_m`` 1 m; the default, 0, predicts every track at its
    velocity). Without the memory of standing tracks (``lost_hold_s`` 0): with it the default
    passes this episode too (0.135 m measured)."""
    assert ActiveOptions().reverse_range_m == 0.0
    # (the error floor for moving tracks, on by default, off: it passes this episode too)
    no_floor = {"track_error_m": 0.0, "track_error_rate_m_s": 0.0}
    summary = _patrol_summary(reverse_range_m, {"lost_hold_s": 0.0, **no_floor})
    assert summary["reached_goal"]
    if reverse_range_m is None:  # the default: tracks predicted at their velocity, contact
        assert summary["collisions"] >= 1
        assert summary["min_clearance_m"] < 0.0
        with_memory = _patrol_summary(None, no_floor)
        assert with_memory["collisions"] == 0 and with_memory["min_clearance_m"] >= 0.10
    else:
        assert summary["collisions"] == 0
        assert summary["min_clearance_m"] >= 0.10
