"""Tests of the Kalman tracker's estimates: crossings through the cones, close passes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mecanav.perception import (
    PerceptionConfig,
    perception_config,
)

from .synthetic import (
    DT,
    R_OB,
    nearest,
    run,
    sensor_world_poses,
)


def test_lateral_crossing_direction_kalman() -> None:
    """A crossing in front of the robot, perpendicular to its +x path, through the cones.

    The centre moves across the beams, so a range alone does not place it; the cone model's
    edges and the silence of the other forward sensor do (the "kalman" default).
    """
    for sign in (1, -1):

        def centres(t: float, sign: int = sign) -> np.ndarray:
            return np.array([[[1.5, -sign * (0.6 - 0.3 * t)]]])

        tracks, _ = run("kalman", centres, 200, noise=0.002)
        j = nearest(tracks, 0, centres(199 * DT)[0, 0])
        assert tracks.direction[0, j] == sign
        assert abs(tracks.velocity_m_s[0, j, 1] - sign * 0.3) < 0.1


def test_kalman_covariance_shrinks_with_readings() -> None:
    centre = np.array([[[2.0, 0.1]]])
    _, history = run("kalman", lambda t: centre, 60)
    traces = []
    for k in range(0, 60, 3):
        tr = history[k]
        j = nearest(tr, 0, centre[0, 0])
        traces.append(np.trace(tr.covariance[0, j]))
    assert traces[-1] < 0.2 * traces[0]
    assert all(b <= a * 1.001 for a, b in itertools.pairwise(traces))


def test_kalman_centre_model_tracks_static_obstacle() -> None:
    cfg = perception_config(measurement_model="centre")
    centre = np.array([[[2.0, 0.05]]])
    tracks, _ = run("kalman", lambda t: centre, 90, cfg=cfg)
    j = nearest(tracks, 0, centre[0, 0])
    assert tracks.valid[0].sum() == 1
    assert abs(tracks.position_m[0, j, 0] - 2.0) < 0.05
    assert tracks.speed_m_s[0, j] < 0.05


def _close_pass(method: str, side: int, extent: str = "fixed") -> dict[str, np.ndarray]:
    """A disc crossing close in front of a robot that drives on and slides sideways.

    The robot drives along +x at 0.28 m/s and slides at 0.2 m/s toward the side the disc comes
    from (behind it, as the avoidance would); the disc (v = 0.15 m/s, from the right for
    side = +1) crosses x = 1.6 m 1.5 s before the robot would have. On that near-constant
    bearing it stays between the forward and the ±45 degree cones until it is close: it is
    first seen about 1 m from the sensors and passes 0.46 m from the nearest one, seen by
    several sensors near cone edges while the robot moves sideways.
    """
    v_ob, v_rob, x_ob, lead = 0.15, 0.28, 1.6, 1.5
    y0 = -side * v_ob * (x_ob / v_rob - lead)

    def centres(t: float) -> np.ndarray:
        return np.array([[[x_ob, y0 + side * v_ob * t]]])

    def pose(t: float) -> np.ndarray:
        return np.array([[v_rob * t, -side * 0.2 * t, 0.0]])

    cfg = PerceptionConfig(method=method, options={"extent": extent})
    _, history = run(method, centres, 330, pose_fn=pose, cfg=cfg)
    out: dict[str, list] = {k: [] for k in ("gap", "err", "vy", "dir", "n")}
    for k, tracks in enumerate(history):
        t = k * DT
        truth = centres(t)[0, 0]
        sensors = sensor_world_poses(pose(t))[0, :, :2]
        out["gap"].append(np.min(np.linalg.norm(sensors - truth, axis=1)) - R_OB)
        if tracks.valid[0].any():
            j = nearest(tracks, 0, truth)
            out["err"].append(np.linalg.norm(tracks.position_m[0, j] - truth))
            out["vy"].append(tracks.velocity_m_s[0, j, 1])
            out["dir"].append(tracks.direction[0, j])
            out["n"].append(tracks.n_readings[0, j])
        else:
            out["err"].append(np.inf)
            out["vy"].append(np.nan)
            out["dir"].append(0)
            out["n"].append(0)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("side", [1, -1])
def test_kalman_close_pass_track_stays_on_the_disc(side: int) -> None:
    """Close to the robot the filter's track keeps to the disc and its crossing direction is
    right (the filter's own table: ``extent = "fixed"``)."""
    o = _close_pass("kalman", side)
    assert 0.3 < o["gap"].min() < 0.6
    near = (o["gap"] < 0.6) & (o["n"] >= 5)
    assert near.sum() >= 60
    assert np.all(o["err"][near] < 0.1)
    assert np.all(np.sign(o["vy"][near]) == side)
    assert not np.any(o["dir"][near] == -side)
    assert np.mean(o["dir"][near] == side) > 0.8


def test_kalman_close_pass_table_with_the_size_fit_stays_on_the_disc() -> None:
    """The default table (``extent = "estimated"``) on the same close pass: the echo points
    the crossing disc left over the last second fit a standing circle for a few ticks, but the
    moving-circle fit of the same echoes moves, and withdraws that hold (without it the table
    reported the disc standing 0.16 m from where it is)."""
    o = _close_pass("kalman", 1, extent="estimated")
    near = (o["gap"] < 0.6) & (o["n"] >= 5)
    assert near.sum() >= 60
    assert np.all(o["err"][near] < 0.1)
    assert np.all(np.sign(o["vy"][near]) == 1)
