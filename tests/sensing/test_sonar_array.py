"""Tests of the sonar array as a sensor: what it reads, batch independence, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.sensing.sonar import (
    SonarArray,
    SonarConfig,
    SonarLayout,
)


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
    ranges, fired = array.ranges(pose, centres, radii, active, np.array([9]), 4, -0.01, 0.0)
    np.testing.assert_array_equal(fired, [1, 1, 0, 0, 0, 0])
    assert np.all(np.isfinite(ranges[0, :2])) and np.all(np.isnan(ranges[0, 2:]))
    assert abs(ranges[0, 0] - (2.0 - 0.25 * math.cos(math.radians(10)) - 0.15)) < 0.05


def test_noise_does_not_depend_on_which_sensors_fire() -> None:
    batch = _random_batch(50, 8, 1)
    grouped = SonarArray(SonarConfig(firing="groups")).ranges(*batch, 3, 0.0, 0.06)
    together = SonarArray(SonarConfig()).ranges(*batch, 3, 0.0, 0.06)
    np.testing.assert_array_equal(grouped[1], [0, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(grouped[0][:, [2, 5]], together[0][:, [2, 5]])


def test_batch_independence_noise_included() -> None:
    cfg = SonarConfig(dropout_prob=0.1)
    array = SonarArray(cfg)
    pose, centres, radii, active, seeds = _random_batch(9, 8, 2)
    for counter, (t0, t1) in enumerate([(-0.02, 0.0), (0.04, 0.06), (0.1, 0.12)]):
        batch, _ = array.ranges(pose, centres, radii, active, seeds, counter, t0, t1)
        assert np.isfinite(batch).any()
        for i in range(len(pose)):
            one = slice(i, i + 1)
            alone, _ = array.ranges(
                pose[one], centres[one], radii[one], active[one], seeds[one], counter, t0, t1
            )
            np.testing.assert_array_equal(batch[i], alone[0])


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
