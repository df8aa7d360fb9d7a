"""Tests of the Kalman tracker's association gate: the locus offset and what passes it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mecanav.perception import PerceptionConfig, make_tracker, perception_config
from mecanav.perception.geometry import range_locus_distance
from mecanav.perception.kalman.association import locus_offset
from mecanav.perception.kalman.compiled.algebra import locus_offset as locus_offset_one
from mecanav.perception.kalman.compiled.constants import kalman_constants
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.sensing.sonar import SonarConfig

from .synthetic import R_OB, sensor_world_poses, synthetic_ranges, update
from .test_kalman_compiled import _compare

FOV = math.radians(15.0)


def _points(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (along, across) [m] around a cone's apex and ranges r [m], half of them off
    its sides (past the ends of the locus' arcs)."""
    rng = np.random.default_rng(3)
    along = rng.uniform(-0.5, 3.0, n)
    across = rng.uniform(-1.5, 1.5, n)
    return along, across, rng.uniform(0.05, 2.5, n)


def test_locus_offset_points_from_the_nearest_locus_point() -> None:
    """The distance is range_locus_distance's; a step of that length along the direction (one
    way or the other: its sign does not enter the gate) lands on the locus; within an arc's
    span the direction is the locus' normal."""
    along, across, r = _points(4000)
    dist, u_a, u_c = locus_offset(along, across, r, R_OB, FOV)
    ref, n_a, n_c = range_locus_distance(along, across, r, R_OB, FOV)
    np.testing.assert_array_equal(dist, ref)
    np.testing.assert_allclose(u_a * u_a + u_c * u_c, 1.0, atol=1e-12)
    back, _, _ = range_locus_distance(along - dist * u_a, across - dist * u_c, r, R_OB, FOV)
    ahead, _, _ = range_locus_distance(along + dist * u_a, across + dist * u_c, r, R_OB, FOV)
    assert np.max(np.minimum(back, ahead)) < 1e-9
    same = np.abs(u_a * n_a + u_c * n_c) > 1.0 - 1e-12
    off = ~same
    assert 0.2 < off.mean() < 0.8  # both kinds of nearest point are exercised
    # Where they differ, the normal would have measured the offset across its direction.
    assert np.min(np.abs(u_a * n_c - u_c * n_a)[off]) > 1e-9


def test_compiled_locus_offset_equals_numpy() -> None:
    """The compiled one-point form gives the numpy reference's values within 1e-12."""
    along, across, r = _points(2000)
    k = kalman_constants(KalmanOptions(), 0.05)
    dist, u_a, u_c = locus_offset(along, across, r, R_OB, FOV)
    one = np.array([locus_offset_one(a, c, q, k) for a, c, q in zip(along, across, r, strict=True)])
    np.testing.assert_allclose(one, np.stack([dist, u_a, u_c], axis=1), rtol=0, atol=1e-12)


def _wide_track(state, centre: np.ndarray):
    """``state`` with one track at ``centre``, 0.2 m wide along x and 0.05 m along y."""
    P = np.diag([0.2**2, 0.05**2, 0.05**2, 0.05**2])
    x = np.full((1, 8, 4), np.nan)
    x[0, 0] = [centre[0], centre[1], 0.1, 0.0]
    cov = np.full((1, 8, 4, 4), np.nan)
    cov[0, 0] = P
    return replace(
        state,
        t_s=0.0,
        t_pred_s=0.0,
        compact=None,
        track_id=np.array([[0] + [-1] * 7]),
        x=x,
        P=cov,
        birth_s=np.array([[0.0] + [np.nan] * 7]),
        last_seen_s=np.array([[0.0] + [np.nan] * 7]),
        n_readings=np.array([[40] + [0] * 7]),
        next_id=np.array([1]),
    )


@pytest.mark.parametrize("compiled", [True, False])
def test_kalman_far_echo_past_the_cone_side_starts_its_own_track(compiled: bool) -> None:
    """With ``gate_along_offset`` a farther disc's echo does not drag a track that has just
    slid off the cone's side.

    Sensor 6 (pointing right, -y) has a tracked disc 0.82 m out along its axis and 0.40 m
    behind it (off the cone's side), the track wide along x (across the beam), narrow along
    y. A second disc stands on the axis 1.47 m out, and the sensor echoes it at about
    1.32 m. The nearest point of that range's locus is the end of the rear edge arc, 0.48 m
    from the track almost along the beam, where the track is narrow; along the locus' normal
    there (across the beam) it is wide. The default gate, with that normal, passes the echo
    and the track takes it (benchmark seed 100, circle_crossing episode 49: pulled 0.8 m, to
    2.2 m/s). Measured along the offset the echo fails the gate: it starts a track on the
    far disc, and the near track only takes the sensor's silence.
    """
    pose, path = np.zeros((1, 3)), np.array([[1.0, 0.0]])
    sensor = sensor_world_poses(pose)[0, 5]
    axis = np.array([math.cos(sensor[2]), math.sin(sensor[2])])
    left = np.array([-axis[1], axis[0]])
    near = sensor[:2] + 0.82 * axis - 0.40 * left
    far = sensor[:2] + (1.32 + R_OB) * axis
    ranges = synthetic_ranges(pose, far[None, None])
    fired = np.zeros(6, bool)
    fired[5] = True
    assert np.isfinite(ranges[0, 5])
    ranges[0, ~fired] = np.nan
    # The default gate: the locus' normal at the arc's end, with the track's variance along it.
    rel = near - sensor[:2]
    dist, n_a, n_c = range_locus_distance(
        np.array([rel @ axis]), np.array([rel @ left]), ranges[0, 5:6], R_OB, FOV
    )
    normal = n_a[0] * axis + n_c[0] * left
    var_n = normal @ np.diag([0.2**2, 0.05**2]) @ normal
    assert dist[0] ** 2 / var_n < KalmanOptions().gate_chi2
    moves = []
    for offset in (False, True):
        config = PerceptionConfig(options={"gate_along_offset": offset})
        tracker = make_tracker(config).with_kernels(compiled)
        state = _wide_track(tracker.init(1), near)
        before = tracker.tracks(state)
        state = update(tracker, state, 0.06, ranges, fired, pose, path)
        tracks = tracker.tracks(state)
        ids = tracks.track_id[0][tracks.valid[0]].tolist()
        assert ids == ([0, 1] if offset else [0])
        predicted = before.position_m[0, 0] + 0.06 * before.velocity_m_s[0, 0]
        moves.append(tracks.position_m[0, 0] - predicted)
        if offset:
            assert tracks.last_seen_s[0, 0] == 0.0
            born = int(np.flatnonzero(tracks.track_id[0] == 1)[0])
            assert np.linalg.norm(tracks.position_m[0, born] - far) < 0.15
        else:
            assert tracks.last_seen_s[0, 0] == pytest.approx(0.06)
    # Taken, the echo pulls the track along the beam toward the far locus; not taken, the
    # sensor's silence short of 1.32 m only pushes it further off the cone's side.
    assert moves[0] @ axis > 0.1
    assert abs(moves[1] @ axis) < 0.01
    assert moves[1] @ left < 0.0


def test_compiled_offset_gate_equals_numpy() -> None:
    """With ``gate_along_offset`` both paths give the same tables."""
    config = perception_config(gate_along_offset=True)
    assert _compare(config, SonarConfig(), n=6, ticks=90) > 50
