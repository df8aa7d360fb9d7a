"""Conformance checks for avoidance methods: what every registered planner must satisfy.

:func:`check_planner` builds a registered method on a small synthetic problem (a path with a
corner, robots near it, tracks that stand, move, are young or empty, sonar ranges with and
without echoes) and checks, over a few ticks, that

* shapes and types: the output reference is (N, 3) finite floats, the path direction (N, 2)
  unit vectors, the mode (N,) int8 codes of ``MODES``, the progress None or (N,) finite;
* purity: ``plan`` changes neither its state nor its input (both are handed over read-only,
  so a write in place raises), and ``init`` gives a fresh state each call;
* determinism: the same state and input give the same output and the same new state;
* independence: world i of a batch has, bit for bit, the outputs it has alone and in another
  batch order;
* state: ``plan`` returns a state that the next tick accepts, also without perception.

A failure raises :class:`PlannerCheckError` naming the method and the rule.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from dataclasses import dataclass, fields, is_dataclass
from typing import Any

import numpy as np

from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracks
from mecanav.planning.avoidance.base import (
    Planner,
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    make_planner,
    path_direction,
)
from mecanav.planning.reference import TimedPolyline
from mecanav.sensing.sonar import SonarLayout
from mecanav.types import MODES, Reference


class PlannerCheckError(AssertionError):
    """A planner broke one of the rules of :func:`check_planner`."""


@dataclass(frozen=True)
class Problem:
    """A synthetic planning problem: the context and one input per tick."""

    context: PlannerContext
    inputs: tuple[PlannerInput, ...]


def check_context() -> PlannerContext:
    """The context of the checks: a staircase of short segments (so that a few ticks already
    pass corners), the default robot and the paper's six sonars."""
    points = np.array([[0.0, 0.0], [0.12, 0.0], [0.12, 0.1], [0.3, 0.1], [0.3, 0.25], [2.0, 0.25]])
    reference = TimedPolyline(points, speed_m_s=0.28, blend_s=0.2, heading_blend_s=0.3)
    return PlannerContext(reference, RobotParams(), SonarLayout.paper(), 0.02)


def _tracks(n: int, t_s: float, rng: np.random.Generator, pose: np.ndarray) -> Tracks:
    """Four track slots per world: one standing ahead, one crossing, one young, one empty."""
    cap = 4
    ids = np.tile(np.arange(cap), (n, 1))
    ids[:, 3] = -1
    ahead = pose[:, None, :2] + np.array([[0.55, 0.05], [0.9, -0.6], [0.35, 0.3], [0.0, 0.0]])
    pos = ahead + rng.normal(0.0, 0.05, (n, cap, 2))
    vel = np.zeros((n, cap, 2))
    vel[:, 1] = [0.0, 0.25]
    cov = np.tile(np.eye(4) * 1e-3, (n, cap, 1, 1))
    age = np.tile([2.0, 1.5, 0.2, 0.0], (n, 1)) + t_s
    return Tracks(
        track_id=ids,
        position_m=pos,
        velocity_m_s=vel,
        covariance=cov,
        age_s=age,
        n_readings=np.tile([12, 8, 2, 0], (n, 1)),
        last_seen_s=np.full((n, cap), t_s),
        direction=np.zeros((n, cap), dtype=np.int8),
    )


def check_problem(n_worlds: int = 6, n_ticks: int = 40, seed: int = 0) -> Problem:
    """A problem of ``n_worlds`` robots following the path from its start over ``n_ticks``.

    The worlds differ: some see tracks, some only sonar echoes, some nothing at all, so a
    method that mixes worlds or mishandles an empty world is caught.
    """
    rng = np.random.default_rng(seed)
    ctx = check_context()
    ref, dt = ctx.reference, ctx.control_period_s
    inputs = []
    for k in range(n_ticks):
        t = k * dt
        base = ref.sample(np.full(n_worlds, t))
        pose = base.pose + rng.normal(0.0, [0.02, 0.02, 0.01], (n_worlds, 3))
        tracks = _tracks(n_worlds, t, rng, pose)
        seen = np.arange(n_worlds) % 3 != 2  # every third world sees no track
        tracks = _masked(tracks, seen)
        ranges = rng.uniform(0.2, 1.5, (n_worlds, 6))
        ranges[rng.random((n_worlds, 6)) < 0.5] = np.nan
        ranges[::3] = np.nan  # and every third world no echo
        inputs.append(
            PlannerInput(
                t_s=t,
                pose=pose,
                velocity=base.velocity,
                base=base,
                base_dir=path_direction(base.velocity[:, :2], base.pose[:, 2]),
                tracks=tracks,
                ranges=ranges,
            )
        )
    return Problem(ctx, tuple(inputs))


def _masked(tracks: Tracks, seen: np.ndarray) -> Tracks:
    """The tracks with every slot of the worlds not ``seen`` emptied."""
    ids = np.where(seen[:, None], tracks.track_id, -1)
    return Tracks(**{**_as_dict(tracks), "track_id": ids})


def _as_dict(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def _arrays(obj: Any) -> Iterator[np.ndarray]:
    """Every array inside a state or input (dataclasses, mappings, sequences)."""
    if isinstance(obj, np.ndarray):
        yield obj
    elif is_dataclass(obj) and not isinstance(obj, type):
        for f in fields(obj):
            yield from _arrays(getattr(obj, f.name))
    elif isinstance(obj, dict):
        for value in obj.values():
            yield from _arrays(value)
    elif isinstance(obj, list | tuple):
        for value in obj:
            yield from _arrays(value)


def _frozen(obj: Any) -> Any:
    """A deep copy of ``obj`` whose arrays are read-only."""
    out = copy.deepcopy(obj)
    for arr in _arrays(out):
        arr.flags.writeable = False
    return out


def _same(a: Any, b: Any) -> bool:
    """Bitwise equality of two states or outputs (NaN equal to NaN)."""
    xs, ys = list(_arrays(a)), list(_arrays(b))
    if len(xs) != len(ys):
        return False
    return all(
        x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()
        for x, y in zip(xs, ys, strict=True)
    )


def _select(obj: Any, rows: np.ndarray, n: int) -> Any:
    """Rows of every array with a leading world axis of length n (other values kept)."""
    if isinstance(obj, np.ndarray):
        return obj[rows] if obj.ndim and obj.shape[0] == n else obj
    if isinstance(obj, Reference | Tracks | PlannerInput):
        return type(obj)(**{k: _select(v, rows, n) for k, v in _as_dict(obj).items()})
    return obj


def _fail(name: str, rule: str) -> PlannerCheckError:
    return PlannerCheckError(f"avoidance method {name!r}: {rule}")


def _check_output(name: str, out: Any, n: int) -> None:
    """Shapes, types and ranges of one tick's output."""
    if not isinstance(out, PlannerOutput):
        raise _fail(name, f"plan must return (state, PlannerOutput), got {type(out).__name__}")
    ref = out.reference
    for label in ("pose", "velocity", "acceleration"):
        arr = np.asarray(getattr(ref, label))
        if arr.shape != (n, 3) or arr.dtype.kind != "f" or not np.all(np.isfinite(arr)):
            raise _fail(name, f"reference.{label} must be finite floats of shape ({n}, 3)")
    d = np.asarray(out.path_dir)
    if d.shape != (n, 2) or not np.allclose(np.hypot(d[:, 0], d[:, 1]), 1.0, atol=1e-9):
        raise _fail(name, f"path_dir must be ({n}, 2) unit vectors")
    mode = np.asarray(out.mode)
    if mode.shape != (n,) or mode.dtype != np.int8 or np.any((mode < 0) | (mode >= len(MODES))):
        raise _fail(name, f"mode must be ({n},) int8 codes of MODES")
    if out.progress_s is not None:
        prog = np.asarray(out.progress_s)
        if prog.shape != (n,) or not np.all(np.isfinite(prog)):
            raise _fail(name, f"progress_s must be None or ({n},) finite")


def _run(planner: Planner, inputs: tuple[PlannerInput, ...], name: str) -> list[Any]:
    """Outputs of every tick, checking purity and determinism on the way."""
    n = inputs[0].pose.shape[0]
    state, outputs = planner.init(n), []
    for inp in inputs:
        frozen_state, frozen_inp = _frozen(state), _frozen(inp)
        try:
            new, out = planner.plan(frozen_state, frozen_inp)
        except ValueError as exc:
            if "read-only" in str(exc):
                raise _fail(name, f"plan writes into its state or input ({exc})") from exc
            raise
        if not (_same(frozen_state, state) and _same(frozen_inp, inp)):
            raise _fail(name, "plan changed its state or input")
        _check_output(name, out, n)
        again_state, again = planner.plan(frozen_state, frozen_inp)
        if not (_same(again, out) and _same(again_state, new)):
            raise _fail(name, "the same state and input gave another output or state")
        outputs.append(out)
        state = new
    return outputs


def check_planner(
    name: str, options: Any = None, n_worlds: int = 6, n_ticks: int = 40, seed: int = 0
) -> None:
    """Check the registered avoidance method ``name`` (see the module docstring).

    Args:
        name: A registered avoidance method.
        options: Its options object or a dict of them (default: the defaults).
        n_worlds: Worlds of the synthetic batch.
        n_ticks: Ticks planned.
        seed: Seed of the synthetic problem.

    Raises:
        PlannerCheckError: naming the method and the first rule it breaks.
    """
    problem = check_problem(n_worlds, n_ticks, seed)
    planner = make_planner(name, {} if options is None else options, problem.context)
    first, second = planner.init(n_worlds), planner.init(n_worlds)
    if any(x is y for x, y in zip(_arrays(first), _arrays(second), strict=False)):
        raise _fail(name, "init must return fresh arrays on each call")
    batch = _run(planner, problem.inputs, name)
    order = np.arange(n_worlds)[::-1]
    flipped = _run(planner, tuple(_select(i, order, n_worlds) for i in problem.inputs), name)
    for i in range(n_worlds):
        alone = _run(
            planner, tuple(_select(x, np.array([i]), n_worlds) for x in problem.inputs), name
        )
        j = int(np.nonzero(order == i)[0][0])
        for k in range(n_ticks):
            if not _same(_output_rows(alone[k]), _output_rows(batch[k], i)):
                raise _fail(name, f"world {i} alone differs from world {i} of the batch")
            if not _same(_output_rows(flipped[k], j), _output_rows(batch[k], i)):
                raise _fail(name, f"world {i} depends on the order of the batch")
    blind = tuple(
        PlannerInput(x.t_s, x.pose, x.velocity, x.base, x.base_dir, None, None)
        for x in problem.inputs
    )
    _run(planner, blind, name)


def _output_rows(out: PlannerOutput, row: int | None = None) -> tuple[np.ndarray, ...]:
    """The arrays of an output (one row of each, if ``row`` is given)."""
    ref = out.reference
    arrays = [ref.pose, ref.velocity, ref.acceleration, out.path_dir, out.mode]
    if out.progress_s is not None:
        arrays.append(out.progress_s)
    arrays = [np.asarray(a) for a in arrays]
    if row is not None:
        arrays = [a[row : row + 1] for a in arrays]
    return tuple(arrays)
