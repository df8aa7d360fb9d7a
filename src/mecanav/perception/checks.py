"""Conformance checks of trackers: what every registered tracker must do, tested by name.

:func:`check_tracker` drives a tracker through a short scripted scene (three worlds of moving
discs in front of a robot driving past them, read by the real sonar array with noise and
dropouts) and raises :class:`TrackerCheckError` at the first breach of the contract of
:mod:`mecanav.perception.base`:

- shapes and dtypes of the track table, and its invariants (ids unique within a world, empty
  slots NaN with 0 readings and direction 0, valid slots finite with at least one reading,
  directions in {-1, 0, 1}, a covariance all finite or all NaN per slot, a radius NaN in the
  empty slots and > 0 in the valid ones);
- purity: ``update`` leaves the previous state and every array of its input as they were;
- read-only state: every array of a state and of a table is read-only;
- determinism: the same input (same seeds) gives the same tables, bit for bit;
- batch independence: world i of the batch equals world i run alone, bit for bit;
- time never runs backwards: an update earlier than the state's time raises ValueError;
- the tracker sees something: some track appears for discs in plain view.

:func:`check_per_world_clocks` checks what the environments' trackers need besides: each
world on its own clock (an (N,) time), some worlds' rows updated alone, a world reset.

The tests run it over every registered name, so a tracker is checked the moment it registers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import numpy as np

from mecanav.perception.base import Tracker, TrackerInput, make_tracker
from mecanav.perception.config import PerceptionConfig
from mecanav.perception.tracks import Tracks
from mecanav.sensing.base import Sensor, WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig

DT_S = 0.02
"""Control period of the scripted scene [s]."""
N_TICKS = 60
"""Ticks of the scripted scene (1.2 s: the sonars fire 20 times)."""

_START = np.array(
    [
        [[1.6, 0.5], [1.2, -0.9], [2.5, 0.0], [np.nan, np.nan]],
        [[1.4, -0.4], [0.9, 0.9], [2.8, 0.6], [1.0, 0.0]],
        [[2.0, 0.1], [1.6, 1.1], [3.2, -0.5], [np.nan, np.nan]],
    ]
)
"""Obstacle centres at t = 0 per world [m] (the last slot inactive in worlds 0 and 2)."""
_VELOCITY = np.array(
    [
        [[0.0, -0.3], [0.0, 0.25], [0.0, 0.0], [np.nan, np.nan]],
        [[0.0, 0.3], [0.1, -0.2], [-0.1, 0.0], [0.0, 0.0]],
        [[0.05, -0.2], [0.0, -0.3], [0.0, 0.15], [np.nan, np.nan]],
    ]
)
"""Obstacle velocities per world [m/s]."""


class TrackerCheckError(AssertionError):
    """A tracker breaks the contract of the tracker interface."""


def _fail(name: str, what: str) -> TrackerCheckError:
    return TrackerCheckError(f"tracker {name!r}: {what}")


def scene_inputs(sensor: Sensor, worlds: slice = slice(None)) -> Iterator[TrackerInput]:
    """The scripted scene's tracker inputs, tick by tick, for the worlds ``worlds`` of three.

    The robots drive along +x at 0.28 m/s, turning slowly; the pose the readings are placed
    with is the true one plus a small per-world offset (as odometry would give). Readings are
    the sensor's, with per-world seeds, so a world's input does not depend on the others.
    """
    start, velocity = _START[worlds], _VELOCITY[worlds]
    n = start.shape[0]
    active = np.isfinite(start[..., 0])
    radii = np.full(active.shape, 0.15)
    index = np.arange(3)[worlds]
    seeds = (index + 11).astype(np.uint64)
    offset = np.stack([0.01 * index, -0.005 * index, 0.002 * index], axis=1)
    path_dir = np.tile([1.0, 0.0], (n, 1))
    for k in range(N_TICKS):
        t = k * DT_S
        pose = np.stack([np.full(n, 0.28 * t), 0.05 * index, 0.1 * t - 0.05 * index], axis=1)
        world = WorldSnapshot(t, start + velocity * t, velocity.copy(), radii, active)
        t_prev = -1.0 if k == 0 else t - DT_S
        readings = sensor.read(pose, world, seeds, k, t_prev, t)
        yield TrackerInput(t, readings, world, pose, pose + offset, path_dir)


def _arrays(obj: Any, where: str) -> Iterator[tuple[str, np.ndarray]]:
    """Every ndarray reachable from ``obj`` through dataclass fields, tuples, lists and dicts."""
    if isinstance(obj, np.ndarray):
        yield where, obj
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            yield from _arrays(getattr(obj, f.name), f"{where}.{f.name}")
    elif isinstance(obj, tuple | list):
        for i, item in enumerate(obj):
            yield from _arrays(item, f"{where}[{i}]")
    elif isinstance(obj, dict):
        for key, item in obj.items():
            yield from _arrays(item, f"{where}[{key!r}]")


def _snapshot(obj: Any) -> dict[str, np.ndarray]:
    """Copies of every array reachable from ``obj``, by path."""
    return {where: a.copy() for where, a in _arrays(obj, "")}


def _unchanged(name: str, before: dict[str, np.ndarray], obj: Any, what: str) -> None:
    after = dict(_arrays(obj, ""))
    for where, a in before.items():
        if where not in after or not np.array_equal(a, after[where], equal_nan=True):
            raise _fail(name, f"update modified {what}{where}")


def _read_only(name: str, obj: Any, what: str) -> None:
    for where, a in _arrays(obj, ""):
        if a.flags.writeable:
            raise _fail(name, f"{what}{where} is writeable (states and tables are read-only)")


def check_table(name: str, tracks: Tracks, n_worlds: int, capacity: int, t_s: float) -> None:
    """Shapes, dtypes and invariants of one track table (see the module docstring).

    Raises:
        TrackerCheckError: at the first breach.
    """
    shapes = {
        "track_id": ((n_worlds, capacity), np.int64),
        "position_m": ((n_worlds, capacity, 2), np.float64),
        "velocity_m_s": ((n_worlds, capacity, 2), np.float64),
        "covariance": ((n_worlds, capacity, 4, 4), np.float64),
        "age_s": ((n_worlds, capacity), np.float64),
        "n_readings": ((n_worlds, capacity), np.int64),
        "last_seen_s": ((n_worlds, capacity), np.float64),
        "direction": ((n_worlds, capacity), np.int8),
    }
    for field, (shape, dtype) in shapes.items():
        a = getattr(tracks, field)
        if not isinstance(a, np.ndarray) or a.shape != shape or a.dtype != dtype:
            got = (getattr(a, "shape", None), getattr(a, "dtype", type(a).__name__))
            raise _fail(name, f"tracks.{field}: expected {shape} {dtype}, got {got}")
    valid = tracks.track_id >= 0
    if np.any(tracks.track_id[~valid] != -1):
        raise _fail(name, "an empty slot's track_id is not -1")
    for i in range(n_worlds):
        ids = tracks.track_id[i, valid[i]]
        if np.unique(ids).size != ids.size:
            raise _fail(name, f"world {i}: duplicate track ids {ids.tolist()}")
    empty = ~valid
    for field in ("position_m", "velocity_m_s", "age_s", "last_seen_s"):
        a = getattr(tracks, field)
        if not np.all(np.isnan(a[empty])):
            raise _fail(name, f"tracks.{field}: an empty slot is not NaN")
        if not np.all(np.isfinite(a[valid])):
            raise _fail(name, f"tracks.{field}: a valid slot is not finite")
    if np.any(tracks.n_readings[empty] != 0) or np.any(tracks.direction[empty] != 0):
        raise _fail(name, "an empty slot has readings or a direction")
    if np.any(tracks.n_readings[valid] < 1):
        raise _fail(name, "a valid track without readings")
    if not np.all(np.isin(tracks.direction, (-1, 0, 1))):
        raise _fail(name, "a direction outside {-1, 0, 1}")
    radius = tracks.radius_m
    if not isinstance(radius, np.ndarray) or radius.shape != (n_worlds, capacity):
        raise _fail(name, f"tracks.radius_m: expected ({n_worlds}, {capacity}) floats")
    if not np.all(np.isnan(radius[empty])) or not np.all(radius[valid] > 0.0):
        raise _fail(name, "tracks.radius_m: not NaN in an empty slot or not > 0 in a valid one")
    cov = tracks.covariance[valid].reshape(-1, 16)
    finite = np.isfinite(cov)
    if not np.all(finite.all(axis=1) | np.isnan(cov).all(axis=1)):
        raise _fail(name, "a valid slot's covariance is partly NaN")
    if np.any(tracks.age_s[valid] < 0) or np.any(tracks.last_seen_s[valid] > t_s + 1e-12):
        raise _fail(name, "a negative age or a reading from the future")


def _run(name: str, tracker: Tracker, inputs: list[TrackerInput], strict: bool) -> list[Tracks]:
    """Drive ``tracker`` through ``inputs``; with ``strict`` check every contract on the way."""
    state = tracker.init(inputs[0].n_worlds)
    tables = []
    for inp in inputs:
        if strict:
            before_state, before_input = _snapshot(state), _snapshot(inp)
        new = tracker.update(state, inp)
        if strict:
            _unchanged(name, before_state, state, "the previous state")
            _unchanged(name, before_input, inp, "its input")
            _read_only(name, new, "state")
        state = new
        tracks = tracker.tracks(state)
        if strict:
            _read_only(name, tracks, "tracks")
            check_table(name, tracks, inp.n_worlds, tracker.config.max_tracks, inp.t_s)
        tables.append(tracks)
    if strict:
        late = dataclasses.replace(inp, t_s=inp.t_s - DT_S)
        try:
            tracker.update(state, late)
        except ValueError:
            pass
        else:
            raise _fail(name, "an update earlier than the state's time did not raise ValueError")
    return tables


def _same(name: str, a: Tracks, b: Tracks, what: str, world: int | None = None) -> None:
    for f in dataclasses.fields(Tracks):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if world is not None:
            x = x[world : world + 1]
        if not np.array_equal(x, y, equal_nan=True):
            raise _fail(name, f"{what}: tracks.{f.name} differs")


def check_tracker(name: str, options: Any = None, sensor: Sensor | None = None) -> None:
    """Check the registered tracker ``name`` against the tracker contract.

    Args:
        name: A registered tracker.
        options: Its options (an options object or a dict); None for its defaults.
        sensor: The sensor that reads the scene; default the sonar array with 5% dropouts.

    Raises:
        TrackerCheckError: naming the tracker and the first breach found.
        ValueError: for an unknown tracker.
    """
    config = PerceptionConfig(method=name, options=options)
    sensor = make_sensor("sonar", SonarConfig(dropout_prob=0.05)) if sensor is None else sensor
    tracker = make_tracker(config, sensor)
    if not isinstance(tracker, Tracker):
        raise _fail(name, "does not have the Tracker protocol's members")
    empty = tracker.tracks(tracker.init(3))
    check_table(name, empty, 3, config.max_tracks, 0.0)
    if np.any(empty.valid):
        raise _fail(name, "a fresh state has tracks")
    inputs = list(scene_inputs(sensor))
    tables = _run(name, tracker, inputs, strict=True)
    if not any(np.any(t.valid) for t in tables):
        raise _fail(name, "no track for discs in plain view")
    again = _run(name, make_tracker(config, sensor), list(scene_inputs(sensor)), strict=False)
    single = list(scene_inputs(sensor, slice(1, 2)))
    alone = _run(name, make_tracker(config, sensor), single, strict=False)
    for k, (a, b, c) in enumerate(zip(tables, again, alone, strict=True)):
        _same(name, a, b, f"tick {k}, the same input twice")
        _same(name, a, c, f"tick {k}, world 1 of the batch against world 1 alone", world=1)


DELAYS = (0, 7, 19)
"""Ticks by which worlds 0, 1, 2 start late in :func:`check_per_world_clocks`."""


def _stack(inputs: list[TrackerInput]) -> TrackerInput:
    """One input of the worlds of ``inputs`` (one world each), each at its own time."""
    r = [i.readings for i in inputs]
    invalid = None
    if any(x.invalid is not None for x in r):
        invalid = np.concatenate(
            [np.zeros(x.ranges_m.shape, bool) if x.invalid is None else x.invalid for x in r]
        )
    readings = dataclasses.replace(
        r[0],
        ranges_m=np.concatenate([x.ranges_m for x in r]),
        fired=np.concatenate([np.broadcast_to(x.fired, x.ranges_m.shape) for x in r]),
        invalid=invalid,
    )
    w = [i.world for i in inputs]
    world = WorldSnapshot(
        0.0, *(np.concatenate([getattr(x, f) for x in w])
               for f in ("centres_m", "velocities_m_s", "radii_m", "active")),
    )  # fmt: skip
    t = np.array([float(i.t_s) for i in inputs])
    arrays = [
        np.concatenate([getattr(i, f) for i in inputs]) for f in ("pose", "pose_est", "path_dir")
    ]
    return TrackerInput(t, readings, world, *arrays)


def check_per_world_clocks(name: str, options: Any = None, sensor: Sensor | None = None) -> None:
    """Check that the tracker ``name`` runs each world on its own clock.

    The scene's three worlds start 0, 7 and 19 ticks apart, each at its own time (an (N,)
    ``t_s``, the state's clock made per world by
    :func:`mecanav.perception.rows.per_world_clock`); only the worlds whose episode runs are
    updated (their rows taken out and put back), and at the end world 1 is reset and runs its
    episode again while the others rest. Every world's table must equal, bit for bit, that
    world run alone with a (1,) clock, tick for tick. This is what the environments'
    ``tracker`` option needs (:mod:`mecanav.sim.stepper`).

    Raises:
        TrackerCheckError: naming the tracker and the first difference.
    """
    from mecanav.perception import rows as tracker_rows

    config = PerceptionConfig(method=name, options=options)
    sensor = make_sensor("sonar", SonarConfig(dropout_prob=0.05)) if sensor is None else sensor
    tracker = make_tracker(config, sensor)
    own = [list(scene_inputs(sensor, slice(i, i + 1))) for i in range(3)]
    alone = []
    for i in range(3):
        state, tables = tracker_rows.per_world_clock(tracker.init(1), 1), []
        for inp in own[i]:
            state = tracker.update(state, _stack([inp]))
            tables.append(tracker.tracks(state))
        alone.append(tables)
    plan = [(g, [i for i in range(3) if 0 <= g - DELAYS[i] < N_TICKS])
            for g in range(N_TICKS + max(DELAYS))]  # fmt: skip
    plan += [(g, [1]) for g in range(N_TICKS)]  # world 1 again, after its reset
    state = tracker_rows.per_world_clock(tracker.init(3), 3)
    seen = False
    for step, (g, worlds) in enumerate(plan):
        if step == N_TICKS + max(DELAYS):
            state = tracker_rows.reset_rows(tracker, state, np.array([1]), 3)
        rows = np.array(worlds)
        ticks = [g - DELAYS[i] if step < N_TICKS + max(DELAYS) else g for i in worlds]
        inp = _stack([own[i][k] for i, k in zip(worlds, ticks, strict=True)])
        part = tracker.update(tracker_rows.take_rows(state, rows, 3), inp)
        state = tracker_rows.put_rows(state, rows, part, 3)
        tracks = tracker.tracks(state)
        _read_only(name, part, "per-world clocks: state")
        _read_only(name, tracks, "per-world clocks: tracks")
        for i, k in zip(worlds, ticks, strict=True):
            _same(name, tracks, alone[i][k], f"per-world clocks, world {i} at its tick {k}", i)
        seen |= bool(np.any(tracks.valid[rows]))
    if not seen:
        raise _fail(name, "per-world clocks: no track for discs in plain view")
