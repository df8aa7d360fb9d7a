"""The paper's priority-table avoidance (Table 1) and an improved predictive variant.

How the paper's two distances are read here. The paper says the avoidance "focused on
detecting and evading obstructions in a circle less than 0.5 meters radius around the robot"
and that "the distance between MR and obstacle was more than 500 mm to avoid collision"
(Eq. 20, centre to centre). Both cannot be centre distances: with R = 0.25 m and R_ob = 0.15 m
a centre distance of 0.5 m leaves 0.10 m between the bodies, so a trigger there would fire at
the moment the safety distance is already reached. We read them as two different numbers:

* ``trigger_distance_m`` (0.5 m) is the *measured* distance, robot rim to obstacle surface,
  as a sonar reports it: the avoidance starts when a tracked obstacle's surface, or any sonar
  echo, comes within 0.5 m of the robot's rim (a detection circle of 0.75 m around the centre);
* ``clearance_m`` (0.10 m) is the margin of Eq. 20: a candidate direction is feasible only if,
  moving that way at constant velocity, the robot's centre stays more than
  R + R_ob + clearance = 0.5 m from every tracked obstacle's predicted centre over the horizon.

A world is in one of four modes (``MODES``): tracking the path, avoiding along a chosen
direction, returning to the path, or stopped. The chosen direction is relative to the path's
direction: +90° and +45° to the left, 0° straight on ("keep going and let it pass"), -45° and
-90° to the right, or stop. The robot keeps facing along the path; its Mecanum wheels let it
translate in any direction. Directions within 45° of the path keep the path's progress rate
(the robot speeds up sideways), ±90° moves sideways only, stop holds still.

The reference the controller follows is the path reference at a progress time tau (which
advances only as fast as the robot progresses along the path) plus a world-frame offset d from
the path; both are driven by the chosen direction through an acceleration limit, so the
reference stays smooth. Returning drives d back to zero once the obstacle is passed, i.e. once
nothing is within the trigger distance and the way back is itself feasible (so the robot does
not cut back into the obstacle).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    path_direction,
    register_planner,
)
from mecanav.sensing.sonar import sensor_poses
from mecanav.types import AVOIDING, RETURNING, STOPPED, TRACKING, Reference

STOP, YIELD, BACK = "stop", "yield", "back"
SPECIAL_MOTIONS = {STOP: (0.0, 0.0), YIELD: (0.5, 0.0), BACK: (-0.5, 0.0)}
"""Progress rate and lateral speed (units of the nominal speed) of the motions that are not a
direction: stop; yield, going on along the path at half speed; back, reversing along it at half
speed."""


def _rate_lateral(candidate: float | str) -> tuple[float, float]:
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
    """"table": Table 1's five directions and stop; "fine": with 22.5° steps in between."""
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

    def __post_init__(self) -> None:
        if self.trigger not in ("distance", "predicted"):
            raise ValueError(f"trigger: must be 'distance' or 'predicted' (got {self.trigger!r})")
        if self.headings not in ("table", "fine"):
            raise ValueError(f"headings: must be 'table' or 'fine' (got {self.headings!r})")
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
        if self.prediction not in ("straight", "path"):
            raise ValueError(f"prediction: must be 'straight' or 'path' (got {self.prediction!r})")
        if not isinstance(self.horizon_samples, int) or self.horizon_samples < 2:
            raise ValueError(
                f"horizon_samples: must be an integer >= 2 (got {self.horizon_samples!r})"
            )
        if not 0 < self.return_angle_deg < 90:
            raise ValueError(f"return_angle_deg: must be in (0, 90) (got {self.return_angle_deg})")


@dataclass(frozen=True)
class PriorityState:
    """Per-world planner state, arrays with a leading world axis."""

    progress_s: np.ndarray
    """(N,) tau: time on the path reference the robot has progressed to [s]."""
    rate: np.ndarray
    """(N,) current progress rate dtau/dt."""
    offset_m: np.ndarray
    """(N,) lateral offset of the reference from the path, + to the path's left [m]."""
    lateral_m_s: np.ndarray
    """(N,) current rate of change of the offset [m/s]."""
    ref_velocity: np.ndarray
    """(N, 3) reference velocity of the previous tick, for its finite-difference acceleration."""
    mode: np.ndarray
    """(N,) int8 mode."""
    choice: np.ndarray
    """(N,) index of the chosen candidate."""
    order: np.ndarray
    """(N,) index into ORDER_KEYS of the current priority order."""
    held_s: np.ndarray
    """(N,) time since the last choice [s]."""
    hold_offset: np.ndarray
    """(N,) bool: returning, but the way back is blocked, so the offset is held."""


class PriorityPlanner:
    """Table 1 avoidance over N worlds (pure functions of :class:`PriorityState`)."""

    def __init__(self, options: PriorityOptions, context: PlannerContext) -> None:
        self.o, self.ctx = options, context
        orders = FINE_ORDERS if options.headings == "fine" else TABLE_ORDERS
        names = sorted({c for order in orders.values() for c in order}, key=_sort_key)
        self.names = tuple(names)
        rl = [_rate_lateral(c) for c in names]
        self.cand_rate = np.array([r for r, _ in rl])
        self.cand_lat = np.array([lat for _, lat in rl])
        self.orders = np.array([[names.index(c) for c in orders[k]] for k in ORDER_KEYS])
        self.stop_index = names.index(STOP)
        self.straight_index = names.index(0.0)
        self.speed = context.reference.speed_m_s
        self.safe_m = context.params.radius_m + options.obstacle_radius_m + options.clearance_m
        layout = context.sonar_layout
        self.pointing = (
            None if layout is None else np.asarray(layout.pointing_angle_rad, dtype=float)
        )

    def init(self, n_worlds: int) -> PriorityState:
        """All worlds tracking at the start of the path."""
        z = np.zeros(n_worlds)
        return PriorityState(
            progress_s=z.copy(),
            rate=np.ones(n_worlds),
            offset_m=z.copy(),
            lateral_m_s=z.copy(),
            ref_velocity=np.zeros((n_worlds, 3)),
            mode=np.zeros(n_worlds, dtype=np.int8),
            choice=np.full(n_worlds, self.straight_index),
            order=np.zeros(n_worlds, dtype=int),
            held_s=z.copy(),
            hold_offset=np.zeros(n_worlds, dtype=bool),
        )

    # -- geometry -----------------------------------------------------------------------------

    def _candidate_velocities(self, base_vel: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """(N, C, 2) world velocity of each candidate."""
        along = self.cand_rate[None, :, None] * base_vel[:, None, :2]
        side = (self.cand_lat[None, :, None] * self.speed) * normal[:, None, :]
        return along + side

    def _rollouts(self, s: PriorityState, p: np.ndarray) -> np.ndarray:
        """Robot positions (N, V, M, 2) over the horizon for every option, following the path.

        Options: each candidate (its progress rate and sideways speed held), then the way back
        (the offset shrinking at the return speed), then the current course. The reference is
        sampled at the option's own progress, so a prediction turns with the path at its corners;
        it is shifted to start at the robot's position ``p``.
        """
        ts = np.linspace(0.0, self.o.horizon_s, self.o.horizon_samples)
        n = len(s.progress_s)
        rate = np.concatenate([np.broadcast_to(self.cand_rate, (n, len(self.names))),
                               np.ones((n, 1)), s.rate[:, None]], axis=1)  # fmt: skip
        lat = np.concatenate([np.broadcast_to(self.cand_lat * self.speed, (n, len(self.names))),
                              np.zeros((n, 1)), s.lateral_m_s[:, None]], axis=1)  # fmt: skip
        offset = s.offset_m[:, None, None] + lat[..., None] * ts
        top = self.speed * np.tan(np.deg2rad(self.o.return_angle_deg))
        back = np.sign(s.offset_m)[:, None] * np.maximum(
            np.abs(s.offset_m)[:, None] - top * ts, 0.0
        )
        offset[:, -2] = back
        ref = self.ctx.reference
        tau = np.clip(s.progress_s[:, None, None] + rate[..., None] * ts, 0.0, ref.duration_s)
        sample = ref.sample(tau.ravel())
        _, normal = self._frame(sample)
        xy = sample.pose[:, :2] + offset.reshape(-1, 1) * normal
        xy = xy.reshape(*tau.shape, 2)
        return xy - xy[:, :, :1] + p[:, None, None, :]

    def _closest_along(
        self, robot: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closest centre distance and its time (N, V, T) between piecewise-linear robot rollouts
        (N, V, M, 2) and constant-velocity objects (N, T, 2), exact on every piece."""
        ts = np.linspace(0.0, self.o.horizon_s, robot.shape[2])
        obj = pos[:, :, None, :] + vel[:, :, None, :] * ts[:, None]
        d = robot[:, :, None, :, :] - obj[:, None, :, :, :]  # (N, V, T, M, 2)
        d0, dd = d[..., :-1, :], np.diff(d, axis=-2)
        dd2 = np.sum(dd * dd, axis=-1)
        frac = np.clip(-np.sum(d0 * dd, axis=-1) / np.maximum(dd2, 1e-12), 0.0, 1.0)
        gap = d0 + dd * frac[..., None]
        dist = np.hypot(gap[..., 0], gap[..., 1])
        k = np.argmin(dist, axis=-1)
        closest = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]
        when = (k + np.take_along_axis(frac, k[..., None], axis=-1)[..., 0]) * (ts[1] - ts[0])
        return closest, when

    def _threat_tables(
        self, inp: PlannerInput, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Usable tracks: valid (N, T), centre (N, T, 2), velocity (N, T, 2), and crossing
        direction (N, T) relative to the path direction u (N, 2) at the robot's progress."""
        tr = inp.tracks
        if tr is None:
            n = inp.pose.shape[0]
            return (
                np.zeros((n, 0), bool),
                np.zeros((n, 0, 2)),
                np.zeros((n, 0, 2)),
                np.zeros((n, 0)),
            )
        valid = tr.valid & (tr.n_readings >= self.o.min_track_readings)
        pos = np.where(valid[..., None], tr.position_m, 0.0)
        speed = np.where(valid, tr.speed_m_s, 0.0)
        moving = valid & (
            speed >= np.maximum(self.o.static_speed_m_s, 2.0 * _velocity_std(tr.covariance))
        )
        vel = np.where(moving[..., None], tr.velocity_m_s, 0.0)
        cross = u[:, None, 0] * vel[..., 1] - u[:, None, 1] * vel[..., 0]
        return valid, pos, vel, np.where(moving, np.sign(cross), 0).astype(np.int8)

    def _closest(
        self, p: np.ndarray, v: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closest centre distance over the horizon and its time, for robot velocities v (N, C, 2)
        against tracks (N, T, 2): (N, C, T) each, robot and tracks at constant velocity."""
        dp = (p[:, None, :] - pos)[:, None, :, :]
        dv = v[:, :, None, :] - vel[:, None, :, :]
        dv2 = np.sum(dv * dv, axis=-1)
        t_star = np.clip(-np.sum(dp * dv, axis=-1) / np.maximum(dv2, 1e-12), 0.0, self.o.horizon_s)
        gap = dp + dv * t_star[..., None]
        return np.hypot(gap[..., 0], gap[..., 1]), t_star

    def _clear(
        self,
        closest: np.ndarray,
        now: np.ndarray,
        valid: np.ndarray,
        margin: float,
        safe: np.ndarray | float | None = None,
    ) -> np.ndarray:
        """(N, V) bool: over the horizon, nothing comes closer than its safety distance (the
        planner's, or ``safe`` per column) plus ``margin`` (or, already inside it, than now)."""
        safe = self.safe_m if safe is None else safe
        need = np.minimum(safe + margin, now - 0.01)[:, None, :]
        return np.all((closest >= need) | ~valid[:, None, :], axis=2)

    def _echo_points(self, inp: PlannerInput) -> tuple[np.ndarray, np.ndarray]:
        """Each sonar's latest echo as a point on its axis (N, S, 2), and which are near (N, S).

        The point is where the echo's surface lies if the obstacle is on the cone's axis; the
        robot's body must stay ``clearance_m`` plus ``echo_extra_m`` (the cone's sideways
        uncertainty) from it.
        """
        n = inp.pose.shape[0]
        if not self.o.echo_points or inp.ranges is None or self.ctx.sonar_layout is None:
            return np.zeros((n, 0, 2)), np.zeros((n, 0), dtype=bool)
        poses = sensor_poses(self.ctx.sonar_layout, inp.pose)
        r = inp.ranges
        near = np.where(np.isnan(r), False, r < self.o.echo_points_range_m)
        r = np.where(near, r, 0.0)
        pts = poses[..., :2] + r[..., None] * np.stack(
            [np.cos(poses[..., 2]), np.sin(poses[..., 2])], axis=-1
        )
        return pts, near

    def _echo_free(self, inp: PlannerInput, velocities: np.ndarray) -> np.ndarray:
        """(N, V) bool: no sonar echo closer than echo_margin_m around each motion direction
        (standing still is never blocked)."""
        n, c = velocities.shape[:2]
        if inp.ranges is None or self.pointing is None:
            return np.ones((n, c), dtype=bool)
        heading = np.arctan2(velocities[..., 1], velocities[..., 0]) - inp.pose[:, 2:3]
        ranges = inp.ranges
        near = np.where(np.isnan(ranges), False, ranges < self.o.echo_margin_m)
        inside = np.abs(
            wrap_angle(self.pointing[None, None, :] - heading[..., None])
        ) <= np.deg2rad(self.o.echo_cone_deg)
        moving = np.hypot(velocities[..., 0], velocities[..., 1]) > 1e-9
        return ~(np.any(inside & near[:, None, :], axis=2) & moving)

    # -- decisions ----------------------------------------------------------------------------

    def _triggered(
        self,
        inp: PlannerInput,
        u: np.ndarray,
        course: np.ndarray,
        straight: tuple[np.ndarray, np.ndarray],
        valid: np.ndarray,
        pos: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(N,) bool trigger and (N,) index of the most threatening track.

        Args:
            inp: This tick's input.
            u: (N, 2) path direction at the robot's progress.
            course: (N, T) closest approach to each track on the current course [m].
            straight: (closest approach, its time) (N, T) each, going straight on along the path.
            valid: (N, T) usable tracks.
            pos: (N, T, 2) track centres.
        """
        p = inp.pose[:, :2]
        rel = pos - p[:, None, :]
        ahead = np.sum(rel * u[:, None, :], axis=2) > -0.1  # not yet passed
        rim = (
            np.hypot(rel[..., 0], rel[..., 1]) - self.ctx.params.radius_m - self.o.obstacle_radius_m
        )
        rim = np.where(valid & ahead, rim, np.inf)
        measured = rim < self.o.trigger_distance_m
        score = rim
        if self.o.trigger == "predicted":
            mature = inp.tracks.age_s >= self.o.min_track_age_s
            close = valid & ahead & mature & (course < self.safe_m + self.o.trigger_margin_m)
            measured = measured | close
            score = np.where(close, course - self.safe_m, rim)
        if not valid.shape[1]:
            return measured.any(axis=1), np.zeros(p.shape[0], int)
        # the threat is the track that blocks going straight on soonest, else the nearest trigger
        blocking = valid & ahead & (straight[0] < self.safe_m)
        soonest = np.argmin(np.where(blocking, straight[1], np.inf), axis=1)
        nearest = np.argmin(np.where(measured, score, np.inf), axis=1)
        return measured.any(axis=1), np.where(blocking.any(axis=1), soonest, nearest)

    def _order_for(
        self,
        inp: PlannerInput,
        threat: np.ndarray,
        pos: np.ndarray,
        direction: np.ndarray,
        normal: np.ndarray,
    ) -> np.ndarray:
        """(N,) index into ORDER_KEYS for the threatening track's crossing direction."""
        n = inp.pose.shape[0]
        if pos.shape[1] == 0:
            return np.full(n, 2)
        rows = np.arange(n)
        d = direction[rows, threat]
        side = _path_side(self.ctx.reference.points_m, pos[rows, threat])
        young = inp.tracks.age_s[rows, threat] < self.o.min_track_age_s
        d = np.where(young, 0, d)  # a direction from a track this young is not yet trusted
        still = np.where(young, np.where(side > 0, 4, 5), np.where(side > 0, 2, 3))
        order = np.where(d > 0, 0, np.where(d < 0, 1, still))
        if not self.o.escape:
            return order
        rel = pos[rows, threat] - inp.pose[:, :2]
        gap = np.hypot(rel[:, 0], rel[:, 1]) - self.ctx.params.radius_m - self.o.obstacle_radius_m
        u = np.column_stack([normal[:, 1], -normal[:, 0]])  # the path direction
        ahead = np.sum(rel * u, axis=1) > 0.0
        close = (
            (inp.tracks.age_s[rows, threat] < self.o.escape_age_s)
            & ahead
            & (gap < self.o.escape_distance_m)
        )
        return np.where(close, np.where(side > 0, 6, 7), order)

    def _choose(
        self, order: np.ndarray, feasible: np.ndarray, score: np.ndarray | None = None
    ) -> np.ndarray:
        """(N,) first feasible candidate of each world's priority order; if none, stop, or with
        ``fallback = "best"`` the candidate of largest ``score`` (N, C) (first in the order on
        a tie)."""
        rows = np.arange(len(order))
        ranked = self.orders[order]
        ok = np.take_along_axis(feasible, ranked, axis=1)
        first = ranked[rows, np.argmax(ok, axis=1)]
        if self.o.fallback == "best" and score is not None:
            least_bad = ranked[rows, np.argmax(np.take_along_axis(score, ranked, axis=1), axis=1)]
        else:
            least_bad = np.full(len(order), self.stop_index)
        return np.where(ok.any(axis=1), first, least_bad)

    def plan(self, state: PriorityState, inp: PlannerInput) -> tuple[PriorityState, PlannerOutput]:
        """One tick: predict every option once, trigger, choose, return, move the reference."""
        base = self.ctx.reference.sample(state.progress_s)
        u, normal = self._frame(base)
        u_move = path_direction(base.velocity[:, :2], base.pose[:, 2])
        valid, pos, vel, direction = self._threat_tables(inp, u_move)
        cand_v = self._candidate_velocities(base.velocity, normal)
        ret_lat = self._return_rate(state.offset_m)
        ret_v = base.velocity[:, :2] + ret_lat[:, None] * normal
        cur_v = state.rate[:, None] * base.velocity[:, :2] + state.lateral_m_s[:, None] * normal
        options = np.concatenate([cand_v, ret_v[:, None], cur_v[:, None]], axis=1)
        # tracks, then sonar echoes as standing points (columns after the T tracks)
        echo_pos, echo_near = self._echo_points(inp)
        n_tracks = pos.shape[1]
        obj_pos = np.concatenate([pos, echo_pos], axis=1)
        obj_vel = np.concatenate([vel, np.zeros_like(echo_pos)], axis=1)
        obj_valid = np.concatenate([valid, echo_near], axis=1)
        echo_safe = self.ctx.params.radius_m + self.o.clearance_m + self.o.echo_extra_m
        safe = np.concatenate(
            [np.full(n_tracks, self.safe_m), np.full(echo_pos.shape[1], echo_safe)]
        )
        p = inp.pose[:, :2]
        if self.o.prediction == "path":
            closest, t_star = self._closest_along(self._rollouts(state, p), obj_pos, obj_vel)
        else:
            closest, t_star = self._closest(p, options, obj_pos, obj_vel)
        now = np.hypot(p[:, None, 0] - obj_pos[..., 0], p[:, None, 1] - obj_pos[..., 1])
        echo_ok = self._echo_free(inp, options)
        c = len(self.names)
        keep = self._clear(closest, now, obj_valid, 0.0, safe) & echo_ok
        switch = (
            self._clear(closest[:, :c], now, obj_valid, self.o.switch_margin_m, safe)
            & echo_ok[:, :c]
        )
        current = np.arange(c)[None, :] == state.choice[:, None]
        corridor = self._within_corridor(state.offset_m)
        feasible = np.where(current, keep[:, :c], switch) & corridor
        score = None
        if self.o.fallback == "best":  # only needed to pick the least bad candidate
            gaps = np.where(obj_valid[:, None, :], closest[:, :c] - safe, np.inf)
            score = np.where(corridor, np.min(gaps, axis=2, initial=np.inf), -np.inf)
        closest, t_star = closest[..., :n_tracks], t_star[..., :n_tracks]
        straight = (closest[:, self.straight_index], t_star[:, self.straight_index])
        triggered, threat = self._triggered(inp, u_move, closest[:, c + 1], straight, valid, pos)
        state = self._transition(
            state, triggered, threat, feasible, keep[:, c], inp, pos, direction, normal, score
        )
        return self._advance(state, base, u, normal, ret_lat)

    def _frame(self, base: Reference) -> tuple[np.ndarray, np.ndarray]:
        """Path direction u and its left normal n (N, 2) at the robot's progress.

        With the heading along the path, the frame turns with the (smooth) desired heading, so
        an offset from the path swings round a corner gently instead of jumping.
        """
        if self.ctx.reference.heading == "tangent":
            th = base.pose[:, 2]
            u = np.column_stack([np.cos(th), np.sin(th)])
        else:
            u = path_direction(base.velocity[:, :2], base.pose[:, 2])
        return u, np.column_stack([-u[:, 1], u[:, 0]])

    def _within_corridor(self, offset: np.ndarray) -> np.ndarray:
        """(N, C) bool: the candidate does not move the robot farther out than max_offset_m."""
        outward = self.cand_lat[None, :] * np.sign(offset)[:, None] > 0
        return ~(outward & (np.abs(offset)[:, None] >= self.o.max_offset_m))

    def _return_rate(self, offset: np.ndarray) -> np.ndarray:
        """(N,) lateral speed back toward the path: at the return angle, easing in the last 0.1 m."""
        top = self.speed * np.tan(np.deg2rad(self.o.return_angle_deg))
        return -np.sign(offset) * np.minimum(top, np.abs(offset) * top / 0.1)

    def _transition(
        self,
        s: PriorityState,
        triggered: np.ndarray,
        threat: np.ndarray,
        feasible: np.ndarray,
        ret_ok: np.ndarray,
        inp: PlannerInput,
        pos: np.ndarray,
        direction: np.ndarray,
        normal: np.ndarray,
        score: np.ndarray | None = None,
    ) -> PriorityState:
        """Mode changes of every world, as masks.

        A trigger while tracking or returning fixes the priority order from the threatening
        track and takes its first feasible candidate. While avoiding or stopped, the first
        feasible candidate of that order is taken again whenever the current one becomes
        infeasible or has been held for ``min_hold_s`` (so the robot always moves along the
        highest-priority direction that is free). Once nothing triggers and the way back is
        free, the robot returns; back on the path it tracks again.
        """
        rows = np.arange(len(s.mode))
        dt = self.ctx.control_period_s
        engaged = (s.mode == AVOIDING) | (s.mode == STOPPED)
        start = triggered & ~engaged
        still_ok = feasible[rows, s.choice] & (s.choice != self.stop_index)
        due = engaged & ((s.held_s >= self.o.min_hold_s) | ~still_ok)
        rechoose = start | due
        fresh = rechoose & triggered  # the threat's crossing direction as it is estimated now
        order = np.where(fresh, self._order_for(inp, threat, pos, direction, normal), s.order)
        choice = np.where(rechoose, self._choose(order, feasible, score), s.choice)
        changed = rechoose & ((choice != s.choice) | start)
        held = np.where(changed, 0.0, s.held_s + dt)
        mode = np.where(rechoose, np.where(choice == self.stop_index, STOPPED, AVOIDING), s.mode)
        clear = engaged & ~triggered & ret_ok & (s.held_s >= self.o.min_hold_s)
        mode = np.where(clear, RETURNING, mode)
        back = (np.abs(s.offset_m) < 0.005) & (np.abs(s.lateral_m_s) < 0.02)
        mode = np.where((mode == RETURNING) & back & (np.abs(s.rate - 1.0) < 0.02), TRACKING, mode)
        hold = (mode == RETURNING) & ~ret_ok
        return replace(
            s, mode=mode.astype(np.int8), choice=choice, order=order, held_s=held, hold_offset=hold
        )

    def _advance(
        self,
        s: PriorityState,
        base: Reference,
        u: np.ndarray,
        normal: np.ndarray,
        ret_lat: np.ndarray,
    ) -> tuple[PriorityState, PlannerOutput]:
        """Drive rate and offset toward the mode's targets and build the reference."""
        dt = self.ctx.control_period_s
        avoiding, stopped = s.mode == AVOIDING, s.mode == STOPPED
        target_rate = np.where(avoiding, self.cand_rate[s.choice], np.where(stopped, 0.0, 1.0))
        target_lat = np.where(avoiding, self.cand_lat[s.choice] * self.speed, 0.0)
        returning = (s.mode == RETURNING) & ~s.hold_offset
        target_lat = np.where(returning, ret_lat, target_lat)
        dv = self.o.accel_m_s2 * dt
        rate = s.rate + np.clip(target_rate - s.rate, -dv / self.speed, dv / self.speed)
        lat = s.lateral_m_s + np.clip(target_lat - s.lateral_m_s, -dv, dv)
        tracking = s.mode == TRACKING
        offset = np.where(tracking, 0.0, s.offset_m)
        lat = np.where(tracking, 0.0, lat)
        rate = np.where(tracking, 1.0, rate)
        pose = base.pose.copy()
        pose[:, :2] += offset[:, None] * normal
        vel = base.velocity * rate[:, None]
        turn = vel[:, 2]  # the frame turns with the desired heading
        vel[:, :2] += lat[:, None] * normal - (offset * turn)[:, None] * u
        acc = (vel - s.ref_velocity) / dt
        new = replace(
            s,
            progress_s=s.progress_s + rate * dt,
            rate=rate,
            offset_m=offset + lat * dt,
            lateral_m_s=lat,
            ref_velocity=vel,
        )
        return new, PlannerOutput(
            Reference(pose, vel, acc), u, s.mode.astype(np.int8), progress_s=s.progress_s
        )


def _sort_key(candidate: float | str) -> tuple[int, float]:
    """Directions by angle first, then the special motions."""
    if isinstance(candidate, str):
        return (1, float(tuple(SPECIAL_MOTIONS).index(candidate)))
    return (0, candidate)


def _path_side(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(N,) +1 where xy (N, 2) lies left of the path polyline points (P, 2) at its nearest
    segment, -1 right (an obstacle's side of the path, whatever way the robot faces)."""
    a, d = points[:-1], np.diff(points, axis=0)
    rel = xy[:, None, :] - a[None]
    t = np.clip(np.sum(rel * d, axis=2) / np.sum(d * d, axis=1), 0.0, 1.0)
    gap = rel - t[..., None] * d
    k = np.argmin(np.hypot(gap[..., 0], gap[..., 1]), axis=1)
    rows = np.arange(len(xy))
    cross = d[k, 0] * rel[rows, k, 1] - d[k, 1] * rel[rows, k, 0]
    return np.where(cross > 0, 1.0, -1.0)


def _velocity_std(covariance: np.ndarray) -> np.ndarray:
    """(N, T) RMS standard deviation of a track's velocity from its (x, y, vx, vy) covariance;
    0 where the tracker keeps no covariance."""
    var = covariance[..., 2, 2] + covariance[..., 3, 3]
    return np.sqrt(np.nan_to_num(np.maximum(var, 0.0) / 2.0, nan=0.0))


@register_planner("priority", PriorityOptions)
def _priority(options: PriorityOptions, context: PlannerContext) -> PriorityPlanner:
    return PriorityPlanner(options, context)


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


@register_planner("priority_predictive", PredictiveOptions)
def _predictive(options: PredictiveOptions, context: PlannerContext) -> PriorityPlanner:
    return PriorityPlanner(options, context)
