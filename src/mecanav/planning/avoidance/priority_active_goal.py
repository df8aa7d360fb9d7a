"""The way to the goal once the path has ended, for ``priority_active``.

The priority planner moves in the path's frame: progress along the path and an offset from
it. Once the progress has reached the path's end, the reference stands at the goal and every
candidate direction is a sideways move only, the way back to the path among them. A detour
round a cluster that reaches the end still out on one side then has one way home, straight
across to the goal, and where a disc behind the end lies within the robot's safety distance
of that line (a few centimetres may do it), the way back is never free and the robot waits at
the end, avoiding or returning with its offset held, until the time limit. Going a little past
the goal line first would open it.

So a world whose progress has reached the path's end while it is not tracking
(``goal_approach``) is taken to the goal by its own reference point: each tick, the first free
direction of a fan about the direction from that point to the goal (straight at it, then
``goal_fan_deg`` steps either way, the ones ahead past the goal line first, up to 90°) at the
nominal speed, slowed to stop at the goal; free means the straight motion, over the
prediction horizon or until the goal, keeps every track and echo point at its safety distance
(the priority planner's radii and velocities) and meets no near echo around it. With no free
direction the point stands. The reference point's velocity changes through the planner's
acceleration limit. On reaching the goal the world tracks the path's end again; the priority
planner's offset follows the point's sideways part throughout, so handing back is smooth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.planning.avoidance import stall
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput
from mecanav.planning.avoidance.priority import PriorityPlanner, PriorityState
from mecanav.types import TRACKING

ARRIVED_M = 1e-3
"""Distance of the reference point from the goal at which the approach ends [m]."""


@dataclass(frozen=True)
class GoalState:
    """Per-world approach to the goal after the path's end."""

    active: np.ndarray
    """(N,) bool: the world's reference is led to the goal by the approach."""
    point_m: np.ndarray
    """(N, 2) the approach's reference point [m]."""
    velocity_m_s: np.ndarray
    """(N, 2) the point's velocity [m/s]."""


def goal_init(n_worlds: int) -> GoalState:
    """No world approaching."""
    return GoalState(
        np.zeros(n_worlds, dtype=bool), np.zeros((n_worlds, 2)), np.zeros((n_worlds, 2))
    )


def fan_angles_rad(step_deg: float) -> np.ndarray:
    """(K,) turns off the direction to the goal in priority order [rad]: 0, then ``step_deg``
    steps alternately toward +1 and -1 (the caller's sign picks which is ahead), up to 90°."""
    n = int(np.floor(90.0 / step_deg + 1e-9)) if step_deg > 0.0 else 0
    out = [0.0]
    for k in range(1, n + 1):
        out += [k * step_deg, -k * step_deg]
    return np.deg2rad(np.array(out))


class GoalApproach:
    """Leads the worlds past their path's end to the goal (see the module docstring)."""

    def __init__(self, inner: PriorityPlanner, options: object, context: PlannerContext) -> None:
        """``options``: ``priority_active``'s (``goal_fan_deg``, ``accel_m_s2``, ``horizon_s``)."""
        self.inner, self.o = inner, options
        ref = context.reference
        self.end_s = float(ref.duration_s)
        end = ref.sample(np.array([self.end_s]))
        self.goal = np.asarray(end.pose[0, :2], dtype=float)
        self.speed = float(ref.speed_m_s)
        self.dt = context.control_period_s
        self.fan = fan_angles_rad(options.goal_fan_deg)
        self.brake = 0.5 * options.accel_m_s2
        """Deceleration the point stops at the goal with [m/s²]."""

    def starting(
        self, s: GoalState, inner: PriorityState, mode: np.ndarray, inp: PlannerInput, u: np.ndarray
    ) -> np.ndarray:
        """(N,) bool: the worlds the approach leads this tick: those already approaching, and
        those whose progress has reached the path's end while they do not track it; with
        ``goal_moving_range_m`` > 0, not those in which a moving track's surface lies within
        that distance of the robot's rim (a moving obstacle is then left to the priority
        planner, which may yield, stop or move away; ``u`` (N, 2) is the path's direction)."""
        want = s.active | ((inner.progress_s >= self.end_s) & (mode != TRACKING))
        idx = np.flatnonzero(want)
        no_tracks = inp.tracks is None or inp.tracks.capacity == 0
        if idx.size == 0 or no_tracks or self.o.goal_moving_range_m <= 0.0:
            return want
        sub = stall.take(inp, idx, len(want))
        valid, pos, vel, _ = self.inner._threat_tables(sub, u[idx])
        moving = valid & (np.hypot(vel[..., 0], vel[..., 1]) > 0.0)
        rel = pos - sub.pose[:, None, :2]
        rim = (
            np.hypot(rel[..., 0], rel[..., 1])
            - self.inner.safe_m
            - self.inner.extra_radius(sub.tracks)
        )
        near = (moving & (rim + self.o.clearance_m < self.o.goal_moving_range_m)).any(axis=1)
        out = want.copy()
        out[idx[near]] = False
        return out

    def step(
        self,
        s: GoalState,
        leading: np.ndarray,
        ref_xy: np.ndarray,
        ref_vel: np.ndarray,
        inp: PlannerInput,
        u: np.ndarray,
        factor: np.ndarray,
    ) -> tuple[GoalState, np.ndarray, np.ndarray, np.ndarray]:
        """The approach one tick later for the worlds ``leading`` (N,), which start from the
        reference position ``ref_xy`` and velocity ``ref_vel`` (N, 2) where they begin; ``u``
        (N, 2) is the path's direction at its end, ``factor`` (N,) the speed limit's fraction of
        the nominal speed. Returns the state, the point (N, 2) and
        its velocity (N, 2) this tick (meaningful where ``leading``), and (N,) bool: arrived
        (the world tracks the path's end from the next tick on)."""
        begin = leading & ~s.active
        point = np.where(begin[:, None], ref_xy, s.point_m)
        vel = np.where(begin[:, None], ref_vel, s.velocity_m_s)
        idx = np.flatnonzero(leading)
        if idx.size == 0:
            return replace(s, active=leading), point, vel, np.zeros(len(leading), dtype=bool)
        n = len(leading)
        want = self._target(point[idx], stall.take(inp, idx, n), u[idx], factor[idx])
        dv = want - vel[idx]
        top = self.o.accel_m_s2 * self.dt
        norm = np.hypot(dv[:, 0], dv[:, 1])
        dv = dv * np.minimum(1.0, top / np.maximum(norm, 1e-12))[:, None]
        vel = vel.copy()
        vel[idx] = vel[idx] + dv
        point = point.copy()
        point[idx] = point[idx] + vel[idx] * self.dt
        gap = point - self.goal
        arrived = leading & (np.hypot(gap[:, 0], gap[:, 1]) < ARRIVED_M)
        point[arrived] = self.goal
        vel[arrived] = 0.0
        active = leading & ~arrived
        return GoalState(active, point, vel), point, vel, arrived

    def _target(
        self, point: np.ndarray, inp: PlannerInput, u: np.ndarray, factor: np.ndarray
    ) -> np.ndarray:
        """(A, 2) velocity the point is to take: the first free direction of the fan at the
        speed that stops at the goal (times ``factor`` (A,)), or 0."""
        to_goal = self.goal - point
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        speed = np.minimum(self.speed * factor, np.sqrt(2.0 * self.brake * dist))
        base = np.arctan2(to_goal[:, 1], to_goal[:, 0])
        # the turn that heads past the goal line (along u) comes first in each pair
        ahead = np.sign(u[:, 0] * to_goal[:, 1] - u[:, 1] * to_goal[:, 0])
        ahead = np.where(ahead == 0.0, 1.0, -ahead)
        ang = base[:, None] + ahead[:, None] * self.fan[None, :]
        vel = speed[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=2)
        free = self._free(inp, vel, dist / np.maximum(speed, 1e-6), u)
        first = np.argmax(free, axis=1)
        rows = np.arange(len(point))
        return np.where(free.any(axis=1)[:, None], vel[rows, first], 0.0)

    def _free(
        self, inp: PlannerInput, vel: np.ndarray, to_goal_s: np.ndarray, u: np.ndarray
    ) -> np.ndarray:
        """(A, K) bool: moving straight at ``vel`` (A, K, 2) over the horizon, or for
        ``to_goal_s`` (A,) if shorter, keeps every track and near echo point at its safety
        distance (or, inside it already, no closer), and no echo blocks the direction;
        ``u`` (A, 2) is the path's direction (for the tracks' crossing direction)."""
        inner = self.inner
        p = inp.pose[:, :2]
        valid, pos, ovel, _ = inner._threat_tables(inp, u)
        obj = inner._objects(inp, valid, pos, ovel)
        horizon = np.minimum(self.o.horizon_s, to_goal_s)[:, None, None]
        dp = (p[:, None, :] - obj.pos)[:, None, :, :]  # (A, 1, O, 2)
        rel = vel[:, :, None, :] - obj.vel[:, None, :, :]  # (A, K, O, 2)
        rel2 = np.sum(rel * rel, axis=-1)
        t = np.clip(-np.sum(dp * rel, axis=-1) / np.maximum(rel2, 1e-12), 0.0, horizon)
        gap = dp + rel * t[..., None]
        closest = np.hypot(gap[..., 0], gap[..., 1])
        now = np.hypot(dp[..., 0], dp[..., 1])[:, 0]
        need = np.minimum(obj.safe_m, now - 0.01)[:, None, :]
        clear = np.all((closest >= need) | ~obj.valid[:, None, :], axis=2)
        return clear & inner._echo_free(inp, vel)
