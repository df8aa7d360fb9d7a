"""Avoidance methods behind one interface, chosen by name from ``[avoidance] method``.

A method reads what the robot knows at a control tick (its pose, the obstacle tracks, the
latest sonar ranges) and the path reference, and returns the reference the tracking
controller follows this tick, the path direction it is working along, and its mode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracks
from mecanav.planning.reference import TimedPolyline
from mecanav.registry import Registry
from mecanav.sensing.base import Readings
from mecanav.types import Reference


@dataclass(frozen=True)
class PlannerInput:
    """What every world's planner sees at one tick (arrays with a leading world axis)."""

    t_s: float
    """Tick time [s]."""
    pose: np.ndarray
    """(N, 3) robot pose as the control system knows it [m, m, rad]."""
    velocity: np.ndarray
    """(N, 3) robot world velocity [m/s, m/s, rad/s]."""
    base: Reference
    """The path reference at t_s (N, 3 each), as if there were no obstacles."""
    base_dir: np.ndarray
    """(N, 2) unit path direction of ``base``."""
    tracks: Tracks | None
    """Obstacle tracks, or None without perception."""
    ranges: np.ndarray | None
    """(N, S) latest range of each sonar [m], NaN for no echo; None without sonar."""
    readings: Readings | None = None
    """This tick's readings (which sensors fired and what they heard); None without a sensor
    or when none was due."""
    sensor_ok: np.ndarray | None = None
    """(N, S) bool, the sensors the health monitor trusts (None: all); a failed sensor's
    silence is not evidence of free space."""
    reuse: bool = False
    """Whether the caller keeps no state or output past the next-but-one tick (as the
    simulator, which copies what it records): a planner may then write the new state and
    output into the arrays of the previous state's predecessor instead of new ones."""


@dataclass(frozen=True)
class PlannerOutput:
    """A planner's decision for one tick."""

    reference: Reference
    """What the controller tracks (N, 3 each)."""
    path_dir: np.ndarray
    """(N, 2) unit direction of the path at the robot's progress."""
    mode: np.ndarray
    """(N,) int8 index into MODES."""
    progress_s: np.ndarray | None = None
    """(N,) time on the path reference the robot has progressed to [s] (None: the tick time)."""


class Planner(Protocol):
    """An avoidance method over N worlds: a thin object around pure functions of its state."""

    def init(self, n_worlds: int) -> Any:
        """Initial planner state."""
        ...

    def plan(self, state: Any, inp: PlannerInput) -> tuple[Any, PlannerOutput]:
        """New state and this tick's output."""
        ...


@dataclass(frozen=True)
class PlannerContext:
    """What a planner factory is built from."""

    reference: TimedPolyline
    params: RobotParams
    sonar_layout: Any | None
    control_period_s: float
    obstacle_radius_m: float = 0.15
    """Obstacle radius the tracker assumes for its tracks [m] (``[perception]``)."""
    sonar_fov_deg: float = 15.0
    """Cone angle of each sonar [deg] (``[sonar] fov_deg``)."""
    sonar_range_max_m: float | None = None
    """Longest range the sonars report [m] (None without sonars)."""


PlannerFactory = Callable[[Any, PlannerContext], Planner]
PLANNERS: Registry[PlannerFactory] = Registry("avoidance method")

register_planner = PLANNERS.register
planner_entry = PLANNERS.entry
available_planners = PLANNERS.names


def make_planner(name: str, options: Any, context: PlannerContext) -> Planner:
    """Build the avoidance method ``name`` with its options object (or a dict).

    Raises:
        ValueError: for an unknown name, listing the available ones.
    """
    return PLANNERS.make(name, options, context)


def path_direction(velocity: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Unit path direction from a reference velocity (N, 2), or the heading where it is ~0."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    moving = speed > 1e-6
    safe = np.where(moving, speed, 1.0)
    return np.where(
        moving[:, None],
        velocity[:, :2] / safe[:, None],
        np.column_stack([np.cos(heading), np.sin(heading)]),
    )


@dataclass(frozen=True)
class NoOptions:
    """A method without options."""


@dataclass(frozen=True)
class TrackOnly:
    """``"none"``: follow the path reference, ignore obstacles."""

    def init(self, n_worlds: int) -> None:
        """No state."""
        return None

    def plan(self, state: None, inp: PlannerInput) -> tuple[None, PlannerOutput]:
        """The path reference unchanged."""
        out = PlannerOutput(inp.base, inp.base_dir, np.zeros(inp.pose.shape[0], dtype=np.int8))
        return None, out


@register_planner("none", NoOptions)
def _track_only(options: NoOptions, context: PlannerContext) -> Planner:
    return TrackOnly()
