"""priority_active's look at a track: the heading turns a cone toward a moving track no cone
sees, holds the aimed heading, turns back, per world; with nothing to look at it is off."""

from __future__ import annotations

import numpy as np
import pytest
from test_priority_active import _context, _run

from mecanav.perception.base import Tracks
from mecanav.planning.avoidance import track_look as tl
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import make_planner
from mecanav.sensing.layout import SonarLayout

DT = 0.02
POINTING = np.asarray(SonarLayout.paper().pointing_angle_rad, dtype=float)
HALF_FOV = np.deg2rad(7.5)
RIM = 0.2
LOOK = {"look_track": True, "scan_trigger": "off", "rear_look": False, "give_way": False}


def _tracks(xy: np.ndarray, vel: np.ndarray, seen_s: float = -1.0) -> Tracks:
    """Mature tracks (N worlds, T slots) at ``xy`` moving at ``vel``, last echo at ``seen_s``."""
    n, k = xy.shape[:2]
    return Tracks(
        track_id=np.tile(np.arange(k), (n, 1)), position_m=np.asarray(xy, float),
        velocity_m_s=np.asarray(vel, float), covariance=np.zeros((n, k, 4, 4)),
        age_s=np.full((n, k), 3.0), n_readings=np.full((n, k), 20),
        last_seen_s=np.full((n, k), seen_s), direction=np.zeros((n, k), dtype=np.int8),
    )  # fmt: skip


def _at(bearing_deg: float, dist_m: float) -> tuple[float, float]:
    b = np.deg2rad(bearing_deg)
    return dist_m * np.cos(b), dist_m * np.sin(b)


def test_the_nearest_unseen_moving_track_is_the_target() -> None:
    o = ActiveOptions(look_track=True, look_track_min_bearing_deg=0.0)
    # in a gap (60°), in a cone (45°), standing in a gap (-60°), far (20°), nearest in a gap (-120°)
    xy = np.array([[_at(60, 1.2), _at(45, 0.8), _at(-60, 0.7), _at(20, 4.0), _at(-120, 1.0)]])
    vel = np.array([[(0.2, 0.0), (0.2, 0.0), (0.0, 0.0), (0.2, 0.0), (0.2, 0.0)]])
    pose, velocity = np.zeros((1, 3)), np.zeros((1, 3))
    s = tl.track_look_init(1)
    args = (POINTING, HALF_FOV, RIM, o)
    target, bearing = tl.look_targets(s, _tracks(xy, vel), pose, velocity, 0.0, *args)
    assert target[0] == 4 and bearing[0] == pytest.approx(np.deg2rad(-120.0))
    # only behind every cone (the default, 97.5° at least off the heading): 60° is not taken
    far = ActiveOptions(look_track=True)  # (by default behind every cone only)
    xy2 = xy[:, :4]
    t2, _ = tl.look_targets(
        s, _tracks(xy2, vel[:, :4]), pose, velocity, 0.0, POINTING, HALF_FOV, RIM, far
    )
    t1, _ = tl.look_targets(s, _tracks(xy2, vel[:, :4]), pose, velocity, 0.0, *args)
    assert t1[0] == 0 and t2[0] == -1
    # an echo just now: with look_track_after_s 0.5 s it is not taken
    quiet = ActiveOptions(look_track=True, look_track_min_bearing_deg=0.0, look_track_after_s=0.5)
    t3, _ = tl.look_targets(
        s, _tracks(xy, vel, seen_s=0.0), pose, velocity, 0.0, POINTING, HALF_FOV, RIM, quiet
    )
    assert t3[0] == -1


def test_the_look_aims_once_holds_and_turns_back_within_its_limits() -> None:
    o = ActiveOptions(look_track=True)
    s = tl.track_look_init(1)
    bearing = np.array([np.deg2rad(150.0)])  # behind on the left: the +90° cone needs 60°
    zeros = np.zeros(1)
    offsets, rates, targets = [], [], []
    for k in range(300):
        # as look_targets holds it: from the first tick while the hold lasts
        going = (k == 0 or s.target_id[0] == 3) and s.since_s[0] < o.look_track_hold_s
        target = np.array([3 if going else -1])
        heading = zeros + s.offset  # the robot on its reference heading
        s = tl.track_look_step(s, target, bearing, heading, zeros, zeros, POINTING, o, DT)
        offsets.append(s.offset[0])
        rates.append(s.rate[0])
        targets.append(s.target_id[0])
        bearing = bearing + np.deg2rad(5.0) * DT  # the estimate moves: the aim does not chase
    offsets, rates = np.array(offsets), np.array(rates)
    assert np.abs(rates).max() <= np.deg2rad(o.look_track_rate_deg_s) + 1e-12
    assert np.abs(np.diff(rates)).max() <= np.deg2rad(o.look_track_accel_deg_s2) * DT + 1e-12
    held = np.flatnonzero(np.array(targets) == 3)
    assert (held[-1] - held[0]) * DT > o.look_track_hold_s  # the turn, then the hold
    peak = offsets.max()
    assert np.rad2deg(peak) == pytest.approx(60.0, abs=1.0) and np.rad2deg(peak) <= 60.0 + 1e-9
    assert offsets[-1] == 0.0 and rates[-1] == 0.0  # back on the path's heading
    assert s.rest_s[0] == 0.0 and targets[-1] == -1
    # (the last step snaps a remainder under 1e-4 rad to the path heading)
    np.testing.assert_allclose(np.diff(offsets), 0.5 * (rates[1:] + rates[:-1]) * DT, atol=1.1e-4)


def test_a_look_beyond_its_largest_turn_does_not_begin() -> None:
    o = ActiveOptions(look_track=True, look_track_max_deg=20.0)
    s = tl.track_look_init(1)
    z = np.zeros(1)
    s = tl.track_look_step(
        s, np.array([0]), np.array([np.deg2rad(150.0)]), z, z, z, POINTING, o, DT
    )
    assert s.target_id[0] == -1 and s.offset[0] == 0.0


def _looking_run(planner, xy: np.ndarray, vel: np.ndarray, ticks: int) -> list:
    """Ticks with the robot on its reference, every sonar silent, and tracks that move with
    ``vel`` from ``xy`` (N, T, 2)."""
    return _run(planner, ticks, n=xy.shape[0], tracks_at=lambda t: _tracks(xy + vel * t, vel))


def test_the_planner_turns_a_cone_to_a_track_behind_per_world() -> None:
    ctx = _context()
    on = make_planner("priority_active", {**LOOK, "look_track_min_bearing_deg": 97.5}, ctx)
    # world 0: a disc closing from behind-left; world 1: one far ahead (no look)
    xy = np.array([[(-0.9, 0.5)], [(6.0, 0.0)]])
    vel = np.array([[(0.35, 0.0)], [(-0.1, 0.0)]])
    outs = _looking_run(on, xy, vel, 60)
    heading = np.array([out.reference.pose[:, 2] for out in outs])
    assert heading[:, 0].max() > np.deg2rad(30.0)  # the +90° cone turned back toward it
    np.testing.assert_array_equal(heading[:, 1], 0.0)
    for w in range(2):  # each world as if alone
        alone = _looking_run(on, xy[w : w + 1], vel[w : w + 1], 60)
        np.testing.assert_array_equal(
            [out.reference.pose[0] for out in alone], [out.reference.pose[w] for out in outs]
        )


def test_with_nothing_to_look_at_it_is_as_without() -> None:
    ctx = _context()
    on = _run(make_planner("priority_active", {"look_track": True}, ctx), 300)
    off = _run(make_planner("priority_active", {"look_track": False}, ctx), 300)
    for a, b in zip(on, off, strict=True):
        np.testing.assert_array_equal(a.reference.pose, b.reference.pose)
        np.testing.assert_array_equal(a.reference.velocity, b.reference.velocity)
        np.testing.assert_array_equal(a.mode, b.mode)


def test_a_following_look_keeps_its_cone_on_the_moving_bearing() -> None:
    z = np.zeros(1)
    ends = {}
    for follow in (False, True):
        o = ActiveOptions(look_track=True, look_track_follow=follow, look_track_hold_s=3.0)
        s, bearing = tl.track_look_init(1), np.array([np.deg2rad(150.0)])
        for _ in range(100):  # 2 s: turned and holding
            s = tl.track_look_step(s, np.array([0]), bearing, z + s.offset, z, z, POINTING, o, DT)
            bearing = bearing + np.deg2rad(10.0) * DT
        ends[follow] = (np.rad2deg(s.offset[0]), int(s.cone[0]))
    assert ends[False][0] == pytest.approx(60.0, abs=0.5)  # the aim of the first tick
    # following: the same (+90°) cone on a bearing that moved by 20° in 2 s, a lag behind it
    # ... up to look_track_max_deg (75°) from the path's heading
    assert ends[True][1] == ends[False][1] and 72.0 < ends[True][0] <= 75.0 + 1e-9
