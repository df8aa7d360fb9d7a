"""Tests of the obstacle trackers, the detection geometry and the odometry.

Sonar readings are synthesized here from true obstacle positions with a brute-force cone
model (points sampled on the obstacle discs), independent of the sonar simulator and of the
trackers' own cone geometry.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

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
    LocusNodes,
    cone_bearing_std,
    cone_range,
    detection_centres,
    detection_covariance,
    range_locus,
    range_locus_distance,
    range_locus_length,
    range_locus_moments,
    sensor_frames,
)
from mecanav.perception.kalman import predict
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


def _dense_locus(ranges: np.ndarray, n: int = 20001) -> tuple[np.ndarray, np.ndarray]:
    """(points (k, n, 2), cos φ (k, n)) of each range's locus at n arc-length midpoints."""
    inside, edge = range_locus_length(ranges, R_OB, FOV)
    s = (inside + 2 * edge)[:, None] * (np.arange(n) + 0.5) / n
    along, across, _, _, cos_phi = range_locus(ranges, R_OB, FOV, s)
    return np.stack([along, across], axis=-1), cos_phi


def test_range_locus_points_echo_at_their_range() -> None:
    """Every locus point is a disc centre the cone model sees at exactly that range."""
    ranges = np.array([0.05, 0.3, 1.0, 2.5])
    pts, cos_phi = _dense_locus(ranges, 400)
    keep = cos_phi > 0.05  # the grazing ends, where the hit is numerically marginal
    h, _ = cone_range(np.zeros((*pts.shape[:2], 3)), pts, R_OB, FOV)
    np.testing.assert_allclose(h[keep], np.broadcast_to(ranges[:, None], h.shape)[keep], atol=1e-9)
    # The same through the sampled-disc cone model of this file, for sensor 1 (the locus moved
    # to its apex, which points along +x like the locus frame).
    apex = sensor_world_poses(np.zeros((1, 3)))[0, 0, :2]
    shifted = pts[1] + apex
    brute = synthetic_ranges(np.zeros((shifted.shape[0], 3)), shifted[:, None, :])[:, 0]
    ok = np.isfinite(brute) & keep[1]
    assert ok.mean() > 0.9
    np.testing.assert_allclose(brute[ok], 0.3, atol=3e-3)


def test_range_locus_distance_matches_brute_force() -> None:
    rng = np.random.default_rng(11)
    ranges = np.array([0.05, 0.3, 1.0, 2.5])
    dense, _ = _dense_locus(ranges, 4001)
    q = np.stack([rng.uniform(-1, 3, (4, 200)), rng.uniform(-1, 1, (4, 200))], axis=-1)
    r = np.broadcast_to(ranges[:, None], q.shape[:2])
    dist, n_a, n_c = range_locus_distance(q[..., 0], q[..., 1], r, R_OB, FOV)
    brute = np.min(np.linalg.norm(q[:, :, None] - dense[:, None], axis=-1), axis=2)
    # The sampled locus (spacing < 4e-4 m) can only be farther than the exact distance.
    assert np.all(brute >= dist - 1e-12)
    np.testing.assert_allclose(dist, brute, atol=2e-4)
    np.testing.assert_allclose(np.hypot(n_a, n_c), 1.0, atol=1e-12)


def test_range_locus_moments_closed_form() -> None:
    ranges = np.array([0.05, 0.3, 1.0, 3.5])
    pts, cos_phi = _dense_locus(ranges)
    w = cos_phi / cos_phi.sum(axis=1, keepdims=True)
    mean = np.einsum("kn,kni->ki", w, pts)
    var_along = np.sum(w * (pts[..., 0] - mean[:, :1]) ** 2, axis=1)
    var_across = np.sum(w * pts[..., 1] ** 2, axis=1)
    along, va, vc, share = range_locus_moments(ranges, R_OB, FOV)
    np.testing.assert_allclose(along, mean[:, 0], rtol=1e-9)
    np.testing.assert_allclose(mean[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(va, var_along, rtol=1e-6)
    np.testing.assert_allclose(vc, var_across, rtol=1e-6)
    assert np.all(np.diff(share) > 0)  # the inside arc weighs more with range


def test_locus_nodes_lie_on_the_locus() -> None:
    nodes = LocusNodes.make(6, 7, R_OB, FOV)
    ranges = np.array([0.1, 0.5, 1.2])
    along, across = nodes.points(ranges, R_OB)
    dist, n_a, n_c = range_locus_distance(along, across, ranges[:, None], R_OB, FOV)
    np.testing.assert_allclose(dist, 0.0, atol=1e-12)
    np.testing.assert_allclose(n_a, np.broadcast_to(nodes.u_along, n_a.shape), atol=1e-12)
    np.testing.assert_allclose(n_c, np.broadcast_to(nodes.u_across, n_c.shape), atol=1e-12)
    inside, edge = range_locus_length(ranges, R_OB, FOV)
    ds = (ranges[:, None] + R_OB) * nodes.ds_rho + nodes.ds_0
    np.testing.assert_allclose(ds.sum(axis=1), inside + 2 * edge, rtol=1e-12)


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


# --- close range -------------------------------------------------------------------------


def _close_pass(method: str, side: int) -> dict[str, np.ndarray]:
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

    _, history = run(method, centres, 330, pose_fn=pose)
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
    """Close to the robot the track keeps to the disc and its crossing direction is right."""
    o = _close_pass("kalman", side)
    assert 0.3 < o["gap"].min() < 0.6
    near = (o["gap"] < 0.6) & (o["n"] >= 5)
    assert near.sum() >= 60
    assert np.all(o["err"][near] < 0.1)
    assert np.all(np.sign(o["vy"][near]) == side)
    assert not np.any(o["dir"][near] == -side)
    assert np.mean(o["dir"][near] == side) > 0.8


# --- track table and bookkeeping ------------------------------------------------------------


def _lazy_state():
    """A Kalman state with two tracks, 0.04 s after its latest readings.

    The discs move along +x at 0.2 m/s, along the forward axis and across the +45 degree one;
    the path runs along -y, so both cross it right to left (direction +1).
    """
    tracker = make_tracker("kalman", PerceptionConfig(), LAYOUT)
    state = tracker.init(2)
    centres = np.array([[[1.2, 0.0]], [[1.0, 1.0]]])
    path = np.tile([0.0, -1.0], (2, 1))
    for k in range(93):
        t = k * DT
        fire = k % 3 == 0
        c = centres + np.array([0.2 * t, 0.0])
        r = synthetic_ranges(np.zeros((2, 3)), c) if fire else np.full((2, 6), np.nan)
        state = tracker.update(state, t, r, np.full(6, fire), np.zeros((2, 3)), path)
    return tracker, state


def test_kalman_tracks_are_views_or_predictions() -> None:
    tracker, lazy = _lazy_state()
    assert lazy.t_s - lazy.t_pred_s == pytest.approx(0.04)
    tracks = tracker.tracks(lazy)
    assert np.shares_memory(tracks.track_id, lazy.track_id)
    assert np.shares_memory(tracks.velocity_m_s, lazy.x)
    for name in ("track_id", "position_m", "velocity_m_s", "covariance", "direction"):
        assert not getattr(tracks, name).flags.writeable
    # Predicted as by predict() on the valid tracks; NaN elsewhere.
    valid = lazy.track_id >= 0
    x, P = lazy.x[valid].copy(), lazy.P[valid].copy()
    predict(x, P, 0.04, PerceptionConfig().process_noise_m2_s3)
    np.testing.assert_allclose(tracks.position_m[valid], x[:, :2], atol=1e-12)
    np.testing.assert_allclose(tracks.covariance[valid], P, atol=1e-12)
    assert np.isnan(tracks.covariance[~valid]).all()
    assert np.isnan(tracks.position_m[~valid]).all()
    # Where the prediction is current the table shares the state's arrays.
    current = tracker.update(
        lazy, lazy.t_s + 0.02, np.full((2, 6), np.nan), np.ones(6, bool), np.zeros((2, 3)),
        lazy.path_dir,
    )  # fmt: skip
    assert current.t_pred_s == current.t_s
    assert np.shares_memory(tracker.tracks(current).covariance, current.P)


def test_kalman_direction_rule_matches_crossing_direction() -> None:
    tracker, lazy = _lazy_state()
    tracks = tracker.tracks(lazy)
    expected = crossing_direction(
        np.nan_to_num(tracks.velocity_m_s),
        lazy.path_dir,
        PerceptionConfig().min_speed_m_s,
        np.nan_to_num(tracks.covariance[..., 2:, 2:]),
        PerceptionConfig().direction_sigma,
    )
    np.testing.assert_array_equal(tracks.direction, expected)
    assert np.all(tracks.direction[lazy.track_id >= 0] == 1)


def test_kalman_coasting_track_is_reacquired_by_echoes_of_its_obstacle() -> None:
    """A track that coasted off its obstacle is corrected by the obstacle's echoes.

    The obstacle stands 2 m ahead, 0.38 m to the right: sensor 2 sees it at its cone's edge,
    sensor 1 does not, which pins it down. A confident track of it is planted 0.3 m farther
    right with a velocity carrying it away, and the sensors fire only from 0.5 s on. The
    echoes fail that track's gate but lie within birth_radius_m of it, and it has not been
    seen for longer than crowd_stale_s: the echoes re-acquire it, and it ends on the
    obstacle, slow, as the same track.
    """
    tracker = make_tracker("kalman", PerceptionConfig(), LAYOUT)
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
        state = tracker.update(
            state, t, r, np.full(6, fire), np.zeros((1, 3)), np.array([[1.0, 0]])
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
    tracker = make_tracker("kalman", cfg, LAYOUT)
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
    state = tracker.update(
        state, 0.06, np.full((1, 6), np.nan), fired, np.zeros((1, 3)), np.array([[1.0, 0]])
    )
    moved = tracker.tracks(state).position_m[0, 0] - centre
    assert np.hypot(*moved) < 1e-9


@pytest.mark.parametrize(
    ("field", "value"),
    [("range_min_m", 5.0), ("locus_range_m", -1.0), ("crowd_stale_s", -0.1)],
)
def test_new_config_fields_validated(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        PerceptionConfig(**{field: value})
