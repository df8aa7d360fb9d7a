"""A benchmark batch: a pure function from a :class:`BatchSpec` to the rows of its episodes.

A batch is some episodes of one family, run with one avoidance method and one tracker. The
worker that runs it redraws the episodes from (family, options, seed, index), so a spec is a
few plain values that any process or cluster worker can take. The episodes and their
obstacle-free twins run as one simulator batch (one per group of worlds that can share a
batch, see :func:`mecanav.scenario.build.batch_key`); the twin of an episode is the same
scenario without obstacles, with seed 0, so equal twins are simulated once. World i of a
simulator batch does not depend on the others, so a row never depends on which episodes
shared its batch, or where it ran.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mecanav.bench.config import canonical_json, method_overrides, short_hash
from mecanav.metrics.episode import EPISODE_CHANNELS, episode_metrics
from mecanav.scenario.build import batch_key, build_batch
from mecanav.scenario.config import Scenario
from mecanav.scenario.families import Episode, make_family
from mecanav.scenario.overrides import Overrides, apply_overrides, with_methods
from mecanav.sim.recording import Recording
from mecanav.sim.simulator import run

KEY_COLUMNS = (
    "family", "episode", "params_hash", "method", "perception", "options_hash", "method_hash",
    "seed",
)  # fmt: skip
"""The columns that identify a row: re-running a command computes only the missing keys."""
EXAMPLE_EPISODES = 3
"""Episodes 0..EXAMPLE_EPISODES-1 of each family keep their trajectories for the report."""
RECORDED = EPISODE_CHANNELS
"""The channels an episode's run records: what its metrics and example trajectory read (the
trajectory reads ``state`` and ``obstacles``)."""

TRAJECTORY_STEP_S = 0.1
"""Sampling interval of a kept trajectory [s]."""
TRAJECTORY_DECIMALS = 3
"""Decimals of a kept trajectory's coordinates (millimetres)."""


@dataclass(frozen=True)
class BatchSpec:
    """Episodes ``indices`` of one family, run with one method and one tracker."""

    family: str
    options: Any
    """The family's options object."""
    options_hash: str
    method: str
    perception: str
    seed: int
    indices: tuple[int, ...]
    overrides: Overrides = field(default_factory=dict)
    """Scenario overrides of the command (avoidance keys the method lacks are dropped)."""
    method_hash: str = ""
    """Hash of the method's and the tracker's resolved settings (:func:`method_hash`)."""


@dataclass
class BatchResult:
    """The rows of a batch's episodes and the trajectories kept for examples."""

    rows: list[dict[str, Any]]
    trajectories: list[dict[str, Any]]


def episode_scenario(episode: Episode, spec: BatchSpec) -> Scenario:
    """An episode's scenario with the batch's method, tracker and overrides, every channel kept."""
    scenario = with_methods(episode.scenario, spec.method, spec.perception)
    scenario = apply_overrides(scenario, method_overrides(spec.overrides, spec.method))
    sim = dataclasses.replace(scenario.simulation, record=True)
    return dataclasses.replace(scenario, simulation=sim)


def method_hash(episode: Episode, spec: BatchSpec) -> str:
    """Hash of what the batch's method and tracker run with in ``episode``: the resolved
    avoidance, perception, controller and health settings, defaults included, so that rows
    computed with other defaults are never taken for this command's."""
    s = episode_scenario(episode, spec)
    return short_hash(repr((s.avoidance, s.perception, s.controller, s.health)))


def twin_scenario(scenario: Scenario) -> Scenario:
    """The obstacle-free run an episode is compared with: no obstacles, seed 0."""
    from mecanav.scenario.build import obstacle_free_twin

    twin = obstacle_free_twin(scenario)
    return dataclasses.replace(
        twin, name="twin", simulation=dataclasses.replace(twin.simulation, seed=0)
    )


def _group_key(s: Scenario) -> tuple:
    """Scenarios with equal keys run in one simulator batch."""
    return (batch_key(s), dataclasses.replace(s.simulation, seed=0))


PartProgress = Callable[[float], None]
"""Called now and then while a batch runs with the share of its work done so far [0, 1]."""


def simulate_worlds(
    worlds: list[Scenario], progress: PartProgress | None = None
) -> list[tuple[Recording, np.ndarray]]:
    """Each scenario's run (one world, cut at arrival) and its reference's vertices (P, 2),
    batched where they can share a batch; ``progress`` is told the share of the worlds'
    simulated time done (each group's clock against its time limit).

    The vertices are read from the whole batch's recording: ``Recording.world`` takes any
    meta array whose length is the number of worlds for a per-world one, a 2-point path in a
    2-world batch included.
    """
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(worlds):
        groups.setdefault(_group_key(s), []).append(i)
    out: list[tuple[Recording, np.ndarray] | None] = [None] * len(worlds)
    done = 0
    for members in groups.values():
        scenarios = [worlds[i] for i in members]
        tick = _group_progress(progress, done, len(members), len(worlds))
        rec = run(build_batch(scenarios), scenarios[0].simulation, tick, channels=RECORDED)
        done += len(members)
        points = np.asarray(rec.meta["reference_points_m"])
        for j, i in enumerate(members):
            out[i] = (rec.world(j), points)
    return out  # type: ignore[return-value]


def _group_progress(
    progress: PartProgress | None, before: int, size: int, total: int
) -> Callable[[float, float], None] | None:
    """A simulator progress callback telling ``progress`` the batch's share done, for a
    group of ``size`` of its ``total`` worlds run after ``before`` others (about 20 calls
    per group)."""
    if progress is None:
        return None
    last = [-1.0]

    def tick(t_s: float, horizon_s: float) -> None:
        part = min(t_s / horizon_s, 1.0) if horizon_s > 0 else 1.0
        if part - last[0] >= 0.05:
            last[0] = part
            progress((before + size * part) / total)

    return tick


def _index_of(items: list[Scenario], item: Scenario) -> int:
    """Index of ``item`` in ``items``, appended if absent."""
    for i, other in enumerate(items):
        if other == item:
            return i
    items.append(item)
    return len(items) - 1


def trajectory(rec: Recording, path_m: np.ndarray) -> dict[str, Any]:
    """A run's robot and obstacle positions every TRAJECTORY_STEP_S, and its path's vertices
    ``path_m`` (P, 2), for example figures."""
    step = max(1, round(TRAJECTORY_STEP_S / float(rec.meta["control_period_s"])))
    ticks = np.unique(np.append(np.arange(0, len(rec.t), step), len(rec.t) - 1))
    robot = rec.channels["state"][ticks, 0, :2]
    obstacles: list[Any] = []
    radii: list[float] = []
    if "obstacles" in rec.channels and rec.channels["obstacles"].shape[2]:
        active = np.asarray(rec.meta["obstacle_active"])[0]
        radius = np.asarray(rec.meta["obstacle_radius_m"])[0]
        pos = rec.channels["obstacles"][ticks, 0]
        obstacles = [
            np.round(pos[:, k], TRAJECTORY_DECIMALS).tolist() for k in np.flatnonzero(active)
        ]
        radii = [float(radius[k]) for k in np.flatnonzero(active)]
    return {
        "step_s": step * float(rec.meta["control_period_s"]),
        "robot_m": np.round(robot, TRAJECTORY_DECIMALS).tolist(),
        "robot_radius_m": float(rec.meta["robot_radius_m"]),
        "obstacles_m": obstacles,
        "obstacle_radius_m": radii,
        "path_m": np.round(path_m, TRAJECTORY_DECIMALS).tolist(),
    }


def _row(spec: BatchSpec, index: int, episode: Episode, metrics: dict[str, Any]) -> dict[str, Any]:
    params_json = canonical_json(episode.params)
    p = episode.params
    return {
        "family": spec.family,
        "episode": index,
        "params_hash": short_hash(params_json),
        "method": spec.method,
        "perception": spec.perception,
        "options_hash": spec.options_hash,
        "method_hash": spec.method_hash,
        "seed": spec.seed,
        "params_json": params_json,
        "sim_seed": p["sim_seed"],
        "n_obstacles": p["n_obstacles"],
        "obstacle_speed_m_s": p["obstacle_speed_m_s"],
        "robot_speed_m_s": p["robot_speed_m_s"],
        "faster_than_robot": bool(p["faster_than_robot"]),
        "bearing_deg": p.get("bearing_deg"),
        **metrics,
    }


def run_batch(spec: BatchSpec, progress: PartProgress | None = None) -> BatchResult:
    """Run a batch's episodes and their twins; their rows and example trajectories
    (``progress``: told the share of the batch's work done, now and then)."""
    t0 = time.perf_counter()
    family = make_family(spec.family, spec.options)
    episodes = [family.episode(spec.seed, i) for i in spec.indices]
    worlds = [episode_scenario(e, spec) for e in episodes]
    twin_index = [_index_of(worlds, twin_scenario(s)) for s in list(worlds)]
    recs = simulate_worlds(worlds, progress)
    rows, trajectories = [], []
    for k, (index, episode) in enumerate(zip(spec.indices, episodes, strict=True)):
        (rec, path_m), (twin, _) = recs[k], recs[twin_index[k]]
        row = _row(spec, index, episode, episode_metrics(rec, twin))
        rows.append(row)
        if index < EXAMPLE_EPISODES:
            key = {c: row[c] for c in KEY_COLUMNS}
            trajectories.append(key | {"data": canonical_json(trajectory(rec, path_m))})
    wall = (time.perf_counter() - t0) / len(rows)
    for row in rows:
        row["wall_time_s"] = wall
    return BatchResult(rows, trajectories)
