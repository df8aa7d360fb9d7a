"""Tests of the obstacle trackers, the detection geometry and the odometry.

Sonar readings are synthesized here from true obstacle positions with a brute-force cone
model (points sampled on the obstacle discs), independent of the sonar simulator and of the
trackers' own cone geometry.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pytest

from mecanav.model.kinematics import inverse_kinematics
from mecanav.model.params import RobotParams
from mecanav.perception import (
    PerceptionConfig,
    Tracker,
    Tracks,
    available_trackers,
    make_tracker,
)
from mecanav.perception.base import crossing_direction
from mecanav.perception.geometry import (
    cone_bearing_std,
    cone_range,
    detection_centres,
    detection_covariance,
    sensor_frames,
)
from mecanav.perception.odometry import encoder_noise, odometry_step

METHODS = ("kalman", "two_point")
FOV = math.radians(15.0)
R_OB = 0.15
DT = 0.02


@dataclass(frozen=True)
class Layout:
    """The paper's six sensors (mount, pointing) in radians, on a 0.25 m body radius."""

    mount_angle_rad: tuple[float, ...] = tuple(math.radians(a) for a in (10, -10, 45, -45, 90, -90))
    pointing_angle_rad: tuple[float, ...] = tuple(math.radians(a) for a in (0, 0, 45, -45, 90, -90))
    mount_radius_m: float = 0.25


LAYOUT = Layout()


def sensor_world_poses(pose: np.ndarray) -> np.ndarray:
    """(N, S, 3) sensor (x, y, heading), written out directly for the tests."""
    th = pose[:, 2:3]
    mount = th + np.asarray(LAYOUT.mount_angle_rad)
    x = pose[:, 0:1] + LAYOUT.mount_radius_m * np.cos(mount)
    y = pose[:, 1:2] + LAYOUT.mount_radius_m * np.sin(mount)
    return np.stack([x, y, th + np.asarray(LAYOUT.pointing_angle_rad)], axis=-1)


_ANGLES = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
_DISC = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=-1)
"""Unit-circle samples: the nearest point of a disc to an outside apex is on its boundary."""


def synthetic_ranges(pose: np.ndarray, centres: np.ndarray, noise: float = 0.0, rng=None):
    """(N, S) ranges: nearest sampled point of any disc (radius R_OB) inside each cone."""
    sp = sensor_world_poses(pose)
    pts = centres[:, :, None, :] + R_OB * _DISC[None, None]  # (N, K, M, 2)
    rel = pts[:, None] - sp[:, :, None, None, :2]  # (N, S, K, M, 2)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    bearing = np.arctan2(rel[..., 1], rel[..., 0]) - sp[:, :, None, None, 2]
    bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
    dist = np.where(np.abs(bearing) <= FOV / 2, dist, np.inf)
    r = dist.min(axis=(2, 3))
    if noise > 0:
        r = r + noise * rng.standard_normal(r.shape)
    return np.where(np.isfinite(r) & (r <= 4.0), r, np.nan)


def run(
    method: str,
    centres_fn,
    n_ticks: int,
    pose_fn=None,
    path_dir=None,
    cfg: PerceptionConfig | None = None,
    noise: float = 0.003,
    seed: int = 0,
) -> tuple[Tracks, list[Tracks]]:
    """Feed synthetic readings of all six sensors every 3rd tick; return the final tracks."""
    first = centres_fn(0.0)
    n = first.shape[0]
    pose_fn = pose_fn or (lambda t: np.zeros((n, 3)))
    path_dir = np.tile([1.0, 0.0], (n, 1)) if path_dir is None else path_dir
    cfg = PerceptionConfig(method=method) if cfg is None else cfg
    tracker = make_tracker(method, cfg, LAYOUT)
    state = tracker.init(n)
    rng = np.random.default_rng(seed)
    history = []
    for k in range(n_ticks):
        t = k * DT
        fire = k % 3 == 0
        pose = pose_fn(t)
        ranges = (
            synthetic_ranges(pose, centres_fn(t), noise, rng) if fire else np.full((n, 6), np.nan)
        )
        state = tracker.update(state, t, ranges, np.full(6, fire), pose, path_dir)
        history.append(tracker.tracks(state))
    return history[-1], history


def nearest(tracks: Tracks, world: int, point) -> int:
    """Slot of the valid track of ``world`` nearest ``point``."""
    gap = np.linalg.norm(tracks.position_m[world] - np.asarray(point), axis=-1)
    return int(np.nanargmin(np.where(tracks.valid[world], gap, np.inf)))


# --- detection geometry -----------------------------------------------------------------


def test_detection_centre_on_axis_for_each_sensor() -> None:
    rng = np.random.default_rng(1)
    pose = np.column_stack([rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5)])
    ranges = rng.uniform(0.1, 3.5, (5, 6))
    centres = detection_centres(ranges, pose, LAYOUT, R_OB)
    sp = sensor_world_poses(pose)
    axis = np.stack([np.cos(sp[..., 2]), np.sin(sp[..., 2])], axis=-1)
    rel = centres - sp[..., :2]
    along = np.sum(rel * axis, axis=-1)
    across = rel[..., 0] * axis[..., 1] - rel[..., 1] * axis[..., 0]
    np.testing.assert_allclose(along, ranges + R_OB, atol=1e-12)
    np.testing.assert_allclose(across, 0.0, atol=1e-12)


def test_detection_covariance_thin_along_wide_across() -> None:
    rng = np.random.default_rng(2)
    pose = rng.normal(size=(4, 3))
    ranges = rng.uniform(0.5, 3.0, (4, 6))
    sigma_r, sigma_b = 0.01, cone_bearing_std(FOV)
    cov = detection_covariance(ranges, pose, LAYOUT, R_OB, sigma_r, sigma_b)
    sp = sensor_world_poses(pose)
    u = np.stack([np.cos(sp[..., 2]), np.sin(sp[..., 2])], axis=-1)
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    along = np.einsum("nsi,nsij,nsj->ns", u, cov, u)
    across = np.einsum("nsi,nsij,nsj->ns", n, cov, n)
    cross = np.einsum("nsi,nsij,nsj->ns", u, cov, n)
    np.testing.assert_allclose(along, sigma_r**2, rtol=1e-10)
    np.testing.assert_allclose(across, ((ranges + R_OB) * sigma_b) ** 2, rtol=1e-10)
    np.testing.assert_allclose(cross, 0.0, atol=1e-14)
    assert sigma_b == pytest.approx(FOV / 2 / math.sqrt(3))


def test_detection_nan_without_echo() -> None:
    ranges = np.full((2, 6), np.nan)
    ranges[0, 1] = 1.0
    centres = detection_centres(ranges, np.zeros((2, 3)), LAYOUT, R_OB)
    assert np.isfinite(centres[0, 1]).all()
    assert np.isnan(centres[1]).all()


def test_sensor_frames_match_direct_poses() -> None:
    pose = np.random.default_rng(3).normal(size=(7, 3)) * 2
    xy, axis = sensor_frames(LAYOUT, pose)
    sp = sensor_world_poses(pose)
    np.testing.assert_allclose(xy, sp[..., :2], atol=1e-12)
    np.testing.assert_allclose(axis[..., 0], np.cos(sp[..., 2]), atol=1e-12)
    np.testing.assert_allclose(axis[..., 1], np.sin(sp[..., 2]), atol=1e-12)


def test_sensor_frames_match_sonar_module() -> None:
    sonar = pytest.importorskip("mecanav.sensing.sonar")
    pose = np.random.default_rng(4).normal(size=(5, 3))
    layout = sonar.SonarLayout.paper()
    xy, axis = sensor_frames(layout, pose)
    sp = sonar.sensor_poses(layout, pose)
    np.testing.assert_allclose(xy, sp[..., :2], atol=1e-12)
    np.testing.assert_allclose(np.arctan2(axis[..., 1], axis[..., 0]), sp[..., 2], atol=1e-12)


def test_cone_range_matches_brute_force() -> None:
    rng = np.random.default_rng(5)
    pose = np.zeros((400, 3))
    centres = np.column_stack([rng.uniform(0.5, 3.0, 400), rng.uniform(-0.6, 0.6, 400)])
    brute = synthetic_ranges(pose, centres[:, None, :])
    sp = sensor_world_poses(pose)
    for s in range(2):
        h, _ = cone_range(sp[:, s], centres, R_OB, FOV)
        both = np.isfinite(h) & np.isfinite(brute[:, s])
        assert np.mean(np.isfinite(h) == np.isfinite(brute[:, s])) > 0.99
        np.testing.assert_allclose(h[both], brute[both, s], atol=2e-3)


# --- trackers ----------------------------------------------------------------------------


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
    cfg = PerceptionConfig(method=method, track_timeout_s=0.5)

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
        tracker = make_tracker(method, PerceptionConfig(method=method), LAYOUT)
        n = sel.stop - sel.start
        state = tracker.init(n)
        for k in range(120):
            t = k * DT
            fire = k % 3 == 0
            pose = np.zeros((n, 3))
            r = synthetic_ranges(pose, centres(t)[sel]) + noise[k, sel]
            r = r if fire else np.full((n, 6), np.nan)
            state = tracker.update(state, t, r, np.full(6, fire), pose, np.tile([1.0, 0.0], (n, 1)))
        outs.append(tracker.tracks(state))
    full, alone = outs
    for field in ("track_id", "position_m", "velocity_m_s", "covariance", "direction"):
        np.testing.assert_array_equal(getattr(full, field)[1], getattr(alone, field)[0])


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


def test_two_point_covariance_nan_kalman_finite() -> None:
    centre = np.array([[[2.0, 0.0]]])
    tp, _ = run("two_point", lambda t: centre, 30)
    kf, _ = run("kalman", lambda t: centre, 30)
    assert np.isnan(tp.covariance[tp.valid]).all()
    assert np.isfinite(kf.covariance[kf.valid]).all()


@pytest.mark.parametrize("method", METHODS)
def test_update_is_pure(method: str) -> None:
    tracker = make_tracker(method, PerceptionConfig(method=method), LAYOUT)
    state = tracker.init(1)
    ranges = synthetic_ranges(np.zeros((1, 3)), np.array([[[2.0, 0.0]]]))
    s1 = tracker.update(
        state, 0.0, ranges, np.ones(6, bool), np.zeros((1, 3)), np.array([[1.0, 0]])
    )
    before = {k: np.array(v, copy=True) for k, v in vars(s1).items() if isinstance(v, np.ndarray)}
    tracker.update(s1, 0.06, ranges, np.ones(6, bool), np.zeros((1, 3)), np.array([[1.0, 0]]))
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(s1, k), v)


def test_crossing_direction_rule() -> None:
    v = np.array([[[0.0, 0.3], [0.0, -0.3], [0.02, 0.02], [0.3, 0.0]]])
    d = crossing_direction(v, np.array([[1.0, 0.0]]), 0.05)
    np.testing.assert_array_equal(d, [[1, -1, 0, 0]])


def test_unknown_method_lists_available() -> None:
    assert set(METHODS) <= set(available_trackers())
    with pytest.raises(ValueError, match="kalman"):
        make_tracker("nope", PerceptionConfig(), LAYOUT)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("pose_source", "gps"),
        ("max_tracks", 0),
        ("obstacle_radius_m", -1.0),
        ("measurement_model", "beam"),
        ("miss_prob", 1.0),
        ("track_timeout_s", 0.0),
    ],
)
def test_config_validation(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        PerceptionConfig(**{field: value})


# --- odometry ----------------------------------------------------------------------------


def arc_pose(pose0: np.ndarray, twist: np.ndarray, t: float) -> np.ndarray:
    """Exact pose after a constant body twist (vx, vy, omega) for time t."""
    x0, y0, th0 = pose0
    vx, vy, om = twist
    if abs(om) < 1e-12:
        c, s = math.cos(th0), math.sin(th0)
        return np.array([x0 + (c * vx - s * vy) * t, y0 + (s * vx + c * vy) * t, th0])
    th = th0 + om * t
    ds, dc = math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)
    x = x0 + (vx * ds + vy * dc) / om
    y = y0 + (-vx * dc + vy * ds) / om
    return np.array([x, y, (th + math.pi) % (2 * math.pi) - math.pi])


@pytest.mark.parametrize(
    "twist", [(0.3, 0.0, 0.0), (0.2, -0.1, 0.5), (0.0, 0.25, -1.2), (0.1, 0.1, 1e-9)]
)
def test_odometry_exact_arc(twist: tuple[float, float, float]) -> None:
    params = RobotParams()
    pose0 = np.array([0.5, -1.0, 2.9])
    speeds = inverse_kinematics(np.array([twist]), params)
    pose = pose0[None, :].copy()
    for _ in range(500):
        pose = odometry_step(pose, speeds, DT, params)
    truth = arc_pose(pose0, np.array(twist), 500 * DT)
    np.testing.assert_allclose(pose[0, :2], truth[:2], atol=1e-9)
    dth = (pose[0, 2] - truth[2] + math.pi) % (2 * math.pi) - math.pi
    assert abs(dth) < 1e-9


def test_odometry_with_noise_drifts_and_is_batch_independent() -> None:
    params = RobotParams()
    twist = np.array([[0.28, 0.0, 0.2]])
    speeds = np.repeat(inverse_kinematics(twist, params), 3, axis=0)
    seeds = np.array([1, 2, 3])
    est, exact = np.zeros((3, 3)), np.zeros((3, 3))
    for k in range(1000):
        measured = encoder_noise(speeds, 0.5, seeds, k)
        np.testing.assert_array_equal(measured[1:2], encoder_noise(speeds[1:2], 0.5, seeds[1:2], k))
        est = odometry_step(est, measured, DT, params)
        exact = odometry_step(exact, speeds, DT, params)
    drift = np.hypot(est[:, 0] - exact[:, 0], est[:, 1] - exact[:, 1])
    assert np.all(drift > 1e-3)
    assert len(set(np.round(drift, 9).tolist())) == 3
    np.testing.assert_array_equal(encoder_noise(speeds, 0.0, seeds, 0), speeds)


def test_trackers_follow_protocol_and_start_empty() -> None:
    for method in METHODS:
        tracker = make_tracker(method, PerceptionConfig(method=method), LAYOUT)
        assert isinstance(tracker, Tracker)
        tracks = tracker.tracks(tracker.init(4))
        assert tracks.track_id.shape == (4, 8)
        assert not tracks.valid.any()
        assert tracks.covariance.shape == (4, 8, 4, 4)
        assert tracks.direction.dtype == np.int8


def test_kalman_centre_model_tracks_static_obstacle() -> None:
    cfg = PerceptionConfig(measurement_model="centre")
    centre = np.array([[[2.0, 0.05]]])
    tracks, _ = run("kalman", lambda t: centre, 90, cfg=cfg)
    j = nearest(tracks, 0, centre[0, 0])
    assert tracks.valid[0].sum() == 1
    assert abs(tracks.position_m[0, j, 0] - 2.0) < 0.05
    assert tracks.speed_m_s[0, j] < 0.05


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
