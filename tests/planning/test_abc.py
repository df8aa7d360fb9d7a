"""Artificial Bee Colony minimizer: known optima, budget bookkeeping, determinism, DE comparison."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import differential_evolution

from mecanav.planning.abc import ABCConfig, ABCResult, abc_minimize, fitness


def sphere(x: np.ndarray) -> np.ndarray:
    """Σ x², minimum 0 at the origin."""
    return np.sum(x**2, axis=1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    """Rosenbrock's valley, minimum 0 at (1, ..., 1)."""
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)


def rastrigin(x: np.ndarray) -> np.ndarray:
    """Rastrigin, minimum 0 at the origin, a local minimum at every integer point."""
    return 10.0 * x.shape[1] + np.sum(x**2 - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


def run(cost, d: int, half_width: float, config: ABCConfig, seed: int, **kw) -> ABCResult:
    """ABC on the box [-half_width, half_width]^d."""
    box = half_width * np.ones(d)
    return abc_minimize(cost, -box, box, config, np.random.default_rng(seed), **kw)


def de_same_budget(cost, d: int, half_width: float, evaluations: int, seed: int) -> float:
    """scipy's DE with popsize·d·(maxiter + 1) ≈ `evaluations`, no polishing; best cost."""
    popsize = max(1, round(40 / d))
    maxiter = round(evaluations / (popsize * d)) - 1
    res = differential_evolution(
        lambda x: cost(np.atleast_2d(x.T)),
        [(-half_width, half_width)] * d,
        popsize=popsize,
        maxiter=maxiter,
        tol=0.0,
        atol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        rng=np.random.default_rng(seed),
    )
    return float(res.fun)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_5d_reaches_optimum(seed: int) -> None:
    res = run(sphere, 5, 5.12, ABCConfig(colony_size=20, limit=50, max_cycles=300), seed)
    assert res.cost < 1e-12
    assert np.max(np.abs(res.x)) < 1e-6


@pytest.mark.parametrize(("d", "cycles", "tol"), [(2, 500, 1e-2), (4, 1500, 1e-1)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rosenbrock_reaches_valley_floor(d: int, cycles: int, tol: float, seed: int) -> None:
    res = run(rosenbrock, d, 2.048, ABCConfig(colony_size=20, limit=40, max_cycles=cycles), seed)
    assert res.cost < tol
    assert np.max(np.abs(res.x - 1.0)) < 0.5


@pytest.mark.parametrize("d", [2, 3, 4, 5])
@pytest.mark.parametrize("seed", [0, 1])
def test_rastrigin_reaches_global_optimum(d: int, seed: int) -> None:
    res = run(
        rastrigin, d, 5.12, ABCConfig(colony_size=20, limit=50, max_cycles=200 + 100 * d), seed
    )
    assert res.cost < 1e-8
    assert np.max(np.abs(res.x)) < 1e-4


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_against_differential_evolution_same_budget(seed: int) -> None:
    """Same evaluation budget for ABC and scipy's DE.

    Asserted: on sphere (D=5) and Rosenbrock (D=2) both reach their tolerance (1e-12, 1e-2;
    DE is the better of the two on Rosenbrock's curved valley); on Rastrigin (D=5) ABC is at
    least as good as DE (ABC reaches 0 where DE can stop in a local minimum at 0.995).
    """
    cfg = ABCConfig(colony_size=20, limit=50, max_cycles=300)
    res = run(sphere, 5, 5.12, cfg, seed)
    assert res.cost < 1e-12
    assert de_same_budget(sphere, 5, 5.12, res.evaluations, seed) < 1e-12

    cfg = ABCConfig(colony_size=20, limit=40, max_cycles=500)
    res = run(rosenbrock, 2, 2.048, cfg, seed)
    assert res.cost < 1e-2
    assert de_same_budget(rosenbrock, 2, 2.048, res.evaluations, seed) < 1e-2

    cfg = ABCConfig(colony_size=20, limit=50, max_cycles=600)
    res = run(rastrigin, 5, 5.12, cfg, seed)
    assert res.cost <= de_same_budget(rastrigin, 5, 5.12, res.evaluations, seed) + 1e-9


def test_same_seed_same_result_and_seed_matters() -> None:
    cfg = ABCConfig(colony_size=10, limit=20, max_cycles=50)
    a = run(rastrigin, 3, 5.12, cfg, 7)
    b = run(rastrigin, 3, 5.12, cfg, 7)
    c = run(rastrigin, 3, 5.12, cfg, 8)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.evaluations == b.evaluations
    assert not np.array_equal(a.history, c.history)


def test_batches_bookkeeping_and_box() -> None:
    """One cost call per phase, evaluations = rows evaluated, history monotone, x in the box."""
    calls: list[int] = []
    lower, upper = np.array([-1.0, 0.5, 2.0]), np.array([1.0, 3.0, 2.5])

    def cost(x: np.ndarray) -> np.ndarray:
        assert x.ndim == 2 and x.shape[1] == 3
        assert np.all(x >= lower) and np.all(x <= upper)
        calls.append(x.shape[0])
        return sphere(x)

    cfg = ABCConfig(colony_size=12, limit=5, max_cycles=40)
    res = abc_minimize(cost, lower, upper, cfg, np.random.default_rng(0))
    assert res.evaluations == sum(calls)
    assert len(calls) <= 1 + 3 * cfg.max_cycles
    assert calls[0] == calls[1] == cfg.colony_size
    assert res.history.shape == (cfg.max_cycles,)
    assert np.all(np.diff(res.history) <= 0.0)
    assert res.cost == res.history[-1] == pytest.approx(float(sphere(res.x[None])[0]))
    assert np.all(res.x >= lower) and np.all(res.x <= upper)
    np.testing.assert_allclose(res.x, [0.0, 0.5, 2.0], atol=1e-3)


def test_seed_source_and_negative_costs() -> None:
    cfg = ABCConfig(colony_size=8, limit=10, max_cycles=5)
    res = run(lambda x: sphere(x - 0.3) - 5.0, 4, 1.0, cfg, 0, x0=np.full(4, 0.3))
    assert res.cost == -5.0
    assert np.all(res.history == -5.0)
    np.testing.assert_array_equal(res.x, np.full(4, 0.3))


def test_repair_is_applied_to_every_candidate() -> None:
    seen: list[np.ndarray] = []

    def cost(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return sphere(x - np.array([-0.5, 0.0, 0.5]))

    cfg = ABCConfig(colony_size=10, limit=10, max_cycles=100)
    res = run(cost, 3, 1.0, cfg, 0, x0=np.array([0.9, 0.0, -0.9]), repair=lambda x: np.sort(x, 1))
    assert all(np.all(np.diff(x, axis=1) >= 0.0) for x in seen)
    np.testing.assert_allclose(res.x, [-0.5, 0.0, 0.5], atol=1e-2)


def test_fitness() -> None:
    np.testing.assert_allclose(fitness(np.array([0.0, 1.0, 3.0, -2.0])), [1.0, 0.5, 0.25, 3.0])


def test_nan_cost_counts_as_infinite() -> None:
    cfg = ABCConfig(colony_size=6, limit=5, max_cycles=30)
    res = run(lambda x: np.where(x[:, 0] > 0.0, np.nan, sphere(x)), 2, 1.0, cfg, 0)
    assert np.isfinite(res.cost) and res.x[0] <= 0.0


@pytest.mark.parametrize(
    "kwargs", [{"colony_size": 0}, {"colony_size": 1}, {"limit": 0}, {"max_cycles": -3}]
)
def test_bad_config(kwargs: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        ABCConfig(**kwargs)


def test_bad_inputs() -> None:
    cfg = ABCConfig(colony_size=4, limit=2, max_cycles=2)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="lower/upper"):
        abc_minimize(sphere, np.zeros(2), np.zeros(3), cfg, rng)
    with pytest.raises(ValueError, match="lower/upper"):
        abc_minimize(sphere, np.ones(2), np.zeros(2), cfg, rng)
    with pytest.raises(ValueError, match="cost"):
        abc_minimize(lambda x: np.zeros(1), np.zeros(2), np.ones(2), cfg, rng)


def test_all_infinite_costs_still_return_a_source() -> None:
    cfg = ABCConfig(colony_size=5, limit=3, max_cycles=4)
    res = run(lambda x: np.full(x.shape[0], np.inf), 2, 1.0, cfg, 0)
    assert res.x.shape == (2,) and res.cost == np.inf
