"""The compiled Kalman tracker against the numpy reference: same tracks, same contract."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special

from mecanav.perception import PerceptionConfig, make_tracker, perception_config
from mecanav.perception.base import TrackerInput
from mecanav.perception.checks import check_tracker
from mecanav.perception.kalman.compiled.algebra import erfcx, pairwise_sum
from mecanav.sensing import WorldSnapshot
from mecanav.sensing.sonar import SonarArray, SonarConfig
from mecanav.world.obstacles import ObstacleField, ObstacleSpec, obstacle_states

DT = 0.02
TOL = 1e-12
TABLE = ("position_m", "velocity_m_s", "covariance", "age_s", "last_seen_s")


def _field(n: int, rng: np.random.Generator) -> ObstacleField:
    """Up to four moving discs within 2.5 m of the origin in each of n worlds."""
    specs = []
    for _ in range(n):
        k = int(rng.integers(1, 5))
        pos, vel = rng.uniform(-2.5, 2.5, (k, 2)), rng.uniform(-0.4, 0.4, (k, 2))
        specs.append(
            [ObstacleSpec(0.15, tuple(p), tuple(v)) for p, v in zip(pos, vel, strict=True)]
        )
    return ObstacleField.from_specs(specs)


def _inputs(n: int, ticks: int, sonar: SonarConfig, seed: int = 0):
    """Tracker inputs of robots driving along +x past the discs, sonar read by numpy."""
    field, array = _field(n, np.random.default_rng(seed)), SonarArray(sonar, compiled=False)
    seeds = np.arange(n, dtype=np.uint64) + np.uint64(seed)
    path = np.tile([1.0, 0.0], (n, 1))
    for k in range(ticks):
        t = k * DT
        pose = np.column_stack([np.full(n, 0.28 * t), np.zeros(n), np.full(n, 0.01 * k)])
        centres, velocities = obstacle_states(field, t)
        world = WorldSnapshot(t, centres, velocities, field.radius_m, field.active)
        readings = array.read(pose, world, seeds, k, t - DT, t)
        yield TrackerInput(t, readings, world, pose, pose, path)


def _assert_same_tables(a, b, where: str) -> None:
    assert np.array_equal(a.track_id, b.track_id), where
    assert np.array_equal(a.n_readings, b.n_readings), where
    assert np.array_equal(a.direction, b.direction), where
    for name in TABLE:
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.isnan(x), np.isnan(y)), (where, name)
        if np.isfinite(y).any():
            assert np.nanmax(np.abs(x - y)) <= TOL, (where, name)


def _compare(config: PerceptionConfig, sonar: SonarConfig, n: int, ticks: int) -> int:
    """Run both paths side by side; return the number of track-ticks seen."""
    compiled = make_tracker(config, SonarArray(sonar))
    reference = compiled.with_kernels(False)
    sa, sb = compiled.init(n), reference.init(n)
    seen = 0
    for k, inp in enumerate(_inputs(n, ticks, sonar)):
        sa, sb = compiled.update(sa, inp), reference.update(sb, inp)
        a, b = compiled.tracks(sa), reference.tracks(sb)
        _assert_same_tables(a, b, f"tick {k}")
        seen += int(np.sum(a.track_id >= 0))
    return seen


@pytest.mark.parametrize(
    ("options", "sonar"),
    [
        ({}, SonarConfig()),
        ({"range_iterations": 3, "miss_prob": 0.0}, SonarConfig(firing="groups")),
        ({"locus_range_m": 3.0, "max_tracks": 3}, SonarConfig(dropout_prob=0.1)),
        ({"maneuver_chi2": 1.0, "maneuver_noise_m2_s3": 0.5}, SonarConfig()),
        (
            {"maneuver_chi2": 4.0, "maneuver_window_s": 0.3, "process_noise_m2_s3": 0.0},
            SonarConfig(dropout_prob=0.1),
        ),
        ({"coast_noise_factor": 20.0, "coast_after_s": 0.2}, SonarConfig(dropout_prob=0.1)),
    ],
)
def test_compiled_tables_equal_numpy(options: dict, sonar: SonarConfig) -> None:
    assert _compare(perception_config(**options), sonar, n=6, ticks=90) > 50


def test_centre_model_runs_on_numpy() -> None:
    tracker = make_tracker(perception_config(measurement_model="centre"), SonarArray(SonarConfig()))
    assert tracker.compiled and tracker._kernels() is None
    assert _compare(perception_config(measurement_model="centre"), SonarConfig(), 3, 30) > 0


def test_compiled_world_alone_equals_world_in_batch() -> None:
    tracker = make_tracker(PerceptionConfig(), SonarArray(SonarConfig()))
    inputs = list(_inputs(5, 80, SonarConfig(), seed=2))
    state = tracker.init(5)
    for inp in inputs:
        state = tracker.update(state, inp)
    for i in (0, 3):
        alone = tracker.init(1)
        for inp in inputs:
            r = inp.readings
            one = TrackerInput(
                inp.t_s,
                type(r)(r.ranges_m[i : i + 1], r.fired[i : i + 1], r.layout),
                inp.world,
                inp.pose[i : i + 1],
                inp.pose_est[i : i + 1],
                inp.path_dir[i : i + 1],
            )
            alone = tracker.update(alone, one)
        for name in ("track_id", "x", "P", "last_seen_s", "n_readings", "next_id"):
            assert np.array_equal(getattr(alone, name)[0], getattr(state, name)[i], equal_nan=True)


def test_compiled_tracker_keeps_the_contract() -> None:
    check_tracker("kalman")  # compiled by default: inputs untouched, read-only, batch = alone


def test_erfcx_matches_scipy() -> None:
    z = np.concatenate([np.linspace(-26.0, 40.0, 4001), [9.999, 10.0, 10.001, 1e3]])
    got = np.array([erfcx(v) for v in z])
    want = special.erfcx(z)
    assert np.all(np.abs(got - want) <= 1e-14 * want)


def test_pairwise_sum_is_numpys_sum() -> None:
    rng = np.random.default_rng(0)
    for m in (1, 2, 7, 8, 9, 20, 33):
        x = rng.standard_normal((200, m)) * np.exp(rng.uniform(-8, 8, (200, m)))
        assert np.array_equal(np.array([pairwise_sum(row) for row in x]), np.sum(x, axis=1))
