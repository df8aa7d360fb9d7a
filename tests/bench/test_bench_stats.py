"""Wilson intervals, t intervals and percentiles of the report."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from mecanav.bench.stats import mean_ci, percentiles, wilson


def test_wilson_interval_known_values() -> None:
    z2 = 1.959963984540054**2
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(z2 / (10 + z2))
    lo, hi = wilson(5, 10)
    assert lo + hi == pytest.approx(1.0) and lo == pytest.approx(0.2366, abs=1e-4)
    lo, hi = wilson(250, 500)
    assert hi - 0.5 == pytest.approx(0.0437, abs=5e-4)  # ±0.044 at p = 0.5 over 500
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_wilson_covers_about_95_percent() -> None:
    rng = np.random.default_rng(1)
    n, p = 60, 0.2
    ks = rng.binomial(n, p, size=4000)
    covered = np.mean([lo <= p <= hi for lo, hi in (wilson(int(k), n) for k in ks)])
    assert 0.93 < covered < 0.97


def test_mean_ci_is_the_t_interval_and_skips_missing_values() -> None:
    mean, half, n = mean_ci([1.0, None, 2.0, 3.0, float("nan")])
    assert (mean, n) == (2.0, 3)
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3))
    assert mean_ci([4.0])[0] == 4.0 and math.isnan(mean_ci([4.0])[1])
    assert mean_ci([])[2] == 0


def test_percentiles_skip_missing_values() -> None:
    assert percentiles([None, 1.0, 2.0, 3.0], (0, 50, 100)) == [1.0, 2.0, 3.0]
    assert all(math.isnan(v) for v in percentiles([None], (5, 95)))


def test_wilson_interval_reaches_the_ends_exactly_for_all_or_nothing() -> None:
    for n in range(1, 200):
        assert wilson(n, n)[1] == 1.0 and wilson(n, n)[0] <= 1.0
        assert wilson(0, n)[0] == 0.0 and wilson(0, n)[1] >= 0.0
