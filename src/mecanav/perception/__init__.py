"""Obstacle perception from sonar readings: trackers behind one interface, and odometry.

Importing this package registers the built-in trackers: ``"kalman"`` (the default, a
constant-velocity Kalman filter) and ``"two_point"`` (the paper's Eq. 19 estimate).
"""

from mecanav.perception import kalman, two_point
from mecanav.perception.base import (
    PerceptionConfig,
    Tracker,
    Tracks,
    available_trackers,
    make_tracker,
    register_tracker,
)

__all__ = [
    "PerceptionConfig",
    "Tracker",
    "Tracks",
    "available_trackers",
    "kalman",
    "make_tracker",
    "register_tracker",
    "two_point",
]
