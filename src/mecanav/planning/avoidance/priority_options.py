"""Options and candidate motions of the priority-table avoidance (planning/avoidance/priority.py).

The candidates are the motions a world may choose: directions relative to the path's direction
(+ to the left) and the special motions stop, yield and back. Each has a progress rate along the
path and a sideways speed, both in units of the nominal speed. The priority orders list them
per situation (the crossing direction of the threatening obstacle, or its side for a static
one); the paper's Table 1 gives the first two rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STOP, YIELD, BACK, HURRY = "stop", "yield", "back", "hurry"
SPECIAL_MOTIONS = {STOP: (0.0, 0.0), YIELD: (0.5, 0.0), BACK: (-0.5, 0.0), HURRY: (1.5, 0.0)}
"""Progress rate and lateral speed (units of the nominal speed) of the motions that are not a
direction: stop; yield, going on along the path at half speed; back, reversing along it at half
speed; hurry, going on along it at 1.5 times the speed (only in the "hurry" orders)."""


def rate_lateral(candidate: float | str) -> tuple[float, float]:
    """Progress rate and lateral speed (units of the nominal speed) of a candidate."""
    if isinstance(candidate, str):
        return SPECIAL_MOTIONS[candidate]
    a = np.deg2rad(candidate)
    s = max(abs(np.cos(a)), abs(np.sin(a)))
    return float(np.cos(a) / s), float(np.sin(a) / s)


TABLE_ORDERS = {
    "right_to_left": (0.0, -45.0, -90.0, 90.0, 45.0, STOP),
    "left_to_right": (0.0, 45.0, 90.0, -90.0, -45.0, STOP),
    "static_left": (0.0, -45.0, -90.0, 45.0, 90.0, STOP),
    "static_right": (0.0, 45.0, 90.0, -45.0, -90.0, STOP),
    "unknown_left": (0.0, -45.0, -90.0, 45.0, 90.0, STOP),
    "unknown_right": (0.0, 45.0, 90.0, -45.0, -90.0, STOP),
    "escape_left": (0.0, -45.0, -90.0, 45.0, 90.0, STOP),  # unused: escape is off here
    "escape_right": (0.0, 45.0, 90.0, -45.0, -90.0, STOP),
}
"""Candidates in priority order. The first two rows are Table 1 (priority 1 first). For a
static obstacle the paper chooses "by the obstacle's position and the other sensors": we pass
on the side away from the obstacle first, then the other side, then stop."""

FINE_ORDERS = {
    "right_to_left": (0.0, YIELD, -22.5, -45.0, -67.5, -90.0, STOP, BACK, 90.0, 67.5, 45.0, 22.5),
    "left_to_right": (0.0, YIELD, 22.5, 45.0, 67.5, 90.0, STOP, BACK, -90.0, -67.5, -45.0, -22.5),
    "static_left": (0.0, -22.5, -45.0, -67.5, -90.0, 22.5, 45.0, 67.5, 90.0, YIELD, STOP, BACK),
    "static_right": (0.0, 22.5, 45.0, 67.5, 90.0, -22.5, -45.0, -67.5, -90.0, YIELD, STOP, BACK),
    "unknown_left": (0.0, -22.5, YIELD, STOP, BACK, -45.0, -67.5, -90.0, 22.5, 45.0, 67.5, 90.0),
    "unknown_right": (0.0, 22.5, YIELD, STOP, BACK, 45.0, 67.5, 90.0, -22.5, -45.0, -67.5, -90.0),
    "escape_left": (BACK, STOP, -90.0, -67.5, -45.0, -22.5, 0.0, YIELD, 22.5, 45.0, 67.5, 90.0),
    "escape_right": (BACK, STOP, 90.0, 67.5, 45.0, 22.5, 0.0, YIELD, -22.5, -45.0, -67.5, -90.0),
}
"""The improved variant's candidates. Table 1's order with the directions in between, and for a
moving obstacle: slowing down to let it pass comes right after keeping going, and stopping or
backing off come before any direction that runs ahead of the obstacle (into the side it is
heading for), which only postpones the encounter. While a new track's velocity is still
unknown ("unknown_*"), the robot only edges away from it, else holds back, rather than commit
to a side. When a new track first appears already close ahead ("escape_*", see
``PriorityOptions.escape``), the robot backs off first, else stops, else moves away sideways."""

HURRY_ORDERS = {
    key: (
        (*order[: order.index(YIELD) + 1], HURRY, *order[order.index(YIELD) + 1 :])
        if key in ("right_to_left", "left_to_right")
        else (*order, HURRY)
    )
    for key, order in FINE_ORDERS.items()
}
"""``priority_active``'s candidates: the fine orders, and for a moving obstacle hurrying on
right after slowing down (the feasibility check decides which of the two opens the gap); for
the others hurrying is the last resort."""

ORDER_KEYS = (
    "right_to_left",
    "left_to_right",
    "static_left",
    "static_right",
    "unknown_left",
    "unknown_right",
    "escape_left",
    "escape_right",
)


@dataclass(frozen=True)
class PriorityOptions:
    """Options of the priority-table avoidance (``[avoidance]`` table)."""

    trigger: str = "distance"
    """"distance": start avoiding when the measured distance falls below trigger_distance_m
    (the paper); "predicted": when the predicted closest approach on the current course falls
    below the safety distance plus trigger_margin_m within the horizon (distance as backup)."""
    trigger_distance_m: float = 0.5
    """Measured rim-to-surface distance that starts the avoidance [m] (the paper's 500 mm)."""
    trigger_margin_m: float = 0.15
    """"predicted" trigger: margin over the safety distance [m]."""
    clearance_m: float = 0.10
    """Edge-to-edge margin a candidate must keep (Eq. 20: centre distance > 0.5 m) [m]."""
    horizon_s: float = 3.0
    """Prediction horizon of the feasibility check [s]."""
    prediction: str = "path"
    """How a candidate's motion is predicted: "straight" (constant velocity along the current
    path direction) or "path" (following the path's reference, corners included)."""
    horizon_samples: int = 7
    """Points of each predicted motion over the horizon (joined by straight pieces) [-]."""
    headings: str = "table"
    """"table": Table 1's five directions and stop; "fine": with 22.5° steps in between;
    "hurry": "fine" and hurrying on at 1.5 times the speed."""
    echo_margin_m: float = 0.35
    """A direction with a sonar echo closer than this within echo_cone_deg is infeasible [m]."""
    echo_cone_deg: float = 30.0
    """Half-angle around a direction in which sonar echoes block it [deg]."""
    accel_m_s2: float = 1.0
    """Acceleration limit of the reference when the direction changes [m/s²]."""
    return_angle_deg: float = 40.0
    """Angle of the way back to the path [deg]."""
    min_hold_s: float = 0.25
    """Shortest time a chosen direction is kept unless it becomes infeasible [s]."""
    obstacle_radius_m: float = 0.15
    """Obstacle radius assumed for tracks [m] (the paper)."""
    min_track_readings: int = 2
    """Tracks with fewer sonar readings are ignored."""
    min_track_age_s: float = 0.5
    """Tracks younger than this have no known velocity or crossing direction yet: they do not
    trigger the "predicted" trigger, the static rule orders the candidates (the paper too needs
    two detections Δt apart for a direction), and with "fine" headings the robot holds back from
    them rather than pick a side [s]."""
    static_speed_m_s: float = 0.05
    """Tracks estimated slower than this are predicted to stand still [m/s]."""
    switch_margin_m: float = 0.03
    """Extra clearance a candidate other than the current one needs to be taken [m]."""
    echo_points: bool = False
    """Also keep clear of every recent sonar echo, as a standing point on the sensor's axis, in
    the feasibility check (so a wrong track cannot lead the robot into what the sonars see)."""
    echo_points_range_m: float = 1.0
    """Echoes farther than this are left to the tracks [m]."""
    echo_extra_m: float = 0.0
    """Extra clearance from an echo point for the cone's sideways uncertainty [m]."""
    escape: bool = False
    """Back off from a track that is first seen already close ahead: while the threatening
    track is younger than escape_age_s and its surface is within escape_distance_m of the
    robot's rim ahead of it, the candidates are ordered back, stop, then away from its side
    ("escape_*" orders). Such an obstacle came out of a sector no sonar covers, so neither its
    velocity nor its exact position is known yet, and it is the robot's own progress that
    closes the gap."""
    escape_distance_m: float = 0.25
    """Rim-to-surface distance within which a young track ahead makes the robot back off [m]."""
    escape_age_s: float = 1.0
    """Tracks younger than this can make the robot back off [s]."""
    fallback: str = "stop"
    """What the robot does when no candidate is feasible: "stop" (Table 1's last resort) or
    "best", the candidate whose predicted closest approach comes nearest to the safety
    distance (stopping in an obstacle's way is not always the least bad)."""
    max_offset_m: float = 1.0
    """Farthest the robot may move sideways from its path; directions that would take it
    farther are infeasible [m]."""
    kernel: str = "numba"
    """How a tick is computed: "numba", compiled loops over the worlds (fast for one world and
    for large batches), or "numpy", the vectorized reference the compiled one is tested
    against; both give the same decisions, their references differ only by rounding."""

    def __post_init__(self) -> None:
        if self.trigger not in ("distance", "predicted"):
            raise ValueError(f"trigger: must be 'distance' or 'predicted' (got {self.trigger!r})")
        if self.headings not in ("table", "fine", "hurry"):
            raise ValueError(
                f"headings: must be 'table', 'fine' or 'hurry' (got {self.headings!r})"
            )
        for name in (
            "trigger_distance_m",
            "horizon_s",
            "accel_m_s2",
            "obstacle_radius_m",
            "echo_cone_deg",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 (got {getattr(self, name)})")
        for name in ("trigger_margin_m", "clearance_m", "echo_margin_m", "min_hold_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 (got {getattr(self, name)})")
        if self.fallback not in ("stop", "best"):
            raise ValueError(f"fallback: must be 'stop' or 'best' (got {self.fallback!r})")
        if self.kernel not in ("numba", "numpy"):
            raise ValueError(f"kernel: must be 'numba' or 'numpy' (got {self.kernel!r})")
        if self.prediction not in ("straight", "path"):
            raise ValueError(f"prediction: must be 'straight' or 'path' (got {self.prediction!r})")
        if not isinstance(self.horizon_samples, int) or self.horizon_samples < 2:
            raise ValueError(
                f"horizon_samples: must be an integer >= 2 (got {self.horizon_samples!r})"
            )
        if not 0 < self.return_angle_deg < 90:
            raise ValueError(f"return_angle_deg: must be in (0, 90) (got {self.return_angle_deg})")


def sort_key(candidate: float | str) -> tuple[int, float]:
    """Directions by angle first, then the special motions."""
    if isinstance(candidate, str):
        return (1, float(tuple(SPECIAL_MOTIONS).index(candidate)))
    return (0, candidate)


@dataclass(frozen=True)
class PredictiveOptions(PriorityOptions):
    """The improved variant: predicted-approach trigger, finer directions, echo points, backing
    off from a track first seen close ahead, and the least bad candidate instead of stopping
    when none is feasible."""

    trigger: str = "predicted"
    headings: str = "fine"
    echo_points: bool = True
    escape: bool = True
    fallback: str = "best"
