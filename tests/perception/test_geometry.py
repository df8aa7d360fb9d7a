"""Tests of the detection geometry: centres on the axes, the cone model, the range locus."""

from __future__ import annotations

import math

import numpy as np
import pytest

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

from .synthetic import (
    FOV,
    LAYOUT,
    R_OB,
    sensor_world_poses,
    synthetic_ranges,
)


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
