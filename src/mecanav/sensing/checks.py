"""Conformance checks of sensors: what every registered sensor must do, tested by name.

:func:`check_sensor` reads a short scripted scene (three worlds of discs around robots that
drive and turn) and raises :class:`SensorCheckError` at the first breach of the contract of
:mod:`mecanav.sensing.base`: readings of shape (N, S) with S the sensor's count, a boolean
fired mask, NaN wherever a sensor did not fire, ranges in [0, ``range_max_m``]; the inputs
left as they were; the same seeds giving the same readings bit for bit; world i of the batch
reading what world i alone reads; and some echo from discs in plain view.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.sensing.base import SENSORS, Readings, Sensor, WorldSnapshot, make_sensor

DT_S = 0.02
"""Tick of the scripted scene [s]."""
N_TICKS = 30
"""Ticks of the scripted scene."""


class SensorCheckError(AssertionError):
    """A sensor breaks the contract of the sensor interface."""


def _scene(worlds: slice, t: float) -> tuple[np.ndarray, WorldSnapshot, np.ndarray]:
    """(poses, snapshot, seeds) of the scripted scene at time t for the worlds ``worlds``."""
    index = np.arange(3)[worlds]
    n = index.size
    pose = np.stack([np.full(n, 0.2 * t), 0.1 * index, 0.5 * t + 0.7 * index], axis=1)
    angles = np.linspace(0.0, 2.0 * np.pi, 6, endpoint=False)[None, :] + 0.3 * index[:, None]
    dist = 0.6 + 0.4 * (np.arange(6)[None, :] % 3) + 0.1 * index[:, None]
    centres = np.stack([dist * np.cos(angles), dist * np.sin(angles)], axis=-1)
    active = np.ones((n, 6), dtype=bool)
    active[:, 5] = index != 1
    centres[~active] = np.nan
    velocities = np.zeros_like(centres)
    world = WorldSnapshot(t, centres, velocities, np.full((n, 6), 0.15), active)
    return pose, world, (index + 5).astype(np.uint64)


def _read(sensor: Sensor, worlds: slice, strict: bool, name: str) -> list[Readings]:
    out = []
    for k in range(N_TICKS):
        t = k * DT_S
        pose, world, seeds = _scene(worlds, t)
        before = [a.copy() for a in (pose, world.centres_m, world.radii_m, world.active, seeds)]
        readings = sensor.read(pose, world, seeds, k, -1.0 if k == 0 else t - DT_S, t)
        after = (pose, world.centres_m, world.radii_m, world.active, seeds)
        if strict:
            if not all(
                np.array_equal(a, b, equal_nan=True) for a, b in zip(before, after, strict=True)
            ):
                raise SensorCheckError(f"sensor {name!r}: read modified its inputs")
            _check_readings(name, sensor, readings, pose.shape[0])
        out.append(readings)
    return out


def _check_readings(name: str, sensor: Sensor, readings: Readings, n: int) -> None:
    shape = (n, sensor.n_sensors)
    r, fired = readings.ranges_m, readings.fired
    if r.shape != shape or r.dtype != np.float64:
        raise SensorCheckError(f"sensor {name!r}: ranges {r.shape} {r.dtype}, expected {shape}")
    if fired.shape != shape or fired.dtype != bool:
        raise SensorCheckError(f"sensor {name!r}: fired {fired.shape} {fired.dtype}")
    if not np.all(np.isnan(r[~fired])):
        raise SensorCheckError(f"sensor {name!r}: a range from a sensor that did not fire")
    seen = r[np.isfinite(r)]
    if np.any(seen < 0) or np.any(seen > sensor.range_max_m):
        raise SensorCheckError(f"sensor {name!r}: a range outside [0, range_max_m]")
    if readings.layout.n_sensors != sensor.n_sensors:
        raise SensorCheckError(f"sensor {name!r}: the readings' layout has another count")


def check_sensor(name: str, options: Any = None) -> None:
    """Check the registered sensor ``name`` (with ``options``, default its defaults).

    Raises:
        SensorCheckError: naming the sensor and the first breach found.
        ValueError: for an unknown sensor.
    """
    entry = SENSORS.entry(name)
    opts = entry.options() if options is None else options
    sensor = make_sensor(name, opts)
    if not isinstance(sensor, Sensor):
        raise SensorCheckError(f"sensor {name!r}: does not have the Sensor protocol's members")
    batch = _read(sensor, slice(None), True, name)
    if not any(np.isfinite(r.ranges_m).any() for r in batch):
        raise SensorCheckError(f"sensor {name!r}: no echo from discs in plain view")
    again = _read(make_sensor(name, opts), slice(None), False, name)
    alone = _read(make_sensor(name, opts), slice(1, 2), False, name)
    for k, (a, b, c) in enumerate(zip(batch, again, alone, strict=True)):
        for x, y, what in ((a, b, "the same input twice"), (a, c, "world 1 against it alone")):
            rows = slice(None) if y is b else slice(1, 2)
            same = np.array_equal(x.ranges_m[rows], y.ranges_m, equal_nan=True) and (
                np.array_equal(x.fired[rows], y.fired)
            )
            if not same:
                raise SensorCheckError(f"sensor {name!r}: tick {k}, {what}: readings differ")
