"""From a chosen velocity to the reference the tracking controller follows, along the path.

Methods that decide a velocity each tick (velocity obstacles, ORCA, potential fields, the
dynamic window, later a learned policy) share what is here:

* the robot's **progress** tau on the timed path reference (the time at which the reference
  passes the point of the path nearest the reference point x), and the **preferred
  velocity** the method starts from. While the robot tracks the path it is the path's own
  velocity r'(tau). Off the path it points from x to the **carrot** r(tau + L / v), the point
  of the path ``lookahead_m`` = L further on (v the path's nominal speed), at the nominal
  speed, slowing down within ``approach_s`` of the carrot when the carrot is the goal (pure
  pursuit of the path). A longer lookahead lets the robot go wider round an obstacle that sits
  on the path and makes the way back gentler;
* the **reference**: while no obstacle constrains the choice and the reference point is on
  the path, the path reference at tau itself (mode tracking), so an obstacle-free run tracks
  exactly what the method ``none`` tracks. Otherwise a point x that moves with the chosen
  velocity, rate-limited to ``accel_m_s2`` so the reference stays smooth, and kept within
  ``max_lag_m`` of the robot (mode avoiding while an obstacle constrains the choice, stopped
  when the chosen velocity is at rest, returning while it only pursues the carrot back to the
  path). Back on the path (within ``path_tolerance_m`` and moving with it) it tracks again.

The heading follows the path's heading at tau, unless the method also chooses a yaw rate
(the dynamic window does): then the reference heading integrates it.

The shared layer and its options are described in docs/methods/velocity_command.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.planning.avoidance.base import PlannerOutput, path_direction
from mecanav.planning.reference import TimedPolyline
from mecanav.types import AVOIDING, RETURNING, STOPPED, TRACKING, Reference

REST_SPEED_M_S = 0.01
"""A chosen velocity slower than this is at rest (mode stopped) [m/s]."""
HEADING_TOLERANCE_RAD = 0.02
"""Largest heading difference from the path's at which a method that turns may track again."""


@dataclass(frozen=True)
class CommandOptions:
    """How a velocity command follows the path (shared by the velocity-command methods)."""

    max_speed_m_s: float = 0.5
    """Fastest the method may command [m/s]; the preferred velocity is capped at it too."""
    lookahead_m: float = 1.0
    """How far along the path the carrot is ahead of the progress point [m]."""
    approach_s: float = 1.0
    """Off the path, the preferred speed falls below the nominal speed within this time of the
    carrot (which only happens when the carrot is the goal) [s]."""
    accel_m_s2: float = 2.0
    """Rate limit of the reference velocity when the chosen velocity changes [m/s²]."""
    path_tolerance_m: float = 0.01
    """Distance from the path (and speed difference, in m/s) within which the reference
    returns to tracking the path itself [m]."""
    max_lag_m: float = 0.15
    """Farthest the reference point may run ahead of the robot [m]."""

    def __post_init__(self) -> None:
        for name in (
            "max_speed_m_s",
            "lookahead_m",
            "approach_s",
            "accel_m_s2",
            "path_tolerance_m",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 (got {getattr(self, name)})")
        if not self.max_lag_m > 0:
            raise ValueError(f"max_lag_m: must be > 0 (got {self.max_lag_m})")


@dataclass(frozen=True)
class CommandState:
    """Per-world state of a velocity-command method, arrays with a leading world axis."""

    progress_s: np.ndarray
    """(N,) tau: time on the path reference the robot has progressed to [s]."""
    point_m: np.ndarray
    """(N, 2) reference point x (meaningful off the path; on it, x = r(tau)) [m]."""
    velocity_m_s: np.ndarray
    """(N, 2) reference velocity of the previous tick [m/s]."""
    heading_rad: np.ndarray
    """(N,) reference heading [rad]."""
    mode: np.ndarray
    """(N,) int8 mode of the previous tick."""
    command: np.ndarray
    """(N, 3) the method's choice of the previous tick (vx, vy [m/s], yaw rate [rad/s])."""


@dataclass(frozen=True)
class PathTargets:
    """The path at a tick's progress, and where the method would like to go."""

    base: Reference
    """The path reference at tau (N, 3 each)."""
    direction: np.ndarray
    """(N, 2) unit path direction at tau."""
    point_m: np.ndarray
    """(N, 2) reference point x [m]."""
    preferred_m_s: np.ndarray
    """(N, 2) preferred velocity, capped at max_speed_m_s [m/s]."""
    carrot_m: np.ndarray
    """(N, 2) the carrot, the point of the path lookahead_m ahead of the progress [m]."""


def init_state(reference: TimedPolyline, n_worlds: int) -> CommandState:
    """Every world tracking at the start of the path."""
    start = reference.sample(np.zeros(n_worlds))
    return CommandState(
        progress_s=np.zeros(n_worlds),
        point_m=start.pose[:, :2].copy(),
        velocity_m_s=np.zeros((n_worlds, 2)),
        heading_rad=start.pose[:, 2].copy(),
        mode=np.full(n_worlds, TRACKING, dtype=np.int8),
        command=np.zeros((n_worlds, 3)),
    )


def cap_speed(v: np.ndarray, max_speed: float) -> np.ndarray:
    """Velocities (..., 2) scaled down to at most ``max_speed`` [m/s], directions kept."""
    speed = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
    scale = np.where(speed > max_speed, max_speed / np.where(speed > 0, speed, 1.0), 1.0)
    return v * scale[..., None]


def path_targets(
    reference: TimedPolyline, state: CommandState, options: CommandOptions
) -> PathTargets:
    """The path at each world's progress, its reference point, carrot and preferred velocity."""
    n = len(state.progress_s)
    speed = reference.speed_m_s
    ahead = np.minimum(state.progress_s + options.lookahead_m / speed, reference.duration_s)
    both = reference.sample(np.concatenate([state.progress_s, ahead]))
    base = Reference(both.pose[:n], both.velocity[:n], both.acceleration[:n])
    carrot = both.pose[n:, :2]
    tracking = state.mode == TRACKING
    x = np.where(tracking[:, None], base.pose[:, :2], state.point_m)
    to_carrot = carrot - x
    dist = np.hypot(to_carrot[:, 0], to_carrot[:, 1])
    pursue_speed = speed * np.minimum(1.0, dist / (speed * options.approach_s))
    pursue = to_carrot * (pursue_speed / np.where(dist > 0, dist, 1.0))[:, None]
    v_path = base.velocity[:, :2]
    preferred = cap_speed(np.where(tracking[:, None], v_path, pursue), options.max_speed_m_s)
    return PathTargets(
        base=base,
        direction=path_direction(v_path, base.pose[:, 2]),
        point_m=x,
        preferred_m_s=preferred,
        carrot_m=carrot,
    )


def _rate_limit(v_prev: np.ndarray, v_cmd: np.ndarray, max_change: float) -> np.ndarray:
    """v_prev moved toward v_cmd (N, 2) by at most ``max_change`` [m/s]."""
    return v_prev + cap_speed(v_cmd - v_prev, max_change)


def advance(
    reference: TimedPolyline,
    state: CommandState,
    targets: PathTargets,
    command: np.ndarray,
    engaged: np.ndarray,
    robot_pose: np.ndarray,
    options: CommandOptions,
    dt_s: float,
    yaw_rate: np.ndarray | None = None,
) -> tuple[CommandState, PlannerOutput]:
    """This tick's reference and mode from the chosen velocity; the state for the next tick.

    Args:
        reference: The timed path.
        state: State from the previous tick.
        targets: :func:`path_targets` of ``state``.
        command: (N, 2) chosen world velocity [m/s].
        engaged: (N,) bool: an obstacle constrained the choice.
        robot_pose: (N, 3) the robot's pose as the planner knows it.
        options: How the command follows the path.
        dt_s: Control period [s].
        yaw_rate: (N,) chosen yaw rate [rad/s], or None to face along the path.

    Returns:
        (state, output) of this tick.
    """
    base, x = targets.base, targets.point_m
    v_path = base.velocity[:, :2]
    v_new = _rate_limit(state.velocity_m_s, command, options.accel_m_s2 * dt_s)
    speed = np.sqrt(command[:, 0] ** 2 + command[:, 1] ** 2)
    on_path = _on_path(state, targets, v_new, options)
    mode = np.where(
        engaged,
        np.where(speed < REST_SPEED_M_S, STOPPED, AVOIDING),
        np.where((state.mode == TRACKING) | on_path, TRACKING, RETURNING),
    ).astype(np.int8)
    tracking = mode == TRACKING
    heading = state.heading_rad if yaw_rate is not None else base.pose[:, 2]
    omega = yaw_rate if yaw_rate is not None else base.velocity[:, 2]
    pose = np.column_stack([x, heading])
    vel = np.column_stack([v_new, omega])
    acc = np.column_stack([(v_new - state.velocity_m_s) / dt_s, np.zeros(len(x))])
    t = tracking[:, None]
    ref = Reference(
        np.where(t, base.pose, pose),
        np.where(t, base.velocity, vel),
        np.where(t, base.acceleration, acc),
    )
    x_next = _leash(x + v_new * dt_s, robot_pose[:, :2], options.max_lag_m)
    step = np.sum((x_next - base.pose[:, :2]) * targets.direction, axis=1) / reference.speed_m_s
    tau = np.where(tracking, state.progress_s + dt_s, state.progress_s + step)
    tau = np.clip(tau, 0.0, reference.duration_s)
    next_heading = wrap_angle(state.heading_rad + omega * dt_s) if yaw_rate is not None else heading
    yaw = np.zeros(len(x)) if yaw_rate is None else yaw_rate
    new = CommandState(
        progress_s=tau,
        point_m=np.where(t, base.pose[:, :2] + v_path * dt_s, x_next),
        velocity_m_s=ref.velocity[:, :2].copy(),
        heading_rad=np.where(tracking, base.pose[:, 2], next_heading),
        mode=mode,
        command=np.column_stack([command, yaw]),
    )
    out = PlannerOutput(ref, targets.direction, mode, progress_s=state.progress_s)
    return new, out


def _on_path(
    state: CommandState, targets: PathTargets, v_new: np.ndarray, options: CommandOptions
) -> np.ndarray:
    """(N,) bool: the reference point is on the path, moving with it, facing along it."""
    off = targets.point_m - targets.base.pose[:, :2]
    dv = v_new - targets.base.velocity[:, :2]
    tol = options.path_tolerance_m
    close = (np.hypot(off[:, 0], off[:, 1]) < tol) & (np.hypot(dv[:, 0], dv[:, 1]) < tol)
    facing = np.abs(wrap_angle(state.heading_rad - targets.base.pose[:, 2])) < HEADING_TOLERANCE_RAD
    return close & facing


def _leash(x: np.ndarray, robot_xy: np.ndarray, max_lag: float) -> np.ndarray:
    """Reference points (N, 2) kept within ``max_lag`` of the robot [m]."""
    return robot_xy + cap_speed(x - robot_xy, max_lag)
