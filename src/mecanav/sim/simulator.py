"""The batch simulator: N independent worlds step together on one clock.

Each control tick runs three phases, in this order:

1. decide: every world's controller reads the same snapshot (state and obstacles at t_k) and
   computes wheel torques, held constant (zero-order hold) until the next tick;
2. integrate: the dynamics advance with fixed RK4 steps of ``dt_s`` over the control period,
   and the obstacles move to t_k+1 (their motion is closed-form in time);
3. check: contacts (edge-to-edge distance < 0, counted, no contact physics) and goal arrival.

A world that has reached its goal keeps being simulated (its reference rests at the goal) so
that the batch stays rectangular; its metrics are cut at its arrival tick. Nothing a world
computes depends on any other world, so world i of a batch equals world i run alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from mecanav.control.backstepping import Reference
from mecanav.control.registry import Controller
from mecanav.model import dynamics
from mecanav.model.params import RobotParams
from mecanav.planning.reference import TimedPolyline
from mecanav.sim.recording import Recorder, Recording
from mecanav.world.obstacles import ObstacleField, obstacle_states


@dataclass(frozen=True)
class SimConfig:
    """Clock and stopping rules of a run."""

    dt_s: float = 0.02
    """Dynamics integration step [s]."""
    control_period_s: float = 0.02
    """Controller period; torques are held between ticks [s]."""
    duration_s: float | None = None
    """Longest simulated time [s]; None = reference duration + 10 s."""
    goal_tolerance_m: float = 0.01
    """Distance to the goal that counts as arrival [m]."""
    seed: int = 0
    """Seed from which every random stream of the run derives."""
    record: bool = True
    """Keep every channel at every tick (False keeps only the robot state, for speed)."""

    def __post_init__(self) -> None:
        for name in ("dt_s", "control_period_s", "goal_tolerance_m"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0 (got {value})")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError(f"duration_s: must be > 0 (got {self.duration_s})")
        ratio = self.control_period_s / self.dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control_period_s: must be a whole multiple of dt_s "
                f"(got {self.control_period_s} / {self.dt_s})"
            )

    @property
    def substeps(self) -> int:
        """Dynamics steps per control tick."""
        return round(self.control_period_s / self.dt_s)


@dataclass
class Batch:
    """Everything N worlds share or hold each: robot, path, controller, obstacles, start."""

    params: RobotParams
    reference: TimedPolyline
    controller: Controller
    initial_state: np.ndarray
    """(N, 6) initial x, y, theta, xdot, ydot, thetadot."""
    obstacles: ObstacleField | None = None
    seeds: np.ndarray | None = None
    """(N,) per-world seeds for random streams."""
    meta: dict = field(default_factory=dict)

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.initial_state.shape[0])


def start_state(
    reference: TimedPolyline, n_worlds: int, offset: np.ndarray | None = None
) -> np.ndarray:
    """(N, 6) states at rest on the reference's start pose, plus an optional (3,) offset."""
    pose = np.append(reference.points_m[0], reference.initial_heading_rad)
    if offset is not None:
        pose = pose + np.asarray(offset, dtype=float)
    state = np.zeros((n_worlds, 6))
    state[:, :3] = pose
    return state


def _obstacle_positions(batch: Batch, t: float) -> np.ndarray | None:
    if batch.obstacles is None:
        return None
    return obstacle_states(batch.obstacles, t)[0]


def _tick_channels(
    batch: Batch,
    config: SimConfig,
    state: np.ndarray,
    ref_pose: np.ndarray,
    tau: np.ndarray,
    t: float,
) -> dict[str, np.ndarray]:
    """What one tick records; derived channels are filled in once at the end."""
    if not config.record:
        return {"state": state}
    chans = {"state": state, "ref": ref_pose, "command": tau}
    obs = _obstacle_positions(batch, t)
    if obs is not None:
        chans["obstacles"] = obs
    return chans


def _derive_channels(rec: Recording, params: RobotParams) -> None:
    """Wheel speeds and applied torques for every tick, in one vectorized pass."""
    if "command" not in rec.channels:
        return
    state, command = rec.channels["state"], rec.channels.pop("command")
    flat_state = state.reshape(-1, 6)
    rec.channels["wheel_speed"] = dynamics.wheel_speeds(flat_state, params).reshape(
        *state.shape[:2], 4
    )
    applied = dynamics.applied_torque(flat_state, command.reshape(-1, 4), params)
    rec.channels["torque"] = applied.reshape(command.shape)


def _tick_reference(plan: Reference, k: int, n: int) -> Reference:
    """Row k of a precomputed reference, broadcast to N worlds."""
    shape = (n, 3)
    return Reference(
        np.broadcast_to(plan.pose[k], shape),
        np.broadcast_to(plan.velocity[k], shape),
        np.broadcast_to(plan.acceleration[k], shape),
    )


def run(batch: Batch, config: SimConfig) -> Recording:
    """Simulate every world of ``batch`` until all reach the goal or time runs out."""
    wall0 = time.perf_counter()
    ref, params = batch.reference, batch.params
    n = batch.n_worlds
    horizon = config.duration_s if config.duration_s is not None else ref.duration_s + 10.0
    n_ticks = int(np.floor(horizon / config.control_period_s + 1e-9))
    goal, last_corner = ref.goal_m, ref.last_corner_time_s
    state = np.array(batch.initial_state, dtype=float)
    reached = np.zeros(n, dtype=bool)
    arrival = np.full(n, n_ticks, dtype=int)
    recorder = Recorder()
    steps = 0
    plan = ref.sample(np.arange(n_ticks + 1) * config.control_period_s)
    for k in range(n_ticks + 1):
        t = k * config.control_period_s
        # check (for the state just integrated)
        if t >= last_corner:
            near = np.hypot(state[:, 0] - goal[0], state[:, 1] - goal[1]) < config.goal_tolerance_m
            newly = near & ~reached
            arrival[newly] = k
            reached |= near
        # decide
        r = _tick_reference(plan, k, n)
        tau = batch.controller.torque(state, r)
        recorder.add(t, **_tick_channels(batch, config, state, r.pose, tau, t))
        if reached.all() or k == n_ticks:
            break
        # integrate
        for _ in range(config.substeps):
            state = dynamics.step(state, tau, config.dt_s, params)
        steps += config.substeps
    meta = {
        "dt_s": config.dt_s,
        "control_period_s": config.control_period_s,
        "sim_steps": steps,
        "wall_time_s": time.perf_counter() - wall0,
        "reference_points_m": ref.points_m,
        "reference_length_m": ref.length_m,
        "reference_duration_s": ref.duration_s,
        "robot_radius_m": params.radius_m,
        **batch.meta,
    }
    if batch.obstacles is not None:
        meta["obstacle_radius_m"] = batch.obstacles.radius_m
        meta["obstacle_active"] = batch.obstacles.active
    arrival = np.minimum(arrival, recorder.n_ticks - 1)
    rec = recorder.finish(reached, arrival, meta)
    _derive_channels(rec, params)
    rec.meta["wall_time_s"] = time.perf_counter() - wall0
    return rec
