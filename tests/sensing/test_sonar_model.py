"""Tests of the sonar sensor model: noise, quantization, clipping and dropouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.sensing.sonar import (
    SonarConfig,
    measure,
)

from .helpers import EXACT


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
