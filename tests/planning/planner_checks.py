"""Checks and fixtures shared by the tests of the velocity-command avoidance methods.

``check_planner`` runs a method over random track tables and asserts what every method owes
the simulator: output shapes and modes, inputs and states left untouched, the same output
for the same input, and world i of a batch equal to world i run alone, bit for bit.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracks, crossing_direction
from mecanav.planning.avoidance import PlannerContext, PlannerInput, make_planner
from mecanav.planning.reference import TimedPolyline
from mecanav.scenario.config import Scenario, scenario_from_dict
from mecanav.sensing.sonar import SonarLayout
from mecanav.types import MODES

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
