"""Tests of the Kalman track lifecycle: re-acquisition of a coasting track, silences."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mecanav.perception import (
    PerceptionConfig,
    make_tracker,
)

from .synthetic import (
    DT,
    R_OB,
    nearest,
    sensor_world_poses,
    synthetic_ranges,
    update,
)


def test_kalman_coasting_track_is_reacquired_by_echoes_of_its_obstacle() -> None:
    """A track that coasted off its obstacle is corrected by the obstacle's echoes.

    The obstacle stands 2 m ahead, 0.38 m to the right: sensor 2 sees it at its cone's edge,
    sensor 1 does not, which pins it down. A confident track of it is planted 0.3 m farther
    right with a velocity carrying it away, and the sensors fire only from 0.5 s on. The
    echoes fail that track's gate but lie within birth_radius_m of it, and it has not been
    seen for longer than crowd_stale_s: the echoes re-acquire it, and it ends on the
    obstacle, slow, as the same track.
    """
    tracker = make_tracker(PerceptionConfig())
    state = tracker.init(1)
    P = np.diag([0.03**2, 0.03**2, 0.05**2, 0.05**2])
    planted = dict(
        track_id=np.array([[0, -1, -1, -1, -1, -1, -1, -1]]),
        x=np.concatenate([[[[2.0, -0.68, 0.0, -0.2]]], np.full((1, 7, 4), np.nan)], axis=1),
        P=np.concatenate([P[None, None], np.full((1, 7, 4, 4), np.nan)], axis=1),
        birth_s=np.array([[0.0] + [np.nan] * 7]),
        last_seen_s=np.array([[0.0] + [np.nan] * 7]),
        n_readings=np.array([[50, 0, 0, 0, 0, 0, 0, 0]]),
        next_id=np.array([1]),
    )
    state = replace(state, t_s=0.0, t_pred_s=0.0, compact=None, **planted)
    centre = np.array([[[2.0, -0.38]]])
    seen = np.isfinite(synthetic_ranges(np.zeros((1, 3)), centre)[0])
    np.testing.assert_array_equal(seen, [False, True, False, False, False, False])
    for k in range(1, 90):
        t = k * DT
        fire = k % 3 == 0 and t >= 0.5
        r = synthetic_ranges(np.zeros((1, 3)), centre) if fire else np.full((1, 6), np.nan)
        state = update(
            tracker, state, t, r, np.full(6, fire), np.zeros((1, 3)), np.array([[1.0, 0]])
        )
    tracks = tracker.tracks(state)
    assert tracks.valid[0].sum() == 1
    j = nearest(tracks, 0, centre[0, 0])
    assert tracks.track_id[0, j] == 0
    assert np.linalg.norm(tracks.position_m[0, j] - centre[0, 0]) < 0.05
    assert tracks.speed_m_s[0, j] < 0.1
    assert tracks.last_seen_s[0, j] == pytest.approx(87 * DT)


def test_kalman_silence_below_range_min_says_nothing() -> None:
    """A disc nearer to a sensor than range_min_m gives no echo, and no push out of that cone."""
    cfg = PerceptionConfig()
    tracker = make_tracker(cfg)
    state = tracker.init(1)
    sp = sensor_world_poses(np.zeros((1, 3)))[0]
    # A tracked disc 1 cm in front of sensor 1, on its axis.
    centre = sp[0, :2] + (R_OB + 0.01) * np.array([1.0, 0.0])
    P = np.diag([0.02**2, 0.02**2, 0.05**2, 0.05**2])
    state = replace(
        state,
        t_s=0.0,
        t_pred_s=0.0,
        compact=None,
        track_id=np.array([[0] + [-1] * 7]),
        x=np.concatenate([[[[*centre, 0.0, 0.0]]], np.full((1, 7, 4), np.nan)], axis=1),
        P=np.concatenate([P[None, None], np.full((1, 7, 4, 4), np.nan)], axis=1),
        birth_s=np.array([[0.0] + [np.nan] * 7]),
        last_seen_s=np.array([[0.0] + [np.nan] * 7]),
        n_readings=np.array([[10] + [0] * 7]),
        next_id=np.array([1]),
    )
    fired = np.zeros(6, bool)
    fired[0] = True  # sensor 1 alone fires, and hears nothing
    state = update(
        tracker, state, 0.06, np.full((1, 6), np.nan), fired, np.zeros((1, 3)), np.array([[1.0, 0]])
    )
    moved = tracker.tracks(state).position_m[0, 0] - centre
    assert np.hypot(*moved) < 1e-9


def _two_tracks(state, behind_velocity_m_s: float):
    """``state`` with two confident tracks 0.16 m apart 1 m ahead: track 0 on a disc crossing
    to the left at 0.2 m/s, track 1 just behind it, crossing at ``behind_velocity_m_s``."""
    P = np.diag([0.02**2, 0.02**2, 0.03**2, 0.03**2])
    x = np.full((1, 8, 4), np.nan)
    x[0, 0] = [1.2, 0.0, 0.0, 0.2]
    x[0, 1] = [1.35, 0.05, 0.0, behind_velocity_m_s]
    cov = np.full((1, 8, 4, 4), np.nan)
    cov[0, :2] = P
    return replace(
        state,
        t_s=0.0,
        t_pred_s=0.0,
        compact=None,
        track_id=np.array([[0, 1] + [-1] * 6]),
        x=x,
        P=cov,
        birth_s=np.array([[0.0, 0.0] + [np.nan] * 6]),
        last_seen_s=np.array([[0.0, 0.0] + [np.nan] * 6]),
        n_readings=np.array([[40, 40] + [0] * 6]),
        next_id=np.array([2]),
    )


@pytest.mark.parametrize("compiled", [True, False])
def test_kalman_track_behind_another_disc_is_not_merged_into_it(compiled: bool) -> None:
    """A disc shadowed by a nearer one keeps its track when their velocities differ.

    Two discs cross the path 1 m ahead, the far one 0.16 m behind the near one, in opposite
    directions; only the near one echoes in the forward cones. The echo updates the near
    disc's track, the far one coasts, and the two tracks lie closer than merge_radius_m.
    Their velocities differ by 0.4 m/s, 9 standard deviations of the difference: both tracks
    stay, the coasting one with its velocity. A duplicate of the near track (the same
    velocity) is still merged, and so is the far track when ``merge_velocity_chi2`` lets
    every close pair merge, as before that option.
    """
    fired = np.zeros(6, bool)
    fired[:2] = True  # the two forward sensors
    near = np.array([[[1.2, 0.006]]])
    pose, path = np.zeros((1, 3)), np.array([[1.0, 0.0]])
    kept = []
    for options, behind in (({}, -0.2), ({}, 0.2), ({"merge_velocity_chi2": 1e12}, -0.2)):
        tracker = make_tracker(PerceptionConfig(options=options)).with_kernels(compiled)
        state = _two_tracks(tracker.init(1), behind)
        state = update(tracker, state, 0.03, synthetic_ranges(pose, near), fired, pose, path)
        tracks = tracker.tracks(state)
        kept.append(sorted(tracks.track_id[0][tracks.valid[0]].tolist()))
        if kept[-1] == [0, 1]:
            np.testing.assert_allclose(tracks.velocity_m_s[0, 1], [0.0, behind], atol=1e-9)
            assert tracks.last_seen_s[0, 1] == 0.0
            assert tracks.last_seen_s[0, 0] == pytest.approx(0.03)
    assert kept == [[0, 1], [0], [0]]
