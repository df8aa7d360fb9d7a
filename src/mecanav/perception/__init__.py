"""Obstacle perception: trackers behind one interface, the track table, and odometry.

Importing this package registers the built-in trackers on
:data:`mecanav.perception.config.TRACKERS`: ``"kalman"`` (the default, a constant-velocity
Kalman filter over the sonar echoes), ``"two_point"`` (the paper's Eq. 19 estimate) and
``"oracle"`` (the true obstacles near the robot).
"""

from mecanav.perception import kalman, oracle, two_point
from mecanav.perception.base import (
    Tracker,
    TrackerBase,
    TrackerContext,
    TrackerInput,
    make_tracker,
)
from mecanav.perception.config import (
    TRACKERS,
    PerceptionConfig,
    SonarTrackerOptions,
    available_trackers,
    perception_config,
    register_tracker,
    tracker_entry,
)
from mecanav.perception.kalman import KalmanOptions
from mecanav.perception.oracle import OracleOptions
from mecanav.perception.tracks import Tracks, crossing_direction
from mecanav.perception.two_point import TwoPointOptions

__all__ = [
    "TRACKERS",
    "KalmanOptions",
    "OracleOptions",
    "PerceptionConfig",
    "SonarTrackerOptions",
    "Tracker",
    "TrackerBase",
    "TrackerContext",
    "TrackerInput",
    "Tracks",
    "TwoPointOptions",
    "available_trackers",
    "crossing_direction",
    "kalman",
    "make_tracker",
    "oracle",
    "perception_config",
    "register_tracker",
    "tracker_entry",
    "two_point",
]
