"""Tests of the Kalman tracker's state and table: lazy prediction, views, the direction rule."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.perception import (
    KalmanOptions,
    PerceptionConfig,
    make_tracker,
)
from mecanav.perception.base import crossing_direction
from mecanav.perception.kalman import predict
from mecanav.perception.kalman.correction import correct_scalar

from .synthetic import (
    DT,
    synthetic_ranges,
    update,
)


def _lazy_state(packed: bool = True):
    """A Kalman state with two tracks, 0.04 s after its latest readings (by the packed tick,
    or by the kernels stage by stage).

    The discs move along +x at 0.2 m/s, along the forward axis and across the +45 degree one;
    the path runs along -y, so both cross it right to left (direction +1).
    """
    tracker = make_tracker(PerceptionConfig())
    if not packed:
        tracker.packed_max_worlds = 0
    state = tracker.init(2)
    centres = np.array([[[1.2, 0.0]], [[1.0, 1.0]]])
    path = np.tile([0.0, -1.0], (2, 1))
    for k in range(93):
        t = k * DT
        fire = k % 3 == 0
        c = centres + np.array([0.2 * t, 0.0])
        r = synthetic_ranges(np.zeros((2, 3)), c) if fire else np.full((2, 6), np.nan)
        state = update(tracker, state, t, r, np.full(6, fire), np.zeros((2, 3)), path)
    return tracker, state


@pytest.mark.parametrize("packed", [False, True])
def test_kalman_tracks_are_views_or_predictions(packed: bool) -> None:
    tracker, lazy = _lazy_state(packed)
    assert lazy.t_s - lazy.t_pred_s == pytest.approx(0.04)
    tracks = tracker.tracks(lazy)
    assert np.shares_memory(tracks.track_id, lazy.track_id)
    # (the packed tick's table is in its own segments of the state's blocks)
    assert np.shares_memory(tracks.velocity_m_s, lazy.x) != packed
    for name in ("track_id", "position_m", "velocity_m_s", "covariance", "direction"):
        assert not getattr(tracks, name).flags.writeable
    # Predicted as by predict() on the valid tracks; NaN elsewhere.
    valid = lazy.track_id >= 0
    x, P = lazy.x[valid].copy(), lazy.P[valid].copy()
    predict(x, P, 0.04, KalmanOptions().process_noise_m2_s3)
    np.testing.assert_allclose(tracks.position_m[valid], x[:, :2], atol=1e-12)
    np.testing.assert_allclose(tracks.covariance[valid], P, atol=1e-12)
    assert np.isnan(tracks.covariance[~valid]).all()
    assert np.isnan(tracks.position_m[~valid]).all()
    # Where the prediction is current the table shares the state's arrays.
    current = update(
        tracker,
        lazy, lazy.t_s + 0.02, np.full((2, 6), np.nan), np.ones(6, bool), np.zeros((2, 3)),
        lazy.path_dir,
    )  # fmt: skip
    assert current.t_pred_s == current.t_s
    assert np.shares_memory(tracker.tracks(current).covariance, current.P) != packed
    np.testing.assert_array_equal(tracker.tracks(current).covariance, current.P)


def test_kalman_direction_rule_matches_crossing_direction() -> None:
    tracker, lazy = _lazy_state()
    tracks = tracker.tracks(lazy)
    expected = crossing_direction(
        np.nan_to_num(tracks.velocity_m_s),
        lazy.path_dir,
        PerceptionConfig().min_speed_m_s,
        np.nan_to_num(tracks.covariance[..., 2:, 2:]),
        KalmanOptions().direction_sigma,
    )
    np.testing.assert_array_equal(tracks.direction, expected)
    assert np.all(tracks.direction[lazy.track_id >= 0] == 1)


def test_correct_scalar_leaves_a_single_covariance_unchanged() -> None:
    """One track (k = 1) is corrected into a copy, as k > 1 are: P itself stays as it was."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(1, 4, 4))
    P = a @ np.swapaxes(a, 1, 2) + np.eye(4)
    x, before = rng.normal(size=(1, 4)), P.copy()
    _, P_new = correct_scalar(x, P, np.array([[0.6, 0.8]]), np.array([0.1]), np.array([0.01]))
    assert np.array_equal(P, before)
    assert not np.allclose(P_new, before)
