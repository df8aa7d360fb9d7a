"""Collision-free path between two points by ABC over via-points (paper Section 5, Eqs. 21-24).

The decision vector holds V via-points (x, y) between start and goal; the path is the polyline
start -> via-points -> goal. Its cost is

    cost = w_length · f1 + w_smoothness · f2 + penalty

with f1 the total length (Eq. 21), f2 the total turning Σ |Δheading| at the interior vertices,
and a penalty wherever any point of any segment comes closer to an obstacle centre than
obstacle radius + robot radius + clearance (the inflated radius). The penalty uses the exact
point-to-segment distance from every obstacle centre, for the whole population × segments ×
obstacles at once; each intruding segment-obstacle pair costs a fixed amount plus an amount
proportional to its depth, so any intrusion outweighs any length saving and deeper ones cost
more. The cost is in metres-equivalent (w_length = 1).

The colony starts from the straight line, a quarter of sideways-bowed lines and uniform random
sources (Eq. 23); via-points are kept sorted along the start -> goal axis (see
`PathProblem.repair`). The exact shortest length with the same inflation (visibility.py) is
reported beside every plan as a yardstick; it is never used to guide the search.

About f2: Eq. 22 as printed sums arctan of the segment slopes, Σ arctan(Δy/Δx). That is a sum of
headings, not of heading changes: a straight path at 30° scores N·30° while a zig-zag of
alternating ±30° headings scores 0, so it rewards wiggles that cancel; it also depends on the
direction of travel (a path along +x scores 0, the same path along +y scores ±N·90°), and arctan
of a slope folds headings θ and θ + π together and blows up at Δx = 0. A smoothness term must be
invariant to rotation and be zero exactly for a straight line, so f2 here is the sum of the
unsigned turning angles between consecutive segments, each in [0, π].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.bounds import bounded, check_bounds
from mecanav.planning.abc import ABCConfig, abc_minimize
from mecanav.planning.visibility import segment_point_distance, shortest_path_length


@dataclass(frozen=True)
class PlannerConfig:
    """ABC budget and path-cost weights of `plan_path` (lengths in metres, angles in radians)."""

    colony_size: int = bounded(40, "[2, 10000]")
    """SN: number of food sources."""
    limit: int = bounded(50, "[1, 1000000]")
    """Failed trials before a source is abandoned to a scout."""
    max_cycles: int = bounded(1000, "[1, 1000000]")
    """MCN: number of ABC cycles (1000 cycles of 40 sources: about 80,000 evaluations)."""
    via_points: int = bounded(6, "[1, 1000]")
    """V: number of free via-points between start and goal (enough to wrap several obstacles)."""
    w_length: float = bounded(1.0, "(0, 1000000]")
    """Weight of f1, the path length (dimensionless: the cost is in metres-equivalent)."""
    w_smoothness: float = bounded(0.03, "[0, 1000000]", "m/rad")
    """Weight of f2, the total turning [m/rad]: a tie-breaker that must not pull the path far
    from the shortest (0.03 m per radian of turning)."""
    clearance_m: float = bounded(0.10, "[0, 100]", "m")
    """Wanted edge-to-edge gap between the robot body and every obstacle [m]."""
    seed: int = bounded(0, "[0, 9223372036854775807]")
    """Seed of the planner's random generator."""
    resample_spacing_m: float = bounded(0.05, "[0.0001, 100]", "m")
    """Largest spacing of the resampled path handed to a tracker [m]."""
    penalty_per_m: float = bounded(100.0, "(0, 1000000000]", "1/m")
    """Cost per metre of intrusion depth (inflated radius - segment distance), summed over
    segment-obstacle pairs."""
    penalty_per_hit: float = bounded(10.0, "(0, 1000000000]")
    """Fixed penalty per intruding segment-obstacle pair (makes any intrusion expensive)."""
    box_margin_m: float = bounded(0.3, "[0, 10000]", "m")
    """Via-point box: bounding box of start, goal and inflated obstacles grown by this [m]."""
    order_via_points: bool = True
    """Keep via-points sorted by their projection on the start -> goal axis (see PathProblem)."""

    def __post_init__(self) -> None:
        for name in (
            "colony_size",
            "limit",
            "max_cycles",
            "via_points",
            "w_length",
            "resample_spacing_m",
            "penalty_per_m",
            "penalty_per_hit",
        ):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0 (got {value})")
        for name in ("w_smoothness", "clearance_m", "box_margin_m"):
            value = getattr(self, name)
            if not value >= 0:
                raise ValueError(f"{name}: must be >= 0 (got {value})")
        if self.colony_size < 2:
            raise ValueError(f"colony_size: must be >= 2 (got {self.colony_size})")
        check_bounds(self)

    def abc(self) -> ABCConfig:
        """The ABC part of this configuration."""
        return ABCConfig(colony_size=self.colony_size, limit=self.limit, max_cycles=self.max_cycles)


@dataclass(frozen=True)
class PlanResult:
    """A planned path and how it scores."""

    waypoints: np.ndarray
    """(W, 2) polyline vertices: start, kept via-points, goal [m]."""
    path: np.ndarray
    """(M, 2) the same polyline resampled at <= resample_spacing_m, vertices kept [m]."""
    length_m: float
    """f1: total length [m]."""
    smoothness_rad: float
    """f2: total turning Σ |Δheading| [rad]."""
    min_clearance_m: float
    """Smallest edge-to-edge gap robot body - obstacle along the path [m]; inf with none."""
    cost: float
    """Cost of the returned path."""
    evaluations: int
    """Number of cost evaluations spent."""
    history: np.ndarray
    """Best cost after each ABC cycle; empty when no search was needed."""
    yardstick_length_m: float
    """Exact shortest length with the same inflation (visibility graph) [m]; nan if undefined."""
    feasible: bool
    """True if no part of the path is closer than the clearance to any obstacle."""


@dataclass(frozen=True)
class PathProblem:
    """Batch cost of via-point vectors for one start, goal and obstacle set."""

    start: np.ndarray
    """(2,) start [m]."""
    goal: np.ndarray
    """(2,) goal [m]."""
    centres: np.ndarray
    """(K, 2) obstacle centres [m]."""
    inflated: np.ndarray
    """(K,) obstacle radius + robot radius + clearance [m]."""
    config: PlannerConfig

    def repair(self, population: np.ndarray) -> np.ndarray:
        """Sort each candidate's via-points by their projection on the start -> goal axis.

        The polyline visits its via-points in that order, so a uniform random candidate
        (Eq. 23) is a forward-going path instead of a zig-zag, and dimension j of every source
        refers to the j-th via-point along the way, which is what Eq. 24 combines. Paths that
        must double back along the axis cannot be represented (`order_via_points=False` lifts
        this).
        """
        p = population.shape[0]
        via = population.reshape(p, -1, 2)
        axis = self.goal - self.start
        order = np.argsort((via - self.start) @ axis, axis=1, kind="stable")
        return np.take_along_axis(via, order[..., None], axis=1).reshape(p, -1)

    def polylines(self, population: np.ndarray) -> np.ndarray:
        """(P, 2V) decision vectors -> (P, V+2, 2) polylines start, via-points, goal."""
        p = population.shape[0]
        via = population.reshape(p, -1, 2)
        ends = np.broadcast_to(self.start, (p, 1, 2)), np.broadcast_to(self.goal, (p, 1, 2))
        return np.concatenate([ends[0], via, ends[1]], axis=1)

    def penalty(self, points: np.ndarray) -> np.ndarray:
        """(P, N, 2) polylines -> (P,) intrusion penalty over all segment-obstacle pairs."""
        depth = self.inflated - self.segment_distances(points)
        hit = depth > 0.0
        cfg = self.config
        return np.sum(np.where(hit, cfg.penalty_per_hit + cfg.penalty_per_m * depth, 0.0), (1, 2))

    def segment_distances(self, points: np.ndarray) -> np.ndarray:
        """(P, N, 2) polylines -> (P, N-1, K) exact distance from each segment to each centre."""
        a = points[:, :-1, None, :]
        b = points[:, 1:, None, :]
        return segment_point_distance(a, b, self.centres[None, None, :, :])

    def cost(self, population: np.ndarray) -> np.ndarray:
        """(P, 2V) decision vectors -> (P,) costs."""
        return self.polyline_cost(self.polylines(population))

    def polyline_cost(self, points: np.ndarray) -> np.ndarray:
        """(P, N, 2) polylines -> (P,) costs."""
        cfg = self.config
        return (
            cfg.w_length * path_length(points)
            + cfg.w_smoothness * total_turning(points)
            + self.penalty(points)
        )

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box for the via-points: start, goal and inflated obstacles, grown by the margin."""
        pts = np.vstack([self.start, self.goal])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        if self.centres.size:
            lo = np.minimum(lo, (self.centres - self.inflated[:, None]).min(axis=0))
            hi = np.maximum(hi, (self.centres + self.inflated[:, None]).max(axis=0))
        lo, hi = lo - self.config.box_margin_m, hi + self.config.box_margin_m
        v = self.config.via_points
        return np.tile(lo, v), np.tile(hi, v)


def path_length(points: np.ndarray) -> np.ndarray:
    """Eq. 21: total length of polylines (..., N, 2) -> (...) [m]."""
    return np.sum(np.linalg.norm(np.diff(points, axis=-2), axis=-1), axis=-1)


def total_turning(points: np.ndarray) -> np.ndarray:
    """f2: Σ |wrapped heading change| at interior vertices of polylines (..., N, 2) -> (...) [rad].

    Each turn is atan2(|u × w|, u · w) for consecutive segments u, w, which equals the wrapped
    heading change in [0, π] and is 0 when a segment has zero length.
    """
    seg = np.diff(points, axis=-2)
    u, w = seg[..., :-1, :], seg[..., 1:, :]
    cross = u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]
    dot = np.sum(u * w, axis=-1)
    return np.sum(np.arctan2(np.abs(cross), dot), axis=-1)


def resample_polyline(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """Split every segment into equal pieces no longer than spacing_m; vertices are kept.

    Args:
        points: Polyline (N, 2) [m].
        spacing_m: Largest distance between consecutive output points [m].

    Returns:
        (M, 2) polyline with the same geometry as `points`.
    """
    seg = np.diff(points, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / spacing_m).astype(int))
    owner = np.repeat(np.arange(seg.shape[0]), n)
    frac = np.concatenate([np.arange(k) / k for k in n])
    return np.vstack([points[owner] + frac[:, None] * seg[owner], points[-1:]])


def initial_sources(problem: PathProblem, rng: np.random.Generator) -> np.ndarray:
    """Seed candidates: the straight line and colony_size // 4 sideways-bowed lines, (n, 2V).

    The bowed candidates push the straight line's evenly spaced via-points sideways by a random
    offset (up to half the box size, tapering to the ends) plus jitter. They give the colony
    ordered paths on both sides of the obstacles; the rest of the colony is uniform (Eq. 23).

    Args:
        problem: The path problem.
        rng: Random generator.

    Returns:
        Seed decision vectors (n, 2V) [m].
    """
    v = problem.config.via_points
    n_random = problem.config.colony_size // 4
    t = np.arange(1, v + 1) / (v + 1)
    line = problem.start + t[:, None] * (problem.goal - problem.start)
    seeds = [line.reshape(1, -1)]
    if n_random > 0:
        axis = problem.goal - problem.start
        normal = np.array([-axis[1], axis[0]]) / max(np.linalg.norm(axis), 1e-12)
        lo, hi = problem.bounds()
        reach = 0.5 * float(np.max(hi - lo))
        offsets = rng.uniform(-reach, reach, (n_random, 1)) * np.sin(np.pi * t)[None, :]
        jitter = rng.normal(0.0, 0.1 * reach, (n_random, v, 1))
        bowed = line[None] + (offsets[..., None] + jitter) * normal
        seeds.append(bowed.reshape(n_random, -1))
    return np.vstack(seeds)


def _prune(problem: PathProblem, points: np.ndarray, tol_rad: float = 1e-3) -> np.ndarray:
    """Drop via-points with (almost) no turn as long as the path stays as clear as before."""
    base = float(problem.penalty(points[None])[0])
    pts = points
    changed = True
    while changed and pts.shape[0] > 2:
        changed = False
        turns = total_turning_each(pts)
        for i in np.argsort(turns):
            if turns[i] > tol_rad:
                break
            trial = np.delete(pts, i + 1, axis=0)
            if problem.penalty(trial[None])[0] <= base:
                pts, changed = trial, True
                break
    return pts


def total_turning_each(points: np.ndarray) -> np.ndarray:
    """Unsigned turn [rad] at each interior vertex of a polyline (N, 2) -> (N-2,)."""
    seg = np.diff(points, axis=0)
    u, w = seg[:-1], seg[1:]
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    return np.arctan2(np.abs(cross), np.sum(u * w, axis=1))


def _yardstick(start: np.ndarray, goal: np.ndarray, problem: PathProblem) -> float:
    """Exact shortest length with the same inflation; nan if start/goal is inside a margin."""
    circles = np.column_stack([problem.centres, problem.inflated])
    try:
        return shortest_path_length(start, goal, circles)
    except ValueError:
        return float("nan")


def _result(
    problem: PathProblem,
    points: np.ndarray,
    search: tuple[int, np.ndarray],
    yardstick: float,
) -> PlanResult:
    """Score a final polyline and pack it into a PlanResult."""
    if problem.centres.shape[0]:
        d = problem.segment_distances(points[None])[0]
        clearance = float(np.min(d - problem.inflated + problem.config.clearance_m))
        feasible = bool(np.all(d >= problem.inflated[None, :]))
    else:
        clearance, feasible = float("inf"), True
    return PlanResult(
        waypoints=points,
        path=resample_polyline(points, problem.config.resample_spacing_m),
        length_m=float(path_length(points)),
        smoothness_rad=float(total_turning(points)),
        min_clearance_m=clearance,
        cost=float(problem.polyline_cost(points[None])[0]),
        evaluations=search[0],
        history=search[1],
        yardstick_length_m=yardstick,
        feasible=feasible,
    )


def build_problem(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray,
    robot_radius_m: float,
    config: PlannerConfig,
) -> PathProblem:
    """Validate the inputs of `plan_path` and build its cost problem.

    Args:
        start: Start position (2,) [m].
        goal: Goal position (2,) [m].
        obstacles: Circular obstacles (K, 3) rows (x, y, radius) [m]; K may be 0.
        robot_radius_m: Robot body radius [m].
        config: Planner configuration (clearance, weights, via-point count).

    Returns:
        The path problem (batch cost, bounds, polylines).

    Raises:
        ValueError: On malformed inputs, a negative robot radius or a non-positive obstacle radius.
    """
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if not robot_radius_m >= 0:
        raise ValueError(f"robot_radius_m: must be >= 0 (got {robot_radius_m})")
    if not np.all(obstacles[:, 2] > 0):
        raise ValueError("obstacles: every radius must be > 0")
    if not (np.all(np.isfinite(obstacles)) and np.all(np.isfinite(start + goal))):
        raise ValueError("start, goal and obstacles must be finite")
    return PathProblem(
        start=start,
        goal=goal,
        centres=obstacles[:, :2],
        inflated=obstacles[:, 2] + robot_radius_m + config.clearance_m,
        config=config,
    )


def finish_plan(
    problem: PathProblem, x: np.ndarray, evaluations: int, history: np.ndarray
) -> PlanResult:
    """Turn a best decision vector into a PlanResult (prune, resample, score, yardstick).

    Args:
        problem: The path problem that was optimized.
        x: Best decision vector (2V,) [m].
        evaluations: Cost evaluations spent to find it.
        history: Best cost per cycle (or generation).

    Returns:
        The scored plan; `feasible` tells whether it keeps the clearance everywhere.
    """
    points = _prune(problem, problem.polylines(np.asarray(x, dtype=float)[None])[0])
    yardstick = _yardstick(problem.start, problem.goal, problem)
    return _result(problem, points, (int(evaluations), np.asarray(history)), yardstick)


def plan_path(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray,
    robot_radius_m: float,
    config: PlannerConfig,
) -> PlanResult:
    """Plan a short, smooth, collision-free polyline from start to goal with ABC.

    The colony starts from the straight line, a quarter of sideways-bowed lines and uniform
    random sources (Eq. 23); ABC does the search.

    Args:
        start: Start position (2,) [m].
        goal: Goal position (2,) [m].
        obstacles: Circular obstacles (K, 3) rows (x, y, radius) [m]; K may be 0.
        robot_radius_m: Robot body radius [m].
        config: ABC budget, cost weights, clearance and seed.

    Returns:
        The best path found. `feasible` is False if it still comes closer than the clearance to
        an obstacle (no silent pretending). Without obstacles the path is the straight segment.

    Raises:
        ValueError: On malformed inputs (see `build_problem`).
    """
    problem = build_problem(start, goal, obstacles, robot_radius_m, config)
    if problem.centres.shape[0] == 0:
        line = np.stack([problem.start, problem.goal])
        return _result(problem, line, (0, np.zeros(0)), float(path_length(line)))
    rng = np.random.default_rng(config.seed)
    lower, upper = problem.bounds()
    seeds = initial_sources(problem, rng)
    repair = problem.repair if config.order_via_points else None
    res = abc_minimize(problem.cost, lower, upper, config.abc(), rng, x0=seeds, repair=repair)
    return finish_plan(problem, res.x, res.evaluations, res.history)
