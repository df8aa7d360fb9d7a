"""The sensor interface: a world snapshot in, typed readings out; sensors registered by name.

A sensor reads N worlds at once. It is given the robots' true poses and a
:class:`WorldSnapshot` (the obstacles at the reading time) and returns :class:`Readings`: one
range per world and sensor, NaN for no echo, and which sensors fired. The simulator, the
trackers, the planner's latest ranges and the export all go through these two types, so a new
sensor plugs in by registering a factory on :data:`SENSORS` (kind ``"sensor"``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from mecanav.registry import Registry
from mecanav.sensing.layout import SonarLayout


@dataclass(frozen=True)
class WorldSnapshot:
    """The obstacles of N worlds at one instant, K slots each (world frame, SI).

    Sensors read it; trackers that may see the truth (the oracle) receive the same snapshot.
    """

    t_s: float
    """Time of the snapshot [s]."""
    centres_m: np.ndarray
    """(N, K, 2) obstacle centres [m], NaN in inactive slots."""
    velocities_m_s: np.ndarray
    """(N, K, 2) obstacle velocities [m/s], NaN in inactive slots."""
    radii_m: np.ndarray
    """(N, K) obstacle radii [m]."""
    active: np.ndarray
    """(N, K) bool, True for the slots that hold an obstacle."""

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.active.shape[0])


@dataclass(frozen=True)
class Readings:
    """What an array of S range sensors reported for N worlds over one reading interval.

    Attributes:
        ranges_m: (N, S) range from each sensor's mount point [m]; NaN for no echo, a dropout
            or a sensor that did not fire.
        fired: (N, S) bool, the sensors that produced a reading (possibly a read-only
            broadcast view).
        layout: Where the S sensors sit and point: what places a range in the world.
        invalid: (N, S) bool or None, the due sensors whose reading was invalid.
    """

    ranges_m: np.ndarray
    fired: np.ndarray
    layout: SonarLayout
    invalid: np.ndarray | None = None
    """(N, S) bool, sensors that were due but returned an invalid reading (a timeout: neither
    an echo nor a silence; ``fired`` is False there); None when every due sensor fired."""

    RANGES_CHANNEL: ClassVar[str] = "sonar"
    """Name of the recorded channel of the ranges, (T, N, S)."""
    FIRED_CHANNEL: ClassVar[str] = "fired"
    """Name of the recorded channel of the fired mask, (T, N, S)."""

    @property
    def n_sensors(self) -> int:
        """Number of sensors S."""
        return int(self.ranges_m.shape[1])

    def channels(self) -> dict[str, np.ndarray]:
        """The readings as recorded channels of one tick."""
        return {self.RANGES_CHANNEL: self.ranges_m, self.FIRED_CHANNEL: self.fired}

    def latest_ranges(self, previous: np.ndarray) -> np.ndarray:
        """(N, S) latest range of each sensor: these readings where fired, else ``previous``."""
        return np.where(self.fired, self.ranges_m, previous)


@runtime_checkable
class Sensor(Protocol):
    """A batch sensor: N worlds read together; world i's readings depend on world i only."""

    name: str

    @property
    def layout(self) -> SonarLayout:
        """Where the sensors sit and point."""
        ...

    @property
    def n_sensors(self) -> int:
        """Number of sensors S."""
        ...

    @property
    def range_max_m(self) -> float:
        """Longest range the sensors report [m]."""
        ...

    def read(
        self,
        poses: np.ndarray,
        world: WorldSnapshot,
        seeds: np.ndarray,
        tick: int,
        t_prev: float,
        t: float,
    ) -> Readings:
        """Readings of the sensors due in (t_prev, t].

        Args:
            poses: (N, 3) true robot poses (x, y, theta) [m, m, rad].
            world: The obstacles at ``t``.
            seeds: (N,) per-world noise seeds.
            tick: Noise counter of this reading (the control tick index).
            t_prev: End of the previous reading interval [s] (< 0 to fire at t = 0).
            t: Current time [s].
        """
        ...

    def meta(self) -> dict[str, Any]:
        """Facts about the sensor a recording keeps in its ``meta``."""
        ...


SensorFactory = Callable[[Any], Sensor]
SENSORS: Registry[SensorFactory] = Registry("sensor")

register_sensor = SENSORS.register
sensor_entry = SENSORS.entry
available_sensors = SENSORS.names


def with_kernels(sensor: Sensor, compiled: bool) -> Sensor:
    """The same sensor on its compiled kernels or on its numpy reference, where it has both."""
    switch = getattr(sensor, "with_kernels", None)
    return sensor if switch is None else switch(compiled)


def make_sensor(name: str, options: Any) -> Sensor:
    """Build the sensor ``name`` from its options object (or a dict of them).

    Raises:
        ValueError: for an unknown name, listing the available ones.
    """
    return SENSORS.make(name, options)
