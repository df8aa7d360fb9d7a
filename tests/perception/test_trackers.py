"""Behaviour both trackers of sonar echoes share: static and crossing obstacles, timeouts, ids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.perception import (
    PerceptionConfig,
    Tracker,
    available_trackers,
    make_tracker,
    perception_config,
)
from mecanav.perception.base import crossing_direction

from .synthetic import (
    DT,
    METHODS,
    nearest,
    run,
    sensor_world_poses,
    synthetic_ranges,
    update,
)


@pytest.mark.parametrize("method", METHODS)
def test_static_obstacle_zero_velocity_direction_zero(method: str) -> None:
    centre = np.array([[[2.0, 0.0]]])
    tracks, _ = run(method, lambda t: centre, 150)
    j = nearest(tracks, 0, centre[0, 0])
    assert tracks.valid[0].sum() == 1
    assert np.linalg.norm(tracks.position_m[0, j] - centre[0, 0]) < 0.1
    assert tracks.speed_m_s[0, j] < 0.05
    assert tracks.direction[0, j] == 0
    assert tracks.n_readings[0, j] == 100  # both forward sensors, 50 firings


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("expected", [1, -1])
def test_crossing_direction_both_sides(method: str, expected: int) -> None:
    """An obstacle crossing the path perpendicularly, for both trackers.

    The path runs along -y (path_dir = (0, -1)), so its left side is +x: an obstacle moving
    along +x moves right to left (+1), along -x left to right (-1). It moves along the
    forward sensors' axes, where a range places its centre exactly.
    """
    path_dir = np.array([[0.0, -1.0]])

    def centres(t: float) -> np.ndarray:
        x = 1.0 + 0.3 * t if expected > 0 else 2.5 - 0.3 * t
        return np.array([[[x, 0.0]]])

    tracks, _ = run(method, centres, 150, path_dir=path_dir)
    j = nearest(tracks, 0, centres(149 * DT)[0, 0])
    assert tracks.direction[0, j] == expected
    assert abs(tracks.speed_m_s[0, j] - 0.3) < 0.08


@pytest.mark.parametrize("method", METHODS)
def test_two_separated_obstacles_two_tracks(method: str) -> None:
    centres = np.array([[[2.0, 0.0], [1.0, 1.0]]])  # ahead and on the +45 degree axis
    sp = sensor_world_poses(np.zeros((1, 3)))
    on_axis = sp[0, 2, :2] + 1.2 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    centres[0, 1] = on_axis
    tracks, _ = run(method, lambda t: centres, 90)
    assert tracks.valid[0].sum() == 2
    ids = tracks.track_id[0, tracks.valid[0]]
    assert len(set(ids.tolist())) == 2
    for c in centres[0]:
        j = nearest(tracks, 0, c)
        assert np.linalg.norm(tracks.position_m[0, j] - c) < 0.15


@pytest.mark.parametrize("method", METHODS)
def test_track_deleted_after_timeout(method: str) -> None:
    cfg = perception_config(method=method, track_timeout_s=0.5)

    def centres(t: float) -> np.ndarray:
        # Visible for 1 s, then far out of range.
        return np.array([[[2.0, 0.0]]]) if t < 1.0 else np.array([[[20.0, 20.0]]])

    _, history = run(method, centres, 100, cfg=cfg)
    seen = history[49]
    assert seen.valid[0].sum() == 1
    last_seen = float(seen.last_seen_s[0, seen.valid[0]][0])
    for k in range(50, 100):
        t = k * DT
        alive = history[k].valid[0].any()
        assert alive == (t - last_seen <= 0.5 + 1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_deterministic_and_batch_independent(method: str) -> None:
    def centres(t: float) -> np.ndarray:
        return np.array(
            [
                [[2.0, -0.5 + 0.2 * t], [1.2, 1.0]],
                [[1.5, 0.4 - 0.25 * t], [3.0, 0.0]],
                [[2.5, 0.0], [0.9, -0.9]],
            ]
        )

    def single(t: float) -> np.ndarray:
        return centres(t)[1:2]

    a, _ = run(method, centres, 120, seed=3)
    b, _ = run(method, centres, 120, seed=3)
    for field in ("track_id", "position_m", "velocity_m_s", "direction", "n_readings"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    # World 1 alone: the synthetic noise of world 1 must be the same, so draw it per world.
    rng_all = np.random.default_rng(9)
    noise = rng_all.standard_normal((120, 3, 6)) * 0.003
    outs = []
    for sel in (slice(0, 3), slice(1, 2)):
        tracker = make_tracker(PerceptionConfig(method=method))
        n = sel.stop - sel.start
        state = tracker.init(n)
        for k in range(120):
            t = k * DT
            fire = k % 3 == 0
            pose = np.zeros((n, 3))
            r = synthetic_ranges(pose, centres(t)[sel]) + noise[k, sel]
            r = r if fire else np.full((n, 6), np.nan)
            state = update(
                tracker, state, t, r, np.full(6, fire), pose, np.tile([1.0, 0.0], (n, 1))
            )
        outs.append(tracker.tracks(state))
    full, alone = outs
    for field in ("track_id", "position_m", "velocity_m_s", "covariance", "direction"):
        np.testing.assert_array_equal(getattr(full, field)[1], getattr(alone, field)[0])


@pytest.mark.parametrize("method", METHODS)
def test_update_is_pure(method: str) -> None:
    tracker = make_tracker(PerceptionConfig(method=method))
    state = tracker.init(1)
    ranges = synthetic_ranges(np.zeros((1, 3)), np.array([[[2.0, 0.0]]]))
    s1 = update(
        tracker, state, 0.0, ranges, np.ones(6, bool), np.zeros((1, 3)), np.array([[1.0, 0]])
    )
    before = {k: np.array(v, copy=True) for k, v in vars(s1).items() if isinstance(v, np.ndarray)}
    update(tracker, s1, 0.06, ranges, np.ones(6, bool), np.zeros((1, 3)), np.array([[1.0, 0]]))
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(s1, k), v)


def test_crossing_direction_rule() -> None:
    v = np.array([[[0.0, 0.3], [0.0, -0.3], [0.02, 0.02], [0.3, 0.0]]])
    d = crossing_direction(v, np.array([[1.0, 0.0]]), 0.05)
    np.testing.assert_array_equal(d, [[1, -1, 0, 0]])


def test_unknown_method_lists_available() -> None:
    assert set(METHODS) <= set(available_trackers())
    with pytest.raises(ValueError, match="kalman"):
        make_tracker(PerceptionConfig(method="nope"))


def test_trackers_follow_protocol_and_start_empty() -> None:
    for method in METHODS:
        tracker = make_tracker(PerceptionConfig(method=method))
        assert isinstance(tracker, Tracker)
        tracks = tracker.tracks(tracker.init(4))
        assert tracks.track_id.shape == (4, 8)
        assert not tracks.valid.any()
        assert tracks.covariance.shape == (4, 8, 4, 4)
        assert tracks.direction.dtype == np.int8


def test_track_ids_unique_and_increasing() -> None:
    def centres(t: float) -> np.ndarray:
        # A static obstacle ahead, a second one appearing on the +45 degree axis after 1 s.
        far = np.array([20.0, 20.0]) if t < 1.0 else np.array([0.95, 0.95])
        return np.array([[[2.0, 0.0], far]])

    for method in METHODS:
        tracks, _ = run(method, centres, 100)
        ids = tracks.track_id[0, tracks.valid[0]]
        assert sorted(ids.tolist()) == [0, 1]
        j_first = nearest(tracks, 0, [2.0, 0.0])
        assert tracks.track_id[0, j_first] == 0


def test_two_point_covariance_nan_kalman_finite() -> None:
    centre = np.array([[[2.0, 0.0]]])
    tp, _ = run("two_point", lambda t: centre, 30)
    kf, _ = run("kalman", lambda t: centre, 30)
    assert np.isnan(tp.covariance[tp.valid]).all()
    assert np.isfinite(kf.covariance[kf.valid]).all()


@pytest.mark.parametrize("method", METHODS)
def test_tracks_hands_out_the_latest_states_table_again(method: str) -> None:
    tracker = make_tracker(PerceptionConfig(method=method))
    s0 = tracker.init(1)
    ranges = synthetic_ranges(np.zeros((1, 3)), np.array([[[2.0, 0.0]]]))
    s1 = update(tracker, s0, 0.0, ranges, np.ones(6, bool), np.zeros((1, 3)), np.array([[1.0, 0]]))
    table = tracker.tracks(s1)
    assert tracker.tracks(s1) is table  # the latest state read: its table again
    assert tracker.tracks(s0) is not table
    again = tracker.tracks(s1)  # read after another state: built anew, with the same values
    assert again is not table
    for field in ("track_id", "position_m", "velocity_m_s", "covariance", "direction"):
        np.testing.assert_array_equal(getattr(again, field), getattr(table, field))
