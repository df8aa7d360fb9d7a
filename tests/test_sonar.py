"""Tests of the sonar cone geometry, sensor model, firing schedule and batch independence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mecanav.sensing.sonar import (
    SonarArray,
    SonarConfig,
    SonarLayout,
    due_sensors,
    exact_ranges,
    firing_times,
    measure,
    sensor_poses,
)

FOV = math.radians(15.0)
HALF = FOV / 2
EXACT = SonarConfig(noise_std_m=0.0, noise_range_frac=0.0, quantization_m=0.0)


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


# --- cone geometry -------------------------------------------------------------------------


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


# --- layout --------------------------------------------------------------------------------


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


# --- sensor model --------------------------------------------------------------------------


def test_zero_noise_reproduces_exact_bit_for_bit() -> None:
    exact = np.array([[0.1234567891234, np.nan, 3.999999], [0.02, 4.0, 1.0 / 3.0]])
    np.testing.assert_array_equal(measure(exact, EXACT, np.array([1, 2]), 0), exact)


@pytest.mark.parametrize("true_range", [0.5, 2.0, 3.5])
def test_noise_std_matches_configuration(true_range: float) -> None:
    cfg = SonarConfig(quantization_m=0.0, noise_std_m=0.003, noise_range_frac=0.01)
    n_worlds = 20_000
    out = measure(np.full((n_worlds, 6), true_range), cfg, np.arange(n_worlds), 11)
    sigma = 0.003 + 0.01 * true_range
    err = out.ravel() - true_range
    n = err.size
    assert abs(err.mean()) < 5 * sigma / math.sqrt(n)
    assert abs(err.std() / sigma - 1) < 0.02  # standard error of the ratio is 0.2%


def test_quantization_step() -> None:
    cfg = SonarConfig(noise_std_m=0.0, noise_range_frac=0.0, quantization_m=0.003)
    exact = np.linspace(0.1, 3.9, 1001)[None]
    out = measure(exact, cfg, np.array([0]), 0)
    steps = out / 0.003
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.max(np.abs(out - exact)) <= 0.0015 + 1e-12
    assert measure(np.array([[1.0004]]), cfg, np.array([0]), 0)[0, 0] == pytest.approx(0.999)


def test_noisy_readings_clipped_to_limits_and_nan_kept() -> None:
    cfg = SonarConfig(noise_std_m=0.5, quantization_m=0.0)
    exact = np.tile([0.03, 3.98, np.nan], (1000, 1))
    out = measure(exact, cfg, np.arange(1000), 2)
    assert np.all(np.isnan(out[:, 2]))
    assert np.nanmin(out) >= 0.02 and np.nanmax(out) <= 4.0
    assert np.all(np.isfinite(out[:, :2]))


def test_dropout_rate() -> None:
    cfg = SonarConfig(dropout_prob=0.2)
    out = measure(np.full((20_000, 6), 1.0), cfg, np.arange(20_000), 5)
    # 120000 Bernoulli(0.2) trials: standard error 0.0012.
    assert abs(np.isnan(out).mean() - 0.2) < 0.006
    all_dropped = measure(np.ones((3, 6)), SonarConfig(dropout_prob=1.0), np.arange(3), 0)
    assert np.all(np.isnan(all_dropped))


# --- firing schedule -----------------------------------------------------------------------


def _count_firings(cfg: SonarConfig, dt: float, duration_s: float) -> np.ndarray:
    counts = np.zeros(cfg.layout.n_sensors, dtype=int)
    t_prev = -dt
    for k in range(round(duration_s / dt) + 1):
        t = k * dt
        counts += due_sensors(t_prev, t, cfg)
        t_prev = t
    return counts


def test_simultaneous_firing() -> None:
    cfg = SonarConfig()
    assert due_sensors(-0.01, 0.0, cfg).all()
    assert not due_sensors(0.0, 0.05, cfg).any()
    assert due_sensors(0.05, 0.06, cfg).all()
    assert cfg.refresh_period_s == pytest.approx(0.06)
    np.testing.assert_array_equal(_count_firings(cfg, 0.01, 1.2), [21] * 6)
    np.testing.assert_allclose(firing_times(cfg, 0.2)[3], [0.0, 0.06, 0.12, 0.18])


def test_group_firing_and_refresh_period() -> None:
    cfg = SonarConfig(firing="groups", cycle_s=0.035)
    assert cfg.refresh_period_s == pytest.approx(0.105)
    np.testing.assert_array_equal(due_sensors(-1e-3, 0.0, cfg), [1, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(due_sensors(0.0, 0.035, cfg), [0, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(due_sensors(0.035, 0.07, cfg), [0, 0, 0, 1, 1, 0])
    np.testing.assert_array_equal(due_sensors(0.07, 0.105, cfg), [1, 1, 0, 0, 0, 0])
    assert due_sensors(0.0, 0.2, cfg).all()  # a long tick sees every group
    times = firing_times(cfg, 1.0)
    for s in range(6):
        np.testing.assert_allclose(np.diff(times[s]), 0.105)
    np.testing.assert_allclose(times[2][:2], [0.035, 0.14])
    counts = _count_firings(cfg, 0.01, 1.05)  # 31 slots 0..30 in [0, 1.05]
    np.testing.assert_array_equal(counts, [len(t) for t in firing_times(cfg, 1.05)])
    np.testing.assert_array_equal(counts, [11, 11, 10, 10, 10, 10])


def test_disabled_array_never_fires() -> None:
    cfg = SonarConfig(enabled=False)
    assert not due_sensors(-1.0, 10.0, cfg).any()
    ranges, fired = SonarArray(cfg).read(
        np.zeros((2, 3)),
        np.full((2, 1, 2), 1.0),
        np.full((2, 1), 0.15),
        np.ones((2, 1), bool),
        np.arange(2),
        0,
        -1.0,
        0.0,
    )
    assert not fired.any() and np.all(np.isnan(ranges))


# --- the array and batch independence ------------------------------------------------------


def _random_batch(n: int, k: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    pose = np.column_stack([rng.uniform(-1, 1, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    centres = rng.uniform(-3, 3, (n, k, 2))
    radii = rng.uniform(0.1, 0.8, (n, k))
    active = rng.random((n, k)) < 0.8
    centres[~active] = np.nan
    seeds = rng.integers(0, 2**63, n, dtype=np.uint64)
    return pose, centres, radii, active, seeds


def test_read_reports_only_fired_sensors() -> None:
    cfg = SonarConfig(firing="groups")
    array = SonarArray(cfg)
    pose = np.array([[0.0, 0.0, 0.0]])
    centres, radii, active = np.array([[[2.0, 0.0]]]), np.array([[0.15]]), np.array([[True]])
    ranges, fired = array.read(pose, centres, radii, active, np.array([9]), 4, -0.01, 0.0)
    np.testing.assert_array_equal(fired, [1, 1, 0, 0, 0, 0])
    assert np.all(np.isfinite(ranges[0, :2])) and np.all(np.isnan(ranges[0, 2:]))
    assert abs(ranges[0, 0] - (2.0 - 0.25 * math.cos(math.radians(10)) - 0.15)) < 0.05


def test_noise_does_not_depend_on_which_sensors_fire() -> None:
    batch = _random_batch(50, 8, 1)
    grouped = SonarArray(SonarConfig(firing="groups")).read(*batch, 3, 0.0, 0.06)
    together = SonarArray(SonarConfig()).read(*batch, 3, 0.0, 0.06)
    np.testing.assert_array_equal(grouped[1], [0, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(grouped[0][:, [2, 5]], together[0][:, [2, 5]])


def test_batch_independence_noise_included() -> None:
    cfg = SonarConfig(dropout_prob=0.1)
    array = SonarArray(cfg)
    pose, centres, radii, active, seeds = _random_batch(9, 8, 2)
    for counter, (t0, t1) in enumerate([(-0.02, 0.0), (0.04, 0.06), (0.1, 0.12)]):
        batch, _ = array.read(pose, centres, radii, active, seeds, counter, t0, t1)
        assert np.isfinite(batch).any()
        for i in range(len(pose)):
            one = slice(i, i + 1)
            alone, _ = array.read(
                pose[one], centres[one], radii[one], active[one], seeds[one], counter, t0, t1
            )
            np.testing.assert_array_equal(batch[i], alone[0])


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


# --- validation ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"fov_deg": 0.0}, "fov_deg"),
        ({"fov_deg": 180.0}, "fov_deg"),
        ({"range_min_m": 5.0}, "range_min_m"),
        ({"range_min_m": -0.1}, "range_min_m"),
        ({"range_max_m": math.inf}, "range_max_m"),
        ({"quantization_m": -0.001}, "quantization_m"),
        ({"noise_std_m": -1.0}, "noise_std_m"),
        ({"noise_range_frac": math.nan}, "noise_range_frac"),
        ({"dropout_prob": 1.5}, "dropout_prob"),
        ({"cycle_s": 0.0}, "cycle_s"),
        ({"firing": "one_by_one"}, "firing"),
        ({"firing": "groups", "groups": ((1, 2), (3, 4), (5,))}, "groups"),
        ({"firing": "groups", "groups": ((1, 2), (2, 3), (4, 5, 6))}, "groups"),
        ({"firing": "groups", "groups": ((1, 2, 3, 4, 5, 6, 7),)}, "groups"),
        ({"firing": "groups", "groups": ((1, 2, 3, 4, 5, 6), ())}, "groups"),
    ],
)
def test_bad_config_raises_with_field_name(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name}:"):
        SonarConfig(**kwargs)


def test_bad_layout_raises_with_field_name() -> None:
    with pytest.raises(ValueError, match=r"^pointing_angle_rad:"):
        SonarLayout((0.0, 1.0), (0.0,))
    with pytest.raises(ValueError, match=r"^mount_angle_rad:"):
        SonarLayout((), ())
    with pytest.raises(ValueError, match=r"^mount_radius_m:"):
        SonarLayout((0.0,), (0.0,), mount_radius_m=-1.0)


def test_groups_ignored_when_firing_simultaneously() -> None:
    cfg = SonarConfig(layout=SonarLayout.from_degrees([(0, 0), (180, 180)]))
    assert cfg.n_groups == 1 and cfg.layout.n_sensors == 2
