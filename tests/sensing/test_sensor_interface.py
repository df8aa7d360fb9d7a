"""Tests of the sensor interface: the registry, the readings type, and the checks by name."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from mecanav.sensing import (
    SENSORS,
    Readings,
    Sensor,
    SonarLayout,
    WorldSnapshot,
    available_sensors,
    make_sensor,
)
from mecanav.sensing.checks import SensorCheckError, check_sensor
from mecanav.sensing.sonar import SonarArray, SonarConfig


def _world(n: int) -> tuple[np.ndarray, WorldSnapshot]:
    pose = np.zeros((n, 3))
    centres = np.tile([[2.0, 0.0], [0.0, 1.5]], (n, 1, 1))
    world = WorldSnapshot(
        0.0, centres, np.zeros_like(centres), np.full((n, 2), 0.15), np.ones((n, 2), bool)
    )
    return pose, world


def test_sonar_is_registered_and_a_sensor() -> None:
    assert "sonar" in available_sensors()
    sensor = make_sensor("sonar", {"firing": "groups"})
    assert isinstance(sensor, SonarArray) and isinstance(sensor, Sensor)
    assert sensor.config.firing == "groups"
    assert sensor.range_max_m == 4.0 and sensor.n_sensors == 6
    assert sensor.meta()["sonar_layout"] == SonarLayout.paper()
    assert sensor.meta()["sonar_config"] == sensor.config
    with pytest.raises(ValueError, match="sonar"):
        make_sensor("lidar", {})
    with pytest.raises(ValueError, match="registered already"):
        SENSORS.register("sonar", SonarConfig)(lambda options: SonarArray(options))


def test_read_returns_typed_readings_equal_to_the_array_ranges() -> None:
    sensor = SonarArray(SonarConfig(firing="groups"))
    pose, world = _world(4)
    seeds = np.arange(4, dtype=np.uint64)
    readings = sensor.read(pose, world, seeds, 3, -0.01, 0.0)
    ranges, fired = sensor.ranges(
        pose, world.centres_m, world.radii_m, world.active, seeds, 3, -0.01, 0.0
    )
    assert isinstance(readings, Readings)
    np.testing.assert_array_equal(readings.ranges_m, ranges)
    assert readings.fired.shape == (4, 6)
    np.testing.assert_array_equal(readings.fired, np.broadcast_to(fired, (4, 6)))
    assert readings.layout is sensor.layout and readings.n_sensors == 6
    # Only the first group fired: the others read NaN, and the latest ranges keep theirs.
    assert np.all(np.isnan(readings.ranges_m[:, 2:]))
    previous = np.full((4, 6), 7.0)
    latest = readings.latest_ranges(previous)
    np.testing.assert_array_equal(latest[:, :2], ranges[:, :2])
    np.testing.assert_array_equal(latest[:, 2:], 7.0)
    channels = readings.channels()
    assert set(channels) == {Readings.RANGES_CHANNEL, Readings.FIRED_CHANNEL}


@pytest.mark.parametrize("name", available_sensors())
def test_every_registered_sensor_passes_the_checks(name: str) -> None:
    check_sensor(name)


def test_check_sensor_catches_a_sensor_whose_worlds_depend_on_each_other() -> None:
    """A sensor drawing its noise from one generator for the whole batch fails the checks."""

    @dataclass(frozen=True)
    class ShakyOptions:
        noise_m: float = 0.01

    class Shaky:
        name = "shaky"

        def __init__(self, options: ShakyOptions) -> None:
            self.inner = SonarArray(SonarConfig())
            self.rng = np.random.default_rng(0)
            self.noise_m = options.noise_m

        layout = property(lambda self: self.inner.layout)
        n_sensors = property(lambda self: self.inner.n_sensors)
        range_max_m = property(lambda self: self.inner.range_max_m)

        def meta(self) -> dict[str, Any]:
            return {}

        def read(
            self,
            poses: np.ndarray,
            world: WorldSnapshot,
            seeds: np.ndarray,
            tick: int,
            t_prev: float,
            t: float,
        ) -> Readings:
            r = self.inner.read(poses, world, seeds, tick, t_prev, t)
            noisy = r.ranges_m + self.noise_m * self.rng.standard_normal(r.ranges_m.shape)
            return Readings(np.clip(noisy, 0.0, 4.0), r.fired, r.layout)

    SENSORS.register("shaky", ShakyOptions)(Shaky)
    try:
        with pytest.raises(SensorCheckError, match="shaky"):
            check_sensor("shaky")
    finally:
        SENSORS.unregister("shaky")
