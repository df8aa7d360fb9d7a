"""Checks and fixtures shared by the tests of the velocity-command avoidance methods.

``check_planner`` runs a method over random track tables and asserts what every method owes
the simulator: output shapes and modes, inputs and states left untouched, the same output
for the same input, and world i of a batch equal to world i run alone, bit for bit.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import re
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.metrics.run_metrics import summarize
from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracks, crossing_direction
from mecanav.planning.avoidance import PlannerContext, PlannerInput, make_planner
from mecanav.planning.reference import TimedPolyline
from mecanav.runner import simulate
from mecanav.scenario.config import Scenario, scenario_from_dict
from mecanav.scenario.families import Crossing, crossing_scenario
from mecanav.sensing.sonar import SonarLayout
from mecanav.types import AVOIDING, MODES, TRACKING

STRAIGHT = np.array([[0.0, 0.0], [8.0, 0.0]])


def context(points: np.ndarray = STRAIGHT, speed_m_s: float = 0.28) -> PlannerContext:
    """A planner context on a polyline with the paper's robot and sonar layout."""
    ref = TimedPolyline(np.asarray(points, dtype=float), speed_m_s=speed_m_s)
    return PlannerContext(ref, RobotParams(), SonarLayout.paper(), 0.02)


def tracks_table(
    position: np.ndarray, velocity: np.ndarray, valid: np.ndarray | None = None
) -> Tracks:
    """A mature track table (N, T) from positions and velocities (N, T, 2)."""
    n, k = position.shape[:2]
    valid = np.ones((n, k), dtype=bool) if valid is None else valid
    return Tracks(
        track_id=np.where(valid, np.arange(k)[None, :], -1),
        position_m=np.asarray(position, dtype=float),
        velocity_m_s=np.asarray(velocity, dtype=float),
        covariance=np.broadcast_to(np.diag([1e-4, 1e-4, 1e-4, 1e-4]), (n, k, 4, 4)).copy(),
        age_s=np.full((n, k), 2.0),
        n_readings=np.full((n, k), 10),
        last_seen_s=np.zeros((n, k)),
        direction=crossing_direction(velocity, np.broadcast_to([1.0, 0.0], (n, 2)), 0.05),
    )


def planner_input(
    ctx: PlannerContext,
    t_s: float,
    pose: np.ndarray,
    velocity: np.ndarray,
    tracks: Tracks | None,
    ranges: np.ndarray | None = None,
) -> PlannerInput:
    """The input of one tick for robots at ``pose`` (N, 3) moving at ``velocity`` (N, 3)."""
    n = pose.shape[0]
    base = ctx.reference.sample(np.full(n, t_s))
    return PlannerInput(
        t_s=t_s,
        pose=pose,
        velocity=velocity,
        base=base,
        base_dir=np.broadcast_to([1.0, 0.0], (n, 2)),
        tracks=tracks,
        ranges=ranges,
    )


def random_inputs(
    ctx: PlannerContext, n: int, k: int, ticks: int, rng: np.random.Generator
) -> list[PlannerInput]:
    """``ticks`` inputs of N robots near the path among K tracks within 0.3-2.5 m, some
    invalid slots, random echoes."""
    out = []
    pose = np.column_stack([rng.uniform(1, 5, n), rng.uniform(-0.2, 0.2, n), rng.normal(0, 0.1, n)])
    vel = np.column_stack([rng.uniform(0, 0.4, n), rng.uniform(-0.1, 0.1, n), np.zeros(n)])
    dist = rng.uniform(0.3, 2.5, (n, k))
    bearing = rng.uniform(-np.pi, np.pi, (n, k))
    pos = pose[:, None, :2] + dist[..., None] * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    ov = rng.uniform(-0.4, 0.4, (n, k, 2))
    valid = rng.random((n, k)) < 0.7
    for tick in range(ticks):
        dt = 0.02 * tick
        ranges = np.where(rng.random((n, 6)) < 0.5, rng.uniform(0.1, 3.0, (n, 6)), np.nan)
        pose_t = pose + dt * vel
        out.append(
            planner_input(
                ctx, 1.0 + dt, pose_t, vel, tracks_table(pos + dt * ov, ov, valid), ranges
            )
        )
    return out


def _arrays(obj: Any) -> list[np.ndarray]:
    """Every array held by a (nested) dataclass, tuple or array."""
    if isinstance(obj, np.ndarray):
        return [obj]
    if isinstance(obj, tuple | list):
        return [a for item in obj for a in _arrays(item)]
    if hasattr(obj, "__dataclass_fields__"):
        return [a for name in obj.__dataclass_fields__ for a in _arrays(getattr(obj, name))]
    return []


def _world(obj: Any, i: int) -> Any:
    """World i of a (nested) dataclass of arrays with a leading world axis, as a batch of 1."""
    if isinstance(obj, np.ndarray):
        return obj[i : i + 1].copy() if obj.ndim else obj
    if hasattr(obj, "__dataclass_fields__"):
        values = {name: _world(getattr(obj, name), i) for name in obj.__dataclass_fields__}
        return type(obj)(**values)
    return obj


def _equal(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b, strict=True)
    )


def check_planner(name: str, options: dict | None = None, n: int = 5, ticks: int = 8) -> None:
    """Assert the planner contract of ``name`` on random inputs (see the module docstring)."""
    ctx = context()
    planner = make_planner(name, options or {}, ctx)
    inputs = random_inputs(ctx, n, 6, ticks, np.random.default_rng(3))
    state = planner.init(n)
    outputs, states = [], [state]
    for inp in inputs:
        before_inp, before_state = copy.deepcopy(_arrays(inp)), copy.deepcopy(_arrays(state))
        state2, out = planner.plan(state, inp)
        assert _equal(_arrays(inp), before_inp), "plan mutated its input"
        assert _equal(_arrays(state), before_state), "plan mutated its state"
        again = planner.plan(state, inp)
        assert _equal(_arrays(again), _arrays((state2, out))), "same input, different output"
        for arr in (out.reference.pose, out.reference.velocity, out.reference.acceleration):
            assert arr.shape == (n, 3) and np.isfinite(arr).all()
        assert out.path_dir.shape == (n, 2)
        assert out.mode.shape == (n,) and out.mode.dtype == np.int8
        assert ((out.mode >= 0) & (out.mode < len(MODES))).all()
        assert out.progress_s is None or out.progress_s.shape == (n,)
        outputs.append(out)
        state = state2
        states.append(state)
    for i in range(n):  # world i alone equals world i of the batch, bit for bit
        alone = planner.init(1)
        for inp, out in zip(inputs, outputs, strict=True):
            alone, single = planner.plan(alone, _world(inp, i))
            assert _equal(_arrays(single), _arrays(_world(out, i))), f"world {i} depends on N"


def scenario(method: str, options: dict | None = None, **sections: Any) -> Scenario:
    """A short scenario (a straight 3 m path unless ``path`` is given) with kalman tracking."""
    data: dict[str, Any] = {
        "name": f"{method}_check",
        "path": {"shape": "polyline", "points_m": [[0.0, 0.0], [3.0, 0.0]]},
        "perception": {"method": "kalman"},
        "avoidance": {"method": method, **(options or {})},
    }
    data.update(sections)
    return scenario_from_dict(data)


DOCS = Path(__file__).resolve().parents[2] / "docs" / "methods"


def documented_options(page: str) -> dict[str, str]:
    """Option name -> default as written in the option tables of ``docs/methods/<page>``."""
    rows = re.findall(r"^\| `(\w+)` \| ([^|]+) \|", (DOCS / page).read_text(), re.MULTILINE)
    return {name: default.strip() for name, default in rows}


def check_doc_page(page: str, options: type, shared: tuple[type, ...] = ()) -> None:
    """The page's tables list each option of ``options`` that is not one of ``shared`` with
    the same default, with its default."""
    inherited = {f.name: f.default for cls in shared for f in dataclasses.fields(cls)}
    documented = documented_options(page)
    for f in dataclasses.fields(options):
        if f.name in inherited and inherited[f.name] == f.default:
            continue  # documented with the shared options
        assert f.name in documented, f"{page} does not list {f.name}"
        value = f.default
        text = str(value).lower() if isinstance(value, bool) else str(value)
        assert documented[f.name] == text, (
            f"{page}: {f.name} is {value}, page says {documented[f.name]}"
        )


FREE_PATH = {"shape": "polyline", "points_m": [[0.0, 0.0], [0.8, 0.0], [0.8, 0.5]]}
"""A short obstacle-free path with a corner."""


@functools.cache
def none_run_state() -> np.ndarray:
    """The recorded state of method ``none`` on FREE_PATH with kalman perception."""
    return simulate(scenario("none", path=FREE_PATH)).channels["state"]


def check_obstacle_free_run(method: str) -> None:
    """``method`` on FREE_PATH reaches the goal, tracking all the way, as ``none`` does."""
    rec = simulate(scenario(method, path=FREE_PATH))
    assert rec.reached_goal[0] and (rec.channels["mode"] == TRACKING).all()
    np.testing.assert_allclose(rec.channels["state"], none_run_state(), rtol=0, atol=1e-9)


def check_crossing_passed(method: str, options: dict | None = None) -> None:
    """``method`` gives way to an obstacle crossing a 2.4 m path on a collision course (kalman
    perception): it avoids, reaches the goal and keeps clear of the obstacle."""
    path = {"shape": "polyline", "points_m": [[0.0, 0.0], [2.4, 0.0]]}
    rec = simulate(
        crossing_scenario(scenario(method, options, path=path), Crossing(0.2, 1, 1.2, 0.0, 7))
    )
    summary = summarize(rec)
    assert rec.reached_goal[0] and not summary["collided"]
    assert (rec.channels["mode"] == AVOIDING).any()
