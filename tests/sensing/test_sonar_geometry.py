"""Tests of the sonar cone geometry: exact ranges against ray sampling, layout, large batches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mecanav.sensing.sonar import (
    SonarLayout,
    exact_ranges,
    measure,
    sensor_poses,
)

from .helpers import EXACT, FOV, HALF


def _one_sensor(discs: list[tuple[float, float, float]], **kw: float) -> float:
    """Range of a sensor at the origin pointing along +x to discs (x, y, radius)."""
    arr = np.array(discs, dtype=float).reshape(1, -1, 3)
    args = {"fov_rad": FOV, "range_min_m": 0.02, "range_max_m": 4.0} | kw
    out = exact_ranges(
        np.zeros((1, 1, 3)), arr[..., :2], arr[..., 2], np.ones(arr.shape[:2], bool), **args
    )
    return float(out[0, 0])


def _polar(d: float, angle: float, r: float) -> tuple[float, float, float]:
    return (d * math.cos(angle), d * math.sin(angle), r)


def _ray_hit(angle: float, cx: float, cy: float, r: float) -> float:
    """First hit of the unit ray at ``angle`` from the origin with a disc, inf if none."""
    b = cx * math.cos(angle) + cy * math.sin(angle)
    disc = b * b - (cx * cx + cy * cy - r * r)
    return b - math.sqrt(disc) if disc >= 0 and b > 0 else math.inf


def test_disc_dead_ahead() -> None:
    assert _one_sensor([(2.0, 0.0, 0.15)]) == pytest.approx(1.85, abs=1e-15)


def test_centre_just_inside_cone_edge() -> None:
    assert _one_sensor([_polar(2.0, HALF - 1e-4, 0.01)]) == pytest.approx(1.99, abs=1e-12)


def test_disc_just_outside_cone() -> None:
    angle = HALF + math.asin(0.01 / 2.0) + 1e-4  # the disc's whole silhouette misses the cone
    assert math.isnan(_one_sensor([_polar(2.0, angle, 0.01)]))
    assert math.isnan(_one_sensor([_polar(2.0, -angle, 0.01)]))


def test_disc_crossing_only_one_edge_ray() -> None:
    cx, cy, r = _polar(2.0, math.radians(9.0), 0.1)  # silhouette 6.1..11.9 degrees
    assert _ray_hit(-HALF, cx, cy, r) == math.inf
    expected = _ray_hit(HALF, cx, cy, r)
    got = _one_sensor([(cx, cy, r)])
    assert got == pytest.approx(expected, rel=1e-14)
    assert got > 2.0 - r


def test_large_disc_beside_the_cone_hits_both_edges() -> None:
    cx, cy, r = 2.0, 1.2, 1.1  # direction 31 degrees, outside the cone
    expected = min(_ray_hit(HALF, cx, cy, r), _ray_hit(-HALF, cx, cy, r))
    assert _one_sensor([(cx, cy, r)]) == pytest.approx(expected, rel=1e-14)


def test_disc_behind_sensor() -> None:
    assert math.isnan(_one_sensor([(-2.0, 0.0, 0.15)]))
    assert math.isnan(_one_sensor([(-0.5, 0.0, 0.45)]))  # large, close, but behind the apex


def test_beyond_range() -> None:
    assert math.isnan(_one_sensor([(4.2, 0.0, 0.15)]))  # 4.05 m
    assert _one_sensor([(4.1, 0.0, 0.15)]) == pytest.approx(3.95)


def test_nearer_disc_wins_regardless_of_slot_order() -> None:
    a, b = (3.0, 0.1, 0.15), (1.5, -0.05, 0.15)
    expected = math.hypot(1.5, 0.05) - 0.15
    assert _one_sensor([a, b]) == pytest.approx(expected)
    assert _one_sensor([b, a]) == pytest.approx(expected)


def test_sensor_inside_disc_and_too_close() -> None:
    assert math.isnan(_one_sensor([(0.05, 0.0, 0.15)]))
    assert _one_sensor([(0.05, 0.0, 0.15)], range_min_m=0.0) == 0.0
    assert math.isnan(_one_sensor([(0.16, 0.0, 0.15)]))  # 1 cm < range_min 2 cm


def test_inactive_slots_are_invisible() -> None:
    centres = np.array([[[1.0, 0.0], [np.nan, np.nan], [2.0, 0.0]]])
    radii = np.array([[0.15, 0.15, 0.15]])
    active = np.array([[False, False, True]])
    out = exact_ranges(np.zeros((1, 1, 3)), centres, radii, active, FOV, 0.02, 4.0)
    assert out[0, 0] == pytest.approx(1.85)


def _brute_force(pose: np.ndarray, centres: np.ndarray, radii: np.ndarray, n_rays: int) -> float:
    """Nearest hit over n_rays rays spread evenly across the cone (edges included)."""
    best = math.inf
    for a in pose[2] + np.linspace(-HALF, HALF, n_rays):
        for (cx, cy), r in zip(centres - pose[:2], radii, strict=True):
            inside = cx * cx + cy * cy <= r * r
            best = min(best, 0.0 if inside else _ray_hit(float(a), float(cx), float(cy), float(r)))
    return best


coord = st.floats(-3.0, 3.0)


disc = st.tuples(coord, coord, st.floats(0.05, 1.5))


@settings(max_examples=80, deadline=None)
@given(discs=st.lists(disc, min_size=1, max_size=4), heading=st.floats(-math.pi, math.pi))
def test_matches_dense_ray_sampling(
    discs: list[tuple[float, float, float]], heading: float
) -> None:
    arr = np.array(discs)
    pose = np.array([0.1, -0.2, heading])
    got = exact_ranges(
        pose.reshape(1, 1, 3),
        arr[None, :, :2],
        arr[None, :, 2],
        np.ones((1, len(discs)), bool),
        FOV,
        0.0,
        100.0,
    )[0, 0]
    brute = _brute_force(pose, arr[:, :2], arr[:, 2], 801)
    if math.isinf(brute):
        assert math.isnan(got)
    else:
        # No sampled ray can beat the exact minimum; the sampling error is small.
        assert got <= brute + 1e-12
        assert brute - got < 2e-3


robot_pose = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-math.pi, math.pi))


@settings(max_examples=80, deadline=None)
@given(discs=st.lists(disc, min_size=1, max_size=6), pose=robot_pose)
def test_reading_never_shorter_than_true_distance(
    discs: list[tuple[float, float, float]], pose: tuple[float, float, float]
) -> None:
    arr = np.array(discs)
    poses = sensor_poses(SonarLayout.paper(), np.array([pose]))
    got = exact_ranges(
        poses, arr[None, :, :2], arr[None, :, 2], np.ones((1, len(discs)), bool), FOV, 0.02, 4.0
    )[0]
    gap = np.linalg.norm(poses[0, :, None, :2] - arr[None, :, :2], axis=-1) - arr[None, :, 2]
    true = np.maximum(gap, 0.0).min(axis=1)
    seen = ~np.isnan(got)
    assert np.all(got[seen] >= true[seen] - 1e-12)
    np.testing.assert_array_equal(measure(got[None], EXACT, np.array([7]), 3)[0], got)


def test_paper_layout_and_sensor_poses() -> None:
    layout = SonarLayout.paper()
    np.testing.assert_allclose(
        np.degrees(layout.mount_angle_rad), [10, -10, 45, -45, 90, -90], atol=1e-12
    )
    np.testing.assert_allclose(np.degrees(layout.pointing_angle_rad), [0, 0, 45, -45, 90, -90])
    poses = sensor_poses(layout, np.array([[1.0, 2.0, math.pi / 2], [0.0, 0.0, 0.0]]))
    assert poses.shape == (2, 6, 3)
    np.testing.assert_allclose(poses[0, 4], [0.75, 2.0, math.pi], atol=1e-12)
    np.testing.assert_allclose(poses[0, 0, 2], math.pi / 2)
    np.testing.assert_allclose(
        poses[1, 0], [0.25 * math.cos(math.radians(10)), 0.25 * math.sin(math.radians(10)), 0]
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_large_batch_path_equals_the_every_disc_path_bit_for_bit(seed: int) -> None:
    """A large batch goes in blocks and leaves out the discs that cannot meet a cone; it must
    give exactly what computing every disc of every world at once gives, and world i's ranges
    must not depend on the rest of the batch. Scenes include discs at the cone edges, grazing,
    overlapping the sensor, far away and inactive."""
    from mecanav.sensing.sonar import _nearest_blocked, _nearest_small

    rng = np.random.default_rng(seed)
    n, k = 1000, 8  # three blocks
    layout = SonarLayout.paper()
    pose = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    poses = sensor_poses(layout, pose)
    sensor = rng.integers(0, 6, (n, k))
    rows = np.arange(n)[:, None]
    bearing = poses[rows, sensor, 2] + rng.choice([-1, 1], (n, k)) * rng.uniform(0, 0.4, (n, k))
    dist = rng.uniform(0.0, 5.0, (n, k))
    centres = poses[rows, sensor, :2] + dist[..., None] * np.stack(
        [np.cos(bearing), np.sin(bearing)], axis=-1
    )
    radii = rng.uniform(0.01, 0.6, (n, k))
    active = rng.random((n, k)) > 0.1
    blocked = _nearest_blocked(poses, centres, radii, active, FOV)
    every = _nearest_small(poses, centres, radii, active, FOV)
    assert np.isfinite(every).sum() > n  # plenty of hits
    np.testing.assert_array_equal(blocked, every)
    assert blocked.tobytes() == every.tobytes()
    part = _nearest_blocked(poses[:150], centres[:150], radii[:150], active[:150], FOV)
    assert part.tobytes() == blocked[:150].tobytes()
