"""``priority_active``'s moving test on a track's own path, and the error floor it gates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import one_track_input, straight_planner

from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.track_path import SAMPLES, on_path, path_init, path_step

SURE = np.diag([1e-4, 1e-4, 1e-4, 1e-4])[None, None]
"""(1, 1, 4, 4) a covariance that says the track is known to 1 cm and 1 cm/s."""


def _tracks(ids: list[int], xs: list[float], speed: float) -> object:
    """One world, a track per entry at (x, 0.55) moving along -x at ``speed`` [m/s]."""
    planner = straight_planner("priority_active")
    base = one_track_input(planner.inner, (3.9, 0.55), 2.0).tracks
    n = len(ids)
    pos = np.stack([np.array(xs), np.full(n, 0.55)], axis=-1)[None]
    vel = np.zeros((1, n, 2))
    vel[0, :, 0] = -speed
    return dataclasses.replace(
        base, track_id=np.array([ids]), position_m=pos, velocity_m_s=vel,
        covariance=np.broadcast_to(SURE, (1, n, 4, 4)).copy(), age_s=np.full((1, n), 2.0),
        n_readings=np.full((1, n), 20), last_seen_s=np.zeros((1, n)),
        direction=np.zeros((1, n), dtype=np.int8),
    )  # fmt: skip


def test_on_path_tells_a_moving_centre_from_one_that_stays_with_a_false_speed() -> None:
    """Slot 0 moves 0.2 m/s along its velocity, slot 1 reads 0.2 m/s but stays put, slot 2
    moves at a third of its speed; ticks of 0.1 s, a 1 s window, half the speed asked."""
    log = path_init(1, 3)
    assert log.track_id.shape == (1, 3, SAMPLES + 1)
    every = 1.0 / SAMPLES
    got = []
    for k in range(16):
        t = 0.1 * k
        tracks = _tracks([0, 1, 2], [4.0 - 0.2 * t, 4.0, 4.0 - 0.2 / 3 * t], 0.2)
        log = path_step(log, tracks, t, every)
        got.append(on_path(log, tracks, t, 1.0, 0.5, 0.5)[0])
    assert not got[3].any()  # 0.3 s of history: younger than min_s, none counts
    assert got[5].tolist() == [True, False, False]
    assert got[15].tolist() == [True, False, False]  # the ring keeps the last 1 s only
    # a third of the speed passes a fraction of 0.3
    assert on_path(log, tracks, 1.5, 1.0, 0.5, 0.3)[0].tolist() == [True, False, True]


def test_a_slot_that_takes_another_track_starts_its_history_again() -> None:
    log = path_init(1, 1, 11)
    for k in range(11):
        t = 0.1 * k
        track_id = 7 if k < 8 else 8  # a new track from 0.8 s on
        tracks = _tracks([track_id], [4.0 - 0.2 * t], 0.2)
        log = path_step(log, tracks, t, 0.1)
    assert not on_path(log, tracks, 1.0, 1.0, 0.5, 0.5)[0, 0]  # followed for 0.2 s only
    assert on_path(log, tracks, 1.0, 1.0, 0.2, 0.5)[0, 0]
    empty = dataclasses.replace(tracks, track_id=np.array([[-1]]))
    assert not on_path(path_step(log, empty, 1.1, 0.1), empty, 1.1, 1.0, 0.0, 0.0)[0, 0]


def _widened(options: dict, moving: bool, ticks: int = 8) -> list[float]:
    """The extra radius the planner gives one track 0.55 m off the path, 0.9 m ahead, read
    0.15 m/s along -x, whose centre moves so (``moving``) or stays, after each tick of
    0.1 s."""
    planner = straight_planner("priority_active", track_error_rate_m_s=0.0, **options)
    inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
    state = planner.init(1)
    t0 = inp.t_s
    extra = []
    for k in range(ticks):
        t = t0 + 0.1 * k
        x = 3.9 - 0.15 * 0.1 * k * moving
        tracks = _tracks([0], [x], 0.15)
        state, _ = planner.plan(state, dataclasses.replace(inp, t_s=t, tracks=tracks))
        extra.append(float(planner.inner.extra_radius(tracks)[0, 0]))
    return extra


def test_the_floor_widens_only_tracks_that_move_on_their_path() -> None:
    gate = {"track_path_fraction": 0.5, "track_path_s": 1.0, "track_path_min_s": 0.3}
    # off (the default): the floor from the first tick, moving or not
    assert _widened({}, False) == [pytest.approx(0.1)] * 8
    # on: nothing until 0.3 s of history, then the floor only for the track that moves
    moving = _widened(gate, True)
    assert moving[:3] == [0.0] * 3 and moving[3:] == [pytest.approx(0.1)] * 5
    assert _widened(gate, False) == [0.0] * 8
    # a larger base for the tracks that move on their path
    bigger = _widened({**gate, "track_error_path_m": 0.2}, True)
    assert bigger[3:] == [pytest.approx(0.2)] * 5
    # without the gate the others keep the floor, and only those that move get the larger base
    ungated = {**gate, "track_path_gate": False, "track_error_path_m": 0.2}
    assert _widened(ungated, False) == [pytest.approx(0.1)] * 8
    moving = _widened(ungated, True)
    assert moving[:3] == [pytest.approx(0.1)] * 3 and moving[3:] == [pytest.approx(0.2)] * 5
    # the log is kept only with the test on
    planner = straight_planner("priority_active")
    assert planner.init(1).path is None


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_with_a_larger_base_the_robot_moves_aside_of_a_track_on_its_path(kernel: str) -> None:
    """The track of :func:`_widened` just clears the robot's band (robot 0.25 + assumed 0.15
    + clearance 0.1 = 0.5 m against 0.55 m): widened by 0.2 m it does not, and the robot
    moves away from it, only when the track moves on its path."""
    opts = {
        "kernel": kernel, "track_path_fraction": 0.5, "track_path_s": 1.0,
        "track_path_min_s": 0.3, "track_error_path_m": 0.2, "track_error_m": 0.0,
        "track_error_rate_m_s": 1e-9,
    }  # fmt: skip
    lateral = {}
    for moving in (True, False):
        planner = straight_planner("priority_active", **opts)
        inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
        state = planner.init(1)
        for k in range(8):
            tracks = _tracks([0], [3.9 - 0.015 * k * moving], 0.15)
            t = inp.t_s + 0.1 * k
            state, out = planner.plan(state, dataclasses.replace(inp, t_s=t, tracks=tracks))
        lateral[moving] = float(out.reference.velocity[0, 1])
    assert lateral[False] == 0.0
    assert lateral[True] < -0.01


def test_track_path_options_defaults_and_ranges() -> None:
    o = ActiveOptions()
    assert o.track_path_fraction == 0.0 and o.track_path_gate  # off by default
    assert (o.track_path_s, o.track_path_min_s, o.track_error_path_m) == (2.0, 0.5, 0.0)
    for field, bad in [
        ("track_path_fraction", -0.1), ("track_path_fraction", 10.5), ("track_path_s", 0.0),
        ("track_path_s", 31.0), ("track_path_min_s", -0.1), ("track_error_path_m", -0.01),
        ("track_error_path_m", 10.5),
    ]:  # fmt: skip
        with pytest.raises(ValueError, match=field):
            ActiveOptions(**{field: bad})
