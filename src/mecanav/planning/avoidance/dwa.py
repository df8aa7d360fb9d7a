"""``dwa``: the dynamic window approach (Fox, Burgard and Thrun 1997) for the Mecanum base.

Each tick the method samples body-frame twists (vx, vy, ω) in the *dynamic window*: the twists
the robot can reach from its present one within one control period. For the Mecanum base the
minimum-norm wheel torques of a body force (Fx, Fy) and yaw moment Mz stay within the stall
torque τ exactly when |Fx| + |Fy| + |Mz| / L ≤ 4τ / r, so the window is an octahedron around
the present twist, with semi-axes ``accel_fraction`` · 4τ / (r m̄) · Δt for vx and vy and
``accel_fraction`` · 4τ L / (r Ī) · Δt for ω (the rest of the torque is left to the tracking
controller and friction). Twists whose wheel speeds exceed the motors' no-load speed
(|vx| + |vy| + L|ω| ≤ r ω_max) or whose speed exceeds ``max_speed_m_s`` are dropped.

Each sample is rolled out over ``horizon_s`` at constant body twist (an arc), against the
tracked obstacles moving at constant velocity. A sample that comes within ``clearance_m`` of an
obstacle within the horizon is inadmissible. The admissible ones are scored as in Fox et al.,
G = α·progress + β·clearance + γ·speed + δ·yaw, where progress is how far the rollout ends
along the path's direction (Fox et al.'s heading term, with the path in place of the goal),
clearance the smallest gap along it (capped at ``clearance_cap_m``), speed its speed and yaw
how near its final heading is to the path's; the best is taken. When no sample is admissible the one with
the largest smallest gap is taken. When no obstacle comes within ``clearance_cap_m`` of any
rollout, nothing constrains the robot and it follows the preferred velocity (back to the path
toward its carrot). Rewarding progress along the path rather than toward the carrot leaves
the robot free to go to either side of an obstacle that sits on the path: toward the carrot,
which then lies behind the obstacle, the two sides score alike and the robot dithers.

What it assumes, its options and its known failure modes: docs/methods/dwa.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.model.params import RobotParams
from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    register_planner,
)
from mecanav.planning.avoidance.command import (
    CommandOptions,
    CommandState,
    advance,
    init_state,
    path_targets,
)
from mecanav.planning.avoidance.neighbours import (
    ObstacleOptions,
    gather,
    nearest_first,
    neighbours,
)

BLOCK_ELEMENTS = 1 << 20
"""(world, sample, obstacle, time) entries rolled out at a time, which bounds the memory."""


@dataclass(frozen=True)
class DwaOptions(ObstacleOptions, CommandOptions):
    """Options of ``dwa`` (``[avoidance]`` table)."""

    horizon_s: float = 2.0
    """Length of each rollout [s]."""
    rollout_samples: int = 10
    """Points checked along each rollout (evenly in time, the last at the horizon)."""
    grid_xy: int = 9
    """Grid points across the window along vx and along vy (odd keeps the present twist)."""
    grid_yaw: int = 5
    """Grid points across the window along ω."""
    accel_fraction: float = 0.5
    """Share of the stall-torque acceleration the window spans."""
    heading_weight: float = 1.0
    """α: weight of the progress along the path's direction."""
    clearance_weight: float = 0.5
    """β: weight of the clearance."""
    speed_weight: float = 0.1
    """γ: weight of the speed."""
    yaw_weight: float = 0.2
    """δ: weight of facing along the path at the horizon."""
    clearance_cap_m: float = 0.5
    """Gaps beyond this score as free, and obstacles beyond it constrain nothing [m]."""
    neighbor_dist_m: float = 3.0
    """Obstacles whose centre is farther than this are ignored [m]."""
    max_neighbors: int = 8
    """Most obstacles considered, nearest first."""

    def __post_init__(self) -> None:
        CommandOptions.__post_init__(self)
        self._check_obstacles()
        for name in ("horizon_s", "clearance_cap_m", "neighbor_dist_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 (got {getattr(self, name)})")
        if not 0 < self.accel_fraction <= 1:
            raise ValueError(f"accel_fraction: must be in (0, 1] (got {self.accel_fraction})")
        for name in ("heading_weight", "clearance_weight", "speed_weight", "yaw_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 (got {getattr(self, name)})")
        for name in ("rollout_samples", "grid_xy", "grid_yaw", "max_neighbors"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be an integer >= 1 (got {value!r})")


def window_offsets(options: DwaOptions) -> np.ndarray:
    """(C, 3) unit-window grid points (gx, gy, gω) with |gx| + |gy| + |gω| ≤ 1."""
    axis = np.linspace(-1.0, 1.0, options.grid_xy) if options.grid_xy > 1 else np.zeros(1)
    yaw = np.linspace(-1.0, 1.0, options.grid_yaw) if options.grid_yaw > 1 else np.zeros(1)
    g = np.stack(np.meshgrid(axis, axis, yaw, indexing="ij"), axis=-1).reshape(-1, 3)
    return g[np.abs(g).sum(axis=1) <= 1.0 + 1e-12]


def window_size(params: RobotParams, fraction: float, dt_s: float) -> tuple[float, float]:
    """Semi-axes of the dynamic window over one period: (Δv [m/s], Δω [rad/s])."""
    force = 4.0 * params.max_wheel_torque_nm / params.wheel_radius_m
    dv = fraction * force / params.mass_bar_kg * dt_s
    dw = fraction * force * params.lever_m / params.inertia_bar_kg_m2 * dt_s
    return dv, dw


def rollout_offsets(theta: np.ndarray, twist: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Displacements (W, C, M, 2) after ``times`` (M,) at constant body twist (W, C, 3) from
    headings ``theta`` (W,) [m]."""
    vx, vy, w = twist[..., 0:1], twist[..., 1:2], twist[..., 2:3]
    th0 = theta[:, None, None]
    s = times[None, None, :]
    c0, s0 = np.cos(th0), np.sin(th0)
    turning = np.abs(w) > 1e-6
    w_safe = np.where(turning, w, 1.0)
    phi = th0 + w * s
    c1, s1 = np.cos(phi), np.sin(phi)
    ax = np.where(turning, (s1 - s0) / w_safe, s * c0 - 0.5 * w * s * s * s0)
    ay = np.where(turning, (c0 - c1) / w_safe, s * s0 + 0.5 * w * s * s * c0)
    bx, by = -ay, ax  # the integral of the body y axis is the x one turned by +90°
    return np.stack([ax * vx + bx * vy, ay * vx + by * vy], axis=-1)


class DwaPlanner:
    """The dynamic window over N worlds (pure functions of a :class:`CommandState`)."""

    def __init__(self, options: DwaOptions, context: PlannerContext) -> None:
        self.o, self.ctx = options, context
        self.grid = window_offsets(options)
        self.dv, self.dw = window_size(
            context.params, options.accel_fraction, context.control_period_s
        )
        self.times = (
            options.horizon_s
            * np.arange(1, options.rollout_samples + 1)
            / (options.rollout_samples)
        )
        self.wheel_limit = context.params.max_wheel_speed_rad_s * context.params.wheel_radius_m

    def init(self, n_worlds: int) -> CommandState:
        """All worlds tracking at the start of the path."""
        return init_state(self.ctx.reference, n_worlds)

    def samples(self, pose: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body twists (W, C, 3) of the window around each robot's present twist, and which
        respect the wheel-speed and max-speed limits (W, C)."""
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        vx = c * velocity[:, 0] + s * velocity[:, 1]
        vy = c * velocity[:, 1] - s * velocity[:, 0]
        now = np.stack([vx, vy, velocity[:, 2]], axis=-1)
        scale = np.array([self.dv, self.dv, self.dw])
        twist = now[:, None, :] + self.grid[None] * scale
        wheels = (
            np.abs(twist[..., 0])
            + np.abs(twist[..., 1])
            + self.ctx.params.lever_m * np.abs(twist[..., 2])
        )
        speed = np.hypot(twist[..., 0], twist[..., 1])
        return twist, (wheels <= self.wheel_limit) & (speed <= self.o.max_speed_m_s)

    def _gaps(
        self,
        pose: np.ndarray,
        twist: np.ndarray,
        rel: np.ndarray,
        vel: np.ndarray,
        radius: np.ndarray,
        active: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Smallest gap along each rollout (W, C) [m] and each rollout's end offset (W, C, 2)."""
        n, c, k, m = twist.shape[0], twist.shape[1], rel.shape[1], len(self.times)
        block = max(1, BLOCK_ELEMENTS // max(1, c * k * m))
        gaps = np.empty((n, c))
        ends = np.empty((n, c, 2))
        for lo in range(0, n, block):  # blocks of worlds bound the memory, not a loop per world
            sl = slice(lo, lo + block)
            off = rollout_offsets(pose[sl, 2], twist[sl], self.times)  # (B, C, M, 2)
            obst = rel[sl, :, None, :] + vel[sl, :, None, :] * self.times[None, None, :, None]
            d = off[:, :, None] - obst[:, None]  # (B, C, K, M, 2)
            dist = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2) - radius[sl, None, :, None]
            dist = np.where(active[sl, None, :, None], dist, np.inf)
            gaps[sl] = dist.min(axis=(2, 3), initial=np.inf)
            ends[sl] = off[:, :, -1]
        return gaps, ends

    def choose(
        self,
        inp: PlannerInput,
        path_dir: np.ndarray,
        path_heading: np.ndarray,
        rows: np.ndarray,
        rel: np.ndarray,
        vel: np.ndarray,
        radius: np.ndarray,
        active: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For worlds ``rows``: world velocity (W, 2), yaw rate (W,) and engaged (W,)."""
        o = self.o
        pose, velocity = inp.pose[rows], inp.velocity[rows]
        twist, ok = self.samples(pose, velocity)
        gaps, ends = self._gaps(pose, twist, rel, vel, radius, active)
        horizon = o.horizon_s
        u = path_dir[rows]
        progress = (ends[..., 0] * u[:, None, 0] + ends[..., 1] * u[:, None, 1]) / (
            o.max_speed_m_s * horizon
        )
        clearance = np.minimum(gaps, o.clearance_cap_m) / o.clearance_cap_m
        speed = np.hypot(twist[..., 0], twist[..., 1]) / o.max_speed_m_s
        yaw_err = wrap_angle(pose[:, 2:3] + twist[..., 2] * horizon - path_heading[rows, None])
        yaw = 1.0 - np.abs(yaw_err) / np.pi
        score = (
            o.heading_weight * progress
            + o.clearance_weight * clearance
            + o.speed_weight * speed
            + o.yaw_weight * yaw
        )
        admissible = ok & (gaps > 0.0)
        score = np.where(admissible, score, -np.inf)
        least_bad = np.argmax(np.where(ok, gaps, -np.inf), axis=1)
        best = np.where(admissible.any(axis=1), np.argmax(score, axis=1), least_bad)
        pick = twist[np.arange(len(rows)), best]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        world = np.stack([c * pick[:, 0] - s * pick[:, 1], s * pick[:, 0] + c * pick[:, 1]], axis=1)
        engaged = np.min(np.where(ok, gaps, np.inf), axis=1) < o.clearance_cap_m
        return world, pick[:, 2], engaged

    def plan(self, state: CommandState, inp: PlannerInput) -> tuple[CommandState, PlannerOutput]:
        """One tick: window, rollouts, scores; the reference."""
        o = self.o
        targets = path_targets(self.ctx.reference, state, o)
        base = targets.base
        pref = targets.preferred_m_s
        obstacles = neighbours(inp, self.ctx, o)
        # off the chosen twists, the heading turns back to the path's over the lookahead
        yaw_rate = (
            base.velocity[:, 2] + wrap_angle(base.pose[:, 2] - state.heading_rad) / o.approach_s
        )
        command = pref.copy()
        engaged = np.zeros(len(pref), dtype=bool)
        rel = obstacles.position_m - inp.pose[:, None, :2]
        d2 = rel[..., 0] ** 2 + rel[..., 1] ** 2
        eligible = obstacles.valid & (d2 < o.neighbor_dist_m**2)
        rows = np.nonzero(eligible.any(axis=1))[0]
        if len(rows):
            order, active = nearest_first(rel[rows], eligible[rows], o.max_neighbors)
            radius = (
                self.ctx.params.radius_m + gather(obstacles.radius_m[rows], order) + o.clearance_m
            )
            world, w, hit = self.choose(
                inp, targets.direction, base.pose[:, 2], rows, gather(rel[rows], order),
                gather(obstacles.velocity_m_s[rows], order), radius, active,
            )  # fmt: skip
            sel = rows[hit]
            command[sel], yaw_rate[sel], engaged[sel] = world[hit], w[hit], True
        return advance(
            self.ctx.reference, state, targets, command, engaged, inp.pose, o,
            self.ctx.control_period_s, yaw_rate=yaw_rate,
        )  # fmt: skip


@register_planner("dwa", DwaOptions)
def _dwa(options: DwaOptions, context: PlannerContext) -> DwaPlanner:
    return DwaPlanner(options, context)
