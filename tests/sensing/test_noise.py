"""Tests of the counter-based, batch-independent random numbers."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy import stats

from mecanav.sensing import noise

N_SAMPLE = 200_000
"""Sample size of the statistical tests; 5-sigma tolerances below are stated per test."""


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


def test_shapes_dtype_and_range() -> None:
    u = noise.uniform(np.arange(5), 3, (6,))
    z = noise.normal(np.arange(5), 3, (2, 3))
    assert u.shape == (5, 6) and u.dtype == np.float64
    assert z.shape == (5, 2, 3) and np.all(np.isfinite(z))
    assert np.all((u >= 0) & (u < 1))
    assert noise.uniform(np.arange(4), 0).shape == (4,)


def test_deterministic_and_keyed_by_seed_counter_stream() -> None:
    seeds = np.arange(10, dtype=np.uint64)
    base = noise.uniform(seeds, 7, (6,))
    np.testing.assert_array_equal(base, noise.uniform(seeds, 7, (6,)))
    for other in (
        noise.uniform(seeds + np.uint64(1), 7, (6,)),
        noise.uniform(seeds, 8, (6,)),
        noise.uniform(seeds, 7, (6,), stream=1),
    ):
        assert not np.any(other == base)


def test_world_stream_independent_of_batch() -> None:
    seeds = np.array([3, 2**63 + 5, 0, 17, 2**64 - 1], dtype=np.uint64)
    for draw in (noise.uniform, noise.normal):
        batch = draw(seeds, 42, (6,), stream=2)
        for i in range(len(seeds)):
            np.testing.assert_array_equal(batch[i], draw(seeds[i : i + 1], 42, (6,), stream=2)[0])
        np.testing.assert_array_equal(batch[::-1], draw(seeds[::-1], 42, (6,), stream=2))


def test_uniform_moments_and_ks() -> None:
    u = noise.uniform(np.arange(N_SAMPLE // 8), 1, (8,)).ravel()
    n = u.size
    # Mean 1/2 and variance 1/12 within 5 standard errors.
    assert abs(u.mean() - 0.5) < 5 * np.sqrt(1 / 12 / n)
    assert abs(u.var() - 1 / 12) < 5 * np.sqrt(1 / 180 / n)
    assert stats.kstest(u, "uniform").pvalue > 1e-4


def test_normal_moments_and_ks() -> None:
    z = noise.normal(np.arange(N_SAMPLE // 8), 1, (8,)).ravel()
    n = z.size
    # Mean 0 and std 1 within 5 standard errors (std error of std ~ 1/sqrt(2n)).
    assert abs(z.mean()) < 5 / np.sqrt(n)
    assert abs(z.std() - 1) < 5 / np.sqrt(2 * n)
    assert abs(stats.kurtosis(z)) < 5 * np.sqrt(24 / n)
    assert stats.kstest(z, "norm").pvalue > 1e-4


@pytest.mark.parametrize("draw", [noise.uniform, noise.normal])
def test_independence_across_seeds_counters_streams_elements(
    draw: Callable[..., np.ndarray],
) -> None:
    seeds = np.arange(N_SAMPLE // 4)
    x = draw(seeds, 10, (4,))
    bound = 5 / np.sqrt(x.size)  # 5 standard errors of a correlation of independent samples
    assert abs(_corr(x, draw(seeds, 11, (4,)))) < bound
    assert abs(_corr(x, draw(seeds, 10, (4,), stream=1))) < bound
    assert abs(_corr(x[:-1], x[1:])) < bound  # neighbouring seeds
    assert abs(_corr(x[:, :-1], x[:, 1:])) < 5 / np.sqrt(x[:, 1:].size)  # neighbouring elements


def test_uniform_and_normal_do_not_share_bits() -> None:
    seeds = np.arange(N_SAMPLE // 4)
    u = noise.uniform(seeds, 5, (4,))
    z = noise.normal(seeds, 5, (4,))
    assert abs(_corr(u, z)) < 5 / np.sqrt(u.size)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"seeds": np.array([-1, 2])}, "seeds"),
        ({"seeds": np.zeros((2, 2), dtype=np.uint64)}, "seeds"),
        ({"seeds": np.array([0.5])}, "seeds"),
        ({"counter": -1}, "counter"),
        ({"counter": 2**64}, "counter"),
        ({"stream": -3}, "stream"),
    ],
)
def test_bad_arguments_raise(kwargs: dict, name: str) -> None:
    args = {"seeds": np.arange(3), "counter": 0, "stream": 0} | kwargs
    with pytest.raises(ValueError, match=f"^{name}:"):
        noise.uniform(args["seeds"], args["counter"], (2,), stream=args["stream"])
