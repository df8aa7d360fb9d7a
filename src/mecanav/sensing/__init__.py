"""Sensors behind one interface (:mod:`mecanav.sensing.base`), and their noise streams.

Importing this package registers the built-in sensor ``"sonar"`` (the HC-SR04 array).
"""

from mecanav.sensing import sonar
from mecanav.sensing.base import (
    SENSORS,
    Readings,
    Sensor,
    WorldSnapshot,
    available_sensors,
    make_sensor,
    register_sensor,
)
from mecanav.sensing.layout import SonarLayout, sensor_poses

__all__ = [
    "SENSORS",
    "Readings",
    "Sensor",
    "SonarLayout",
    "WorldSnapshot",
    "available_sensors",
    "make_sensor",
    "register_sensor",
    "sensor_poses",
    "sonar",
]
