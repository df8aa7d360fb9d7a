"""Artificial Bee Colony (ABC) minimizer over a bounded box (paper Eqs. 23-24).

The colony holds SN food sources (candidate solutions). Each cycle has three phases:

1. Employed bees: every source i tries one neighbour v_i that differs from x_i in one random
   dimension j, v_ij = x_ij + φ_ij (x_ij - x_kj) with φ_ij uniform in [-1, 1] and k ≠ i a random
   other source (Eq. 24 with its j index restored), clipped to the box; greedy selection keeps
   the better of x_i and v_i.
2. Onlooker bees: SN onlookers choose sources with probability proportional to the fitness
   fit = 1/(1+f) for f >= 0 and 1 + |f| for f < 0, and make the same move.
3. Scouts: a source not improved in `limit` trials is abandoned and replaced by a uniform
   random point of the box (Eq. 23). Every such source is replaced in the cycle it tires (the
   original algorithm replaces at most one per cycle); the best source ever seen is memorized,
   so abandoning it loses nothing.

An optional repair map turns every new candidate into a canonical equivalent before it is
evaluated (for example sorting interchangeable blocks of variables), so that dimension j means
the same thing in every source and Eq. 24 mixes like with like.

All bees of a phase are moved and evaluated together: `cost` receives the whole batch (P, D)
and returns (P,) costs, so one call per phase evaluates the colony.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mecanav.bounds import bounded, check_bounds

CostFunction = Callable[[np.ndarray], np.ndarray]
"""Batch cost: population (P, D) -> costs (P,)."""
RepairFunction = Callable[[np.ndarray], np.ndarray]
"""Batch map of candidates (P, D) to canonical equivalents in the box (P, D)."""


@dataclass(frozen=True)
class ABCConfig:
    """Colony size and budget of the ABC minimizer.

    Each cycle costs 2·colony_size evaluations plus one per scout; the initial colony costs
    colony_size.
    """

    colony_size: int = bounded(40, "[2, 10000]")
    """SN: number of food sources (= employed bees = onlooker bees)."""
    limit: int = bounded(50, "[1, 1000000]")
    """Failed trials after which a source is abandoned to a scout."""
    max_cycles: int = bounded(300, "[1, 1000000]")
    """MCN: number of cycles."""

    def __post_init__(self) -> None:
        for name in ("colony_size", "limit", "max_cycles"):
            value = getattr(self, name)
            if value <= 0:
                raise ValueError(f"{name}: must be > 0 (got {value})")
        if self.colony_size < 2:
            raise ValueError(f"colony_size: must be >= 2 (got {self.colony_size})")
        check_bounds(self)


@dataclass(frozen=True)
class ABCResult:
    """Best source found by `abc_minimize`."""

    x: np.ndarray
    """Best decision vector (D,)."""
    cost: float
    """Its cost."""
    history: np.ndarray
    """Best cost after each cycle (max_cycles,), non-increasing."""
    evaluations: int
    """Number of cost evaluations (rows passed to `cost`)."""


@dataclass
class _Colony:
    """Mutable colony state: sources, their costs and failed-trial counters."""

    x: np.ndarray
    f: np.ndarray
    trials: np.ndarray
    evaluations: int = 0
    best_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    best_f: float = np.inf

    def remember_best(self) -> None:
        """Memorize the best source seen so far (it survives abandonment)."""
        i = int(np.argmin(self.f))
        if self.f[i] < self.best_f or self.best_x.size == 0:
            self.best_f = float(self.f[i])
            self.best_x = self.x[i].copy()


def fitness(f: np.ndarray) -> np.ndarray:
    """ABC fitness: 1/(1+f) for f >= 0, 1+|f| for f < 0 (larger is better)."""
    f = np.asarray(f, dtype=float)
    return np.where(f >= 0.0, 1.0 / (1.0 + np.abs(f)), 1.0 + np.abs(f))


@dataclass(frozen=True)
class _Search:
    """What every phase needs: the cost, the box, the repair map and the random generator."""

    cost: CostFunction
    lower: np.ndarray
    upper: np.ndarray
    rng: np.random.Generator
    repair: RepairFunction | None = None

    def evaluate(self, x: np.ndarray, colony: _Colony) -> np.ndarray:
        """Evaluate a batch with one cost call, check its shape and count the evaluations."""
        values = np.asarray(self.cost(x), dtype=float).reshape(-1)
        if values.shape[0] != x.shape[0]:
            raise ValueError(f"cost: returned {values.shape[0]} values for {x.shape[0]} rows")
        colony.evaluations += x.shape[0]
        return np.where(np.isnan(values), np.inf, values)

    def canonical(self, x: np.ndarray) -> np.ndarray:
        """Apply the repair map (if any) to a batch of candidates."""
        return x if self.repair is None else np.asarray(self.repair(x), dtype=float)

    def uniform(self, n: int) -> np.ndarray:
        """Eq. 23: n points uniform in the box, shape (n, D), repaired."""
        u = self.rng.random((n, self.lower.shape[0]))
        return self.canonical(self.lower + u * (self.upper - self.lower))

    def neighbours(self, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Eq. 24 for the sources idx: one random dimension j each, partner k ≠ i, clipped."""
        sn, d = x.shape
        n = idx.shape[0]
        k = self.rng.integers(0, sn - 1, size=n)
        k = k + (k >= idx)
        j = self.rng.integers(0, d, size=n)
        phi = self.rng.uniform(-1.0, 1.0, size=n)
        v = x[idx].copy()
        rows = np.arange(n)
        moved = x[idx, j] + phi * (x[idx, j] - x[k, j])
        v[rows, j] = np.clip(moved, self.lower[j], self.upper[j])
        return self.canonical(v)


def _employed_phase(colony: _Colony, search: _Search) -> None:
    """Every source tries one neighbour; greedy selection."""
    v = search.neighbours(colony.x, np.arange(colony.x.shape[0]))
    fv = search.evaluate(v, colony)
    better = fv < colony.f
    colony.x[better], colony.f[better] = v[better], fv[better]
    colony.trials = np.where(better, 0, colony.trials + 1)


def _onlooker_phase(colony: _Colony, search: _Search) -> None:
    """SN onlookers pick sources by fitness and try neighbours, all from the same colony state.

    Several onlookers may pick one source; it keeps the best of their candidates if that improves
    it, and its trial counter grows by the number of onlookers that chose it otherwise.
    """
    sn = colony.x.shape[0]
    fit = fitness(colony.f)
    total = fit.sum()
    p = fit / total if np.isfinite(total) and total > 0.0 else None  # all +inf: choose uniformly
    idx = search.rng.choice(sn, size=sn, p=p)
    v = search.neighbours(colony.x, idx)
    fv = search.evaluate(v, colony)
    order = np.lexsort((fv, idx))
    sources, first = np.unique(idx[order], return_index=True)
    best = order[first]
    better = fv[best] < colony.f[sources]
    winners, rows = sources[better], best[better]
    colony.x[winners], colony.f[winners] = v[rows], fv[rows]
    colony.trials += np.bincount(idx, minlength=sn)
    colony.trials[winners] = 0


def _scout_phase(colony: _Colony, search: _Search, limit: int) -> None:
    """Replace every source not improved in `limit` trials by a uniform point (Eq. 23)."""
    tired = np.flatnonzero(colony.trials >= limit)
    if tired.size == 0:
        return
    fresh = search.uniform(tired.size)
    colony.x[tired] = fresh
    colony.f[tired] = search.evaluate(fresh, colony)
    colony.trials[tired] = 0


def _initial_colony(search: _Search, sn: int, x0: np.ndarray | None) -> _Colony:
    """Uniform sources (Eq. 23), the first rows replaced by the seeds x0 (clipped, repaired)."""
    x = search.uniform(sn)
    if x0 is not None:
        seeds = np.atleast_2d(np.asarray(x0, dtype=float))[:sn]
        x[: seeds.shape[0]] = search.canonical(np.clip(seeds, search.lower, search.upper))
    colony = _Colony(x=x, f=np.zeros(sn), trials=np.zeros(sn, dtype=int))
    colony.f = search.evaluate(x, colony)
    colony.remember_best()
    return colony


def _check_box(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate the box bounds and return them as 1-D float arrays."""
    lower = np.asarray(lower, dtype=float).reshape(-1)
    upper = np.asarray(upper, dtype=float).reshape(-1)
    if lower.shape != upper.shape or lower.size == 0:
        raise ValueError(f"lower/upper: need equal non-empty shapes ({lower.shape}, {upper.shape})")
    if not np.all(np.isfinite(lower) & np.isfinite(upper) & (upper >= lower)):
        raise ValueError("lower/upper: need finite bounds with upper >= lower")
    return lower, upper


def abc_minimize(
    cost: CostFunction,
    lower: np.ndarray,
    upper: np.ndarray,
    config: ABCConfig,
    rng: np.random.Generator,
    x0: np.ndarray | None = None,
    repair: RepairFunction | None = None,
) -> ABCResult:
    """Minimize a batch cost over the box [lower, upper] with the Artificial Bee Colony.

    Args:
        cost: Batch cost, population (P, D) -> costs (P,); NaN counts as +inf.
        lower: Lower bounds (D,).
        upper: Upper bounds (D,).
        config: Colony size, abandonment limit and number of cycles.
        rng: Source of all randomness.
        x0: Optional seed source (D,) (or several, (n, D)) placed in the initial colony.
        repair: Optional batch map of candidates to canonical equivalents inside the box,
            applied to every candidate before evaluation.

    Returns:
        The best source seen, its cost, the best cost after each cycle and the number of
        evaluations.
    """
    lower, upper = _check_box(lower, upper)
    search = _Search(cost=cost, lower=lower, upper=upper, rng=rng, repair=repair)
    colony = _initial_colony(search, config.colony_size, x0)
    history = np.empty(config.max_cycles)
    for cycle in range(config.max_cycles):
        _employed_phase(colony, search)
        _onlooker_phase(colony, search)
        colony.remember_best()
        _scout_phase(colony, search, config.limit)
        colony.remember_best()
        history[cycle] = colony.best_f
    return ABCResult(
        x=colony.best_x.copy(),
        cost=colony.best_f,
        history=history,
        evaluations=colony.evaluations,
    )
