"""Tracker settings: what every tracker shares, each method's own options, and the registry.

A scenario's ``[perception]`` table names a tracker (``method``) and mixes the shared settings
of :class:`PerceptionConfig` with that tracker's options (its own dataclass, registered with
it on :data:`TRACKERS`). :func:`perception_config` splits such a flat set of keys the same way
from Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from mecanav.registry import Registry

POSE_SOURCES = ("true", "odometry")
"""Accepted values of :attr:`PerceptionConfig.pose_source`."""

TrackerFactory = Callable[..., Any]
TRACKERS: Registry[TrackerFactory] = Registry("tracker")
"""The trackers by name; a factory is called as ``factory(options, context)`` with a
:class:`mecanav.perception.base.TrackerContext`."""

register_tracker = TRACKERS.register
tracker_entry = TRACKERS.entry
available_trackers = TRACKERS.names


@dataclass(frozen=True)
class SonarTrackerOptions:
    """Options the trackers that read sonar echoes share (the base of their options)."""

    obstacle_radius_m: float = 0.15
    """Known obstacle radius R_ob [m] (the paper); the centre lies at range + R_ob."""
    track_timeout_s: float = 2.5
    """Delete a track not seen for this long [s]. 2.5 s carries a crossing obstacle across the
    unobserved sector between the forward and the ±45° cones; with 1 s its track breaks up
    there and the new track starts without a velocity."""

    def __post_init__(self) -> None:
        for name in ("obstacle_radius_m", "track_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0 (got {value})")


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of the obstacle tracker and of the pose it works from (``[perception]``).

    Only what every tracker shares lives here; the method's own settings are ``options``, an
    instance of the options dataclass the method registered with (its defaults when None).
    """

    method: str = "kalman"
    """Tracker name, see :func:`available_trackers`."""
    options: Any = None
    """The method's options (e.g. :class:`mecanav.perception.kalman.KalmanOptions`); None
    takes the method's defaults, a mapping is built into them."""
    max_tracks: int = 8
    """Track capacity T per world."""
    min_speed_m_s: float = 0.05
    """Tracks slower than this report direction 0 (static) [m/s]."""
    pose_source: str = "true"
    """Pose given to the tracker: "true" (simulator pose) or "odometry" (dead reckoning)."""
    encoder_noise_std_rad_s: float = 0.0
    """Standard deviation of the wheel-encoder speed noise used by odometry [rad/s]."""

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or not self.method:
            raise ValueError(f"method: must be a non-empty string (got {self.method!r})")
        entry = tracker_entry(self.method)
        if self.options is None:
            object.__setattr__(self, "options", entry.options())
        elif isinstance(self.options, Mapping):
            object.__setattr__(self, "options", entry.options(**self.options))
        if not isinstance(self.options, entry.options):
            raise ValueError(
                f"options: tracker {self.method!r} takes {entry.options.__name__} "
                f"(got {type(self.options).__name__})"
            )
        if self.pose_source not in POSE_SOURCES:
            raise ValueError(
                f"pose_source: must be one of {POSE_SOURCES} (got {self.pose_source!r})"
            )
        if not isinstance(self.max_tracks, int) or isinstance(self.max_tracks, bool):
            raise ValueError(f"max_tracks: must be an integer (got {self.max_tracks!r})")
        if self.max_tracks < 1:
            raise ValueError(f"max_tracks: must be >= 1 (got {self.max_tracks})")
        for name in ("min_speed_m_s", "encoder_noise_std_rad_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0 (got {value})")

    @classmethod
    def shared_names(cls) -> tuple[str, ...]:
        """Keys of ``[perception]`` that belong to this class rather than to the method."""
        return tuple(f.name for f in fields(cls) if f.name != "options")


def option_names(method: str) -> tuple[str, ...]:
    """The option keys of tracker ``method``.

    Raises:
        ValueError: for an unknown tracker.
    """
    return tuple(f.name for f in fields(tracker_entry(method).options) if f.init)


def owners_of(key: str) -> tuple[str, ...]:
    """The registered trackers that have an option named ``key``."""
    return tuple(m for m in available_trackers() if key in option_names(m))


def perception_config(**values: Any) -> PerceptionConfig:
    """A :class:`PerceptionConfig` from one flat set of keys, as a ``[perception]`` table has.

    ``method`` (default "kalman") picks the tracker; the shared keys go to the config, the
    others to the tracker's options, e.g. ``perception_config(method="two_point", gate_m=0.3)``.

    Raises:
        ValueError: for a key that is neither shared nor an option of the method, or a value
            the config or the options reject.
    """
    method = values.pop("method", "kalman")
    shared = PerceptionConfig.shared_names()
    valid = option_names(method)
    for key in values:
        if key not in shared and key not in valid:
            others = owners_of(key)
            where = f" (an option of {', '.join(others)})" if others else ""
            raise ValueError(f"{key}: not an option of tracker {method!r}{where}")
    common = {k: v for k, v in values.items() if k in shared}
    options = tracker_entry(method).options(**{k: v for k, v in values.items() if k in valid})
    return PerceptionConfig(method=method, options=options, **common)
