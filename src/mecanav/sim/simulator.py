"""The batch simulator: N independent worlds step together on one clock.

Each control tick runs three phases, in this order:

1. decide: every world reads the same snapshot at t_k: obstacles move to t_k (closed form), the
   batch's sensor reads what is due in (t_k-1, t_k] (the sensor faults of
   :mod:`mecanav.sim.faults` rewrite its readings), the tracker takes the readings and the same
   snapshot, the avoidance method picks the reference, the controller computes wheel torques
   (the wheel monitor of :mod:`mecanav.control.reallocation` moves them off wheels it found
   failed), held until the next tick;
2. integrate: the dynamics advance with fixed RK4 steps of ``dt_s`` over the control period,
   each wheel fault scaling its wheel's torque (odometry integrates the measured wheel speeds
   alongside, with any encoder bias); a state that stops being finite stops the run;
3. check: arrival at the goal; contacts (edge-to-edge distance < 0) are counted from the
   record, with no contact physics.

A world's metrics are cut at its arrival tick. Once enough worlds have arrived, the run steps
only those still on their way (:mod:`mecanav.sim.compaction`); the record keeps the batch
rectangular, each arrived world's channels holding their values of its last tick stepped (a run
with odometry or faults steps every world to the end, its reference resting at the goal).
Nothing a world computes depends on any other world, so world i of a batch equals world i
run alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mecanav import numerics
from mecanav.bounds import bounded, check_bounds
from mecanav.control.actuation import fuse
from mecanav.control.reallocation import WheelMonitor
from mecanav.control.registry import Controller, with_kernels
from mecanav.model import dynamics
from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracker, TrackerInput
from mecanav.perception.health import SensorHealthMonitor, trusted_readings
from mecanav.perception.odometry import encoder_noise, odometry_step
from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance.base import Planner, PlannerInput, TrackOnly, path_direction
from mecanav.planning.reference import TimedPolyline
from mecanav.sensing.base import Readings, Sensor, WorldSnapshot
from mecanav.sim import compaction
from mecanav.sim.derived import derive_channels
from mecanav.sim.faults import (
    FaultSchedule,
    apply_sensor_faults,
    encoder_bias,
    stuck_init,
    wheel_factor,
)
from mecanav.sim.recording import BUFFER_MIN_WORLDS, Recorder, Recording
from mecanav.types import Reference, built
from mecanav.world.obstacles import ObstacleField, obstacle_states, obstacle_states_at

FRAMES_AHEAD = 64
"""Ticks of obstacle positions a small batch's run makes in one kernel call."""

SLOTS = (
    "ref", "command", "mode", "progress", "track_id", "track_pos", "track_vel", "track_dir",
    "track_cov", "wheel_health",
)  # fmt: skip
"""The channels the recorder copies into its preallocated arrays at any batch size: arrays
the tracker, the planner and the actuation write again two ticks later (the loop's inputs
say ``reuse``), and the covariances' strided blocks; their one copy is into their slot."""


@dataclass(frozen=True)
class SimConfig:
    """Clock and stopping rules of a run."""

    dt_s: float = bounded(0.02, "(0, 1]", "s")
    """Dynamics integration step [s]."""
    control_period_s: float = bounded(0.02, "(0, 1]", "s")
    """Controller period; torques are held between ticks [s]."""
    duration_s: float | None = bounded(None, "(0, 3600]", "s")
    """Longest simulated time [s]; None = reference duration + 10 s."""
    goal_tolerance_m: float = bounded(0.01, "(0, 10]", "m")
    """Distance to the goal that counts as arrival [m]."""
    seed: int = bounded(0, "[0, 9223372036854775807]")
    """Seed from which every random stream of the run derives (0 to 2^63 - 1)."""
    record: bool = True
    """Keep every channel at every tick (False keeps only the robot state, for speed)."""
    kernels: Literal["compiled", "numpy"] = "compiled"
    """Arithmetic of the dynamics and the controller: numba kernels, or the numpy reference."""

    def __post_init__(self) -> None:
        for name in ("dt_s", "control_period_s", "goal_tolerance_m"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0 (got {value})")
        if self.kernels not in ("compiled", "numpy"):
            raise ValueError(f"kernels: must be 'compiled' or 'numpy' (got {self.kernels!r})")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError(f"duration_s: must be > 0 (got {self.duration_s})")
        check_bounds(self)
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
    """Everything N worlds share or hold each: robot, path, controller, sensing, start."""

    params: RobotParams
    reference: TimedPolyline
    controller: Controller
    initial_state: np.ndarray
    """(N, 6) initial x, y, theta, xdot, ydot, thetadot."""
    obstacles: ObstacleField | None = None
    seeds: np.ndarray | None = None
    """(N,) per-world seeds for random streams."""
    sensor: Sensor | None = None
    """The sensor every world reads (None: no sensing)."""
    tracker: Tracker | None = None
    planner: Planner = field(default_factory=TrackOnly)
    odometry: bool = False
    """Give perception and planning the dead-reckoned pose instead of the true one."""
    encoder_noise_std_rad_s: float = 0.0
    """Wheel-encoder speed noise of the odometry [rad/s]."""
    faults: FaultSchedule | None = None
    """Sensor and wheel faults of every world (None: none)."""
    monitor: WheelMonitor | None = None
    """Wheel fault detection and torque reallocation (None: off)."""
    health: SensorHealthMonitor | None = None
    """The sensor health monitor (None: every sensor trusted)."""
    meta: dict = field(default_factory=dict)

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.initial_state.shape[0])

    def world_seeds(self) -> np.ndarray:
        """(N,) seeds, zeros when none were given."""
        if self.seeds is None:
            return np.zeros(self.n_worlds, dtype=np.uint64)
        return np.asarray(self.seeds, dtype=np.uint64)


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


def _rows(a: np.ndarray, k: int, n: int) -> np.ndarray:
    """Row k of a read-only (T, W) array as an (N, W) read-only view (a slice for one world)."""
    return a[k : k + 1] if n == 1 else np.broadcast_to(a[k], (n, a.shape[1]))


def _tick_reference(
    plan: Reference, direction: np.ndarray, k: int, n: int
) -> tuple[Reference, np.ndarray]:
    """Row k of a precomputed (read-only) reference and of its (T, 2) path directions,
    broadcast to N worlds (slices for one)."""
    if n == 1:
        ref = built(
            Reference, pose=plan.pose[k : k + 1], velocity=plan.velocity[k : k + 1],
            acceleration=plan.acceleration[k : k + 1],
        )  # fmt: skip
        return ref, direction[k : k + 1]
    rows = (_rows(plan.pose, k, n), _rows(plan.velocity, k, n), _rows(plan.acceleration, k, n))
    return Reference(*rows), _rows(direction, k, n)


def _forward_fill(direction: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Path directions (T, 2) where the reference rests replaced by the nearest moving one."""
    moving = np.hypot(velocity[:, 0], velocity[:, 1]) > 1e-6
    if not moving.any():
        return direction
    idx = np.where(moving, np.arange(len(moving)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(moving))
    idx = np.where(idx < 0, first, idx)
    return direction[idx]


class _Run:
    """The mutable state of one run; each method is one phase of a tick."""

    def __init__(self, batch: Batch, config: SimConfig, n_ticks: int) -> None:
        self.b, self.cfg = batch, config
        self.n = n = batch.n_worlds
        """Worlds stepped (fewer than the batch's once arrived worlds are taken out)."""
        self.state = np.array(batch.initial_state, dtype=float)
        self.pose_est = self.state[:, :3].copy()
        self.seeds = batch.world_seeds()
        self.base = batch.reference.sample(np.arange(n_ticks + 1) * config.control_period_s)
        for a in (self.base.pose, self.base.velocity, self.base.acceleration):
            a.setflags(write=False)
        self.tracker_state = batch.tracker.init(n) if batch.tracker is not None else None
        self.planner_state = batch.planner.init(n)
        self.base_dir = _forward_fill(
            path_direction(self.base.velocity, self.base.pose[:, 2]), self.base.velocity
        )
        self.base_dir.setflags(write=False)
        self.path_dir = np.broadcast_to(self.base_dir[0], (n, 2))
        n_sensors = batch.sensor.n_sensors if batch.sensor is not None else 0
        self.last_ranges = np.full((n, n_sensors), np.nan)
        self.held = stuck_init(batch.faults, n_sensors)
        self.monitor_state = batch.monitor.init(n) if batch.monitor is not None else None
        self.readings: Readings | None = None
        self.sensor_ok: np.ndarray | None = None
        self.tracks: Tracks | None = None
        """The track table of the last decide phase (the tracker's state since then)."""
        self.health_state = batch.health.init(n) if batch.health is not None else None
        self.recorder = Recorder(n_ticks + 1, SLOTS)
        self.n_ticks = n_ticks
        """The run's last tick."""
        self.frames: tuple | None = None
        """(first tick, end tick, obstacles, times, positions, velocities) of the obstacle
        frames made ahead (:meth:`_obstacles_at`)."""
        self.steps = 0
        self.substeps = config.substeps
        """Dynamics steps per control tick."""
        self.compiled = config.kernels == "compiled"
        self.controller = with_kernels(batch.controller, self.compiled)
        self.all_ok = True
        """Whether the health monitor's latest verdict trusts every sensor."""
        plain = not batch.odometry and (batch.faults is None or not batch.faults.has_wheel_faults)
        self.actuation = (
            fuse(self.controller, batch.monitor, batch.params, config.dt_s, config.substeps)
            if self.compiled and plain
            else None
        )
        """Controller, wheel monitor and RK4 in one kernel call (None: one after another);
        it then holds the wheel monitor's state (``monitor_state`` is only the initial one)."""
        if self.actuation is not None:
            self.actuation.hold(self.monitor_state, n)
        self.next_state: np.ndarray | None = None
        """The state one period on, when the decide phase's actuation integrated it."""
        self.finite = False
        """Whether the fused actuation found the state it integrated finite."""
        self.checked = False
        """Whether the last integrate phase's state is known to be finite."""
        self.rows: np.ndarray | None = None
        """The batch's worlds stepped, in order (None: all of them)."""
        self.obstacles = batch.obstacles
        """The obstacles of the worlds stepped."""
        self.droppable = not batch.odometry and batch.faults is None
        """Whether arrived worlds may be taken out (:mod:`mecanav.sim.compaction`)."""
        self.keeps = n < BUFFER_MIN_WORLDS
        """Whether the recorder keeps the arrays it is handed (lists of ticks) but for those
        of :data:`SLOTS`, instead of copying every channel into its preallocated arrays."""
        self.sensor, self.tracker, self.planner = batch.sensor, batch.tracker, batch.planner
        self.health_monitor, self.odometry = batch.health, batch.odometry
        self.sensor_faults = batch.faults is not None and batch.faults.has_sensor_faults
        self.period = config.control_period_s
        """The batch's stages and settings read at every tick, and the control period [s]."""

    def sense(self, k: int, t: float) -> dict[str, np.ndarray]:
        """Obstacles at t, the sensor's readings due in (t_prev, t], tracker update; returns
        the tick's channels so far, the state first."""
        out = {"state": self.state}
        obstacles = self.obstacles
        if obstacles is None:
            return out
        centres, velocities = self._obstacles_at(k, t, obstacles)
        out["obstacles"] = centres
        sensor = self.sensor
        if sensor is None:
            return out
        world = built(
            WorldSnapshot, t_s=t, centres_m=centres, velocities_m_s=velocities,
            radii_m=obstacles.radius_m, active=obstacles.active,
        )  # fmt: skip
        t_prev = -1.0 if k == 0 else (k - 1) * self.period
        pose = self.state[:, :3]
        readings = sensor.read(pose, world, self.seeds, k, t_prev, t)
        if self.sensor_faults:
            readings = self._faulty(readings, t)
        fired = np.count_nonzero(readings.fired)  # (a third of the cost of any())
        if self.health_monitor is not None:
            readings, out["sensor_ok"] = self._checked(readings, t, fired)
        if fired:  # (else the latest ranges are the last ones, as they are)
            self.last_ranges = readings.latest_ranges(self.last_ranges)
        self.readings = readings
        out |= readings.channels()
        tracker = self.tracker
        if tracker is not None:
            inp = built(
                TrackerInput, t_s=t, readings=readings, world=world, pose=pose,
                pose_est=self.pose_est, path_dir=self.path_dir, reuse=True,
            )  # fmt: skip
            self.tracker_state = tracker.update(self.tracker_state, inp)
        return out

    def _obstacles_at(
        self, k: int, t: float, obstacles: ObstacleField
    ) -> tuple[np.ndarray, np.ndarray]:
        """The obstacles' (N, K, 2) positions and velocities at tick k, time t: for a small
        batch on the kernels, rows of frames made :data:`FRAMES_AHEAD` ticks at a time in one
        kernel call (the same numbers), else made now."""
        if not (self.compiled and self.keeps):
            return obstacle_states(obstacles, t, self.compiled)
        fr = self.frames
        if fr is None or fr[2] is not obstacles or not fr[0] <= k < fr[1]:
            end = min(k + FRAMES_AHEAD, self.n_ticks + 1)
            times = [j * self.cfg.control_period_s for j in range(k, end)]
            fr = self.frames = (k, end, obstacles, times,
                                *obstacle_states_at(obstacles, times, True))  # fmt: skip
        if fr[3][k - fr[0]] != t:  # (a time off the tick grid)
            return obstacle_states(obstacles, t, True)
        return fr[4][k - fr[0]], fr[5][k - fr[0]]

    def _faulty(self, readings: Readings, t: float) -> Readings:
        """The readings as the faulty sensors give them; a dead sensor's are invalid."""
        due = np.broadcast_to(readings.fired, readings.ranges_m.shape)
        ranges, fired, self.held = apply_sensor_faults(
            self.b.faults, self.held, t, readings.ranges_m, readings.fired
        )
        fired = np.broadcast_to(fired, ranges.shape)
        invalid = due & ~fired
        return Readings(ranges, fired, readings.layout, invalid if invalid.any() else None)

    def _checked(self, readings: Readings, t: float, fired: int) -> tuple[Readings, np.ndarray]:
        """The health monitor's verdict on this tick's readings (``fired`` of them fired), and
        the trusted readings."""
        b = self.b
        if fired or readings.invalid is not None:
            # the tracker has not been updated since the last decide: its table is still that one
            self.health_state = b.health.step(
                self.health_state, readings, self.pose_est, self.tracks, t, reuse=True
            )
            self.sensor_ok = self.health_state.ok
            # (count_nonzero: all() of a small bool array at a third of its cost)
            self.all_ok = np.count_nonzero(self.sensor_ok) == self.sensor_ok.size
        ok = self.health_state.ok if self.sensor_ok is None else self.sensor_ok
        if not self.all_ok:
            readings = trusted_readings(readings, ok)
        return readings, ok

    def decide(self, k: int, t: float, chans: dict[str, np.ndarray]) -> np.ndarray:
        """Planner and controller: the torques held over the next control period (the tick's
        channels added to ``chans``)."""
        b = self.b
        tracker = self.tracker
        tracks = tracker.tracks(self.tracker_state) if tracker is not None else None
        self.tracks = tracks
        n = self.n
        ref, base_dir = _tick_reference(self.base, self.base_dir, k, n)
        inp = built(
            PlannerInput, t_s=t, pose=self.pose_est, velocity=self.state[:, 3:], base=ref,
            base_dir=base_dir, tracks=tracks,
            ranges=self.last_ranges if self.sensor is not None else None,
            readings=self.readings, sensor_ok=self.sensor_ok, reuse=True,
        )  # fmt: skip
        self.planner_state, out = self.planner.plan(self.planner_state, inp)
        self.path_dir = out.path_dir
        actuation = self.actuation
        if actuation is not None:
            tau, self.next_state, self.finite = actuation.tick(self.state, out.reference, t)
        else:
            tau = self.controller.torque(self.state, out.reference)
            if b.monitor is not None:
                self.monitor_state, tau = b.monitor.step(self.monitor_state, self.state, tau, t)
        progress = out.progress_s
        chans["ref"], chans["command"], chans["mode"] = out.reference.pose, tau, out.mode
        chans["progress"] = np.full(n, t) if progress is None else progress
        if tracks is not None:
            chans["track_id"], chans["track_pos"] = tracks.track_id, tracks.position_m
            chans["track_vel"], chans["track_dir"] = tracks.velocity_m_s, tracks.direction
            chans["track_cov"] = tracks.covariance[..., :2, :2]
        if self.odometry:
            chans["pose_est"] = self.pose_est
        if b.monitor is not None:
            holder = actuation if actuation is not None else self.monitor_state
            chans["wheel_health"] = holder.effectiveness
        return tau

    def drop(self, keep: np.ndarray) -> None:
        """Step only the rows ``keep`` (indices into the rows stepped now) from here on; the
        rest have arrived. Leaves the run as it was if some state cannot be taken apart."""
        n, rows = self.n, np.asarray(keep)
        names = (
            "state", "seeds", "path_dir", "last_ranges", "tracker_state", "planner_state",
            "monitor_state", "health_state", "sensor_ok", "tracks", "obstacles",
        )  # fmt: skip
        held = self.actuation.monitor_state() if self.actuation is not None else None
        try:
            taken = {name: compaction.take_rows(getattr(self, name), rows, n) for name in names}
            held = compaction.take_rows(held, rows, n)
        except compaction.NotCompactableError:
            self.droppable = False
            return
        for name, value in taken.items():
            setattr(self, name, value)
        if self.actuation is not None:  # (it holds the wheel monitor's state between ticks)
            self.actuation.hold(held, len(rows))
        self.pose_est = self.state[:, :3]
        self.rows = rows if self.rows is None else self.rows[rows]
        self.n = len(rows)

    def integrate(self, k: int, tau: np.ndarray) -> None:
        """Dynamics (and odometry) over one control period with torques held."""
        self.checked = False
        if self.next_state is not None:  # integrated by the decide phase's actuation
            self.state, self.next_state, self.checked = self.next_state, None, self.finite
            self.pose_est = self.state[:, :3]
            self.steps += self.substeps
            return
        b, dt, compiled = self.b, self.cfg.dt_s, self.compiled
        if not b.odometry and (b.faults is None or not b.faults.has_wheel_faults):
            self.state = dynamics.advance(
                self.state, tau, dt, self.cfg.substeps, b.params, compiled
            )
            self.pose_est = self.state[:, :3]
        else:
            for j in range(self.cfg.substeps):
                t_sub = (k * self.cfg.substeps + j) * dt
                if b.odometry:
                    wheels = dynamics.wheel_speeds(self.state, b.params)
                    if b.encoder_noise_std_rad_s > 0:
                        counter = k * self.cfg.substeps + j
                        wheels = encoder_noise(
                            wheels, b.encoder_noise_std_rad_s, self.seeds, counter
                        )
                    bias = encoder_bias(b.faults, t_sub)
                    if bias is not None:
                        wheels = wheels + bias
                    self.pose_est = odometry_step(self.pose_est, wheels, dt, b.params)
                factor = wheel_factor(b.faults, t_sub)
                applied = tau if factor is None else tau * factor
                self.state = dynamics.advance(self.state, applied, dt, 1, b.params, compiled)
            if not b.odometry:
                self.pose_est = self.state[:, :3]
        self.steps += self.cfg.substeps


ProgressCallback = Callable[[float, float], None]
"""Called after each tick with (simulated time [s], horizon [s])."""


class DivergenceError(ValueError):
    """The robot state of some world stopped being finite (unstable parameters)."""


def run(
    batch: Batch,
    config: SimConfig,
    progress: ProgressCallback | None = None,
    float_errors: dict[str, str] | None = None,
    channels: Collection[str] | None = None,
) -> Recording:
    """Simulate every world of ``batch`` until all reach the goal or time runs out.

    Args:
        batch: The worlds.
        config: Clock and stopping rules.
        progress: Called after every tick with (t [s], horizon [s]).
        float_errors: ``np.errstate`` settings of the loop; default
            :func:`mecanav.numerics.float_errors` (silent, or raising in tests).
        channels: The channels to record besides ``state`` when ``config.record`` is on
            (None: every channel; ``wheel_speed`` and ``torque`` are made from ``command``).

    Raises:
        DivergenceError: if a world's state becomes non-finite.
    """
    wall0 = time.perf_counter()
    with np.errstate(**(float_errors or numerics.float_errors())):
        rec = _simulate(batch, config, progress, None if channels is None else set(channels))
        derive_channels(rec, batch.params, batch.faults)
    rec.meta["wall_time_s"] = time.perf_counter() - wall0
    return rec


def _simulate(
    batch: Batch, config: SimConfig, progress: ProgressCallback | None, keep: set[str] | None
) -> Recording:
    """The tick loop of :func:`run`, recording the channels ``keep`` (None: all)."""
    ref = batch.reference
    horizon = config.duration_s if config.duration_s is not None else ref.duration_s + 10.0
    n_ticks = int(np.floor(horizon / config.control_period_s + 1e-9))
    loop = _Run(batch, config, n_ticks)
    goal, last_corner = ref.goal_m, ref.last_corner_time_s
    reached = np.zeros(batch.n_worlds, dtype=bool)
    arrival = np.full(batch.n_worlds, n_ticks, dtype=int)
    done = False  # (whether every world has arrived: only _arrivals marks arrivals)
    for k in range(n_ticks + 1):
        t = k * config.control_period_s
        if t >= last_corner:  # check: arrival of the state just integrated
            done = _arrivals(loop, goal, config.goal_tolerance_m, k, reached, arrival)
        chans = loop.sense(k, t)  # (the state, then the readings', then the decisions')
        tau = loop.decide(k, t, chans)
        if config.record and keep is not None:
            kept = {c: v for c, v in chans.items() if c == "state" or c in keep}
            loop.recorder.add_all(t, loop.rows, kept)
        elif config.record:
            loop.recorder.add_all(t, loop.rows, chans)
        else:
            loop.recorder.add_all(t, loop.rows, {"state": loop.state})
        if progress is not None:
            progress(t, horizon)
        if done or k == n_ticks:
            break
        loop.integrate(k, tau)
        if not loop.checked:
            _check_finite(loop.state, t + config.control_period_s)
    return loop.recorder.finish(
        reached, np.minimum(arrival, loop.recorder.n_ticks - 1), _meta(batch, config, loop)
    )


def _arrivals(
    loop: _Run, goal: np.ndarray, tolerance_m: float, k: int, reached: np.ndarray,
    arrival: np.ndarray,
) -> bool:  # fmt: skip
    """Mark the worlds within the goal tolerance at tick k (their first such tick is their
    arrival), and take out of the run the worlds that arrived before tick k: their record
    ends at their arrival tick. Returns whether every world has arrived."""
    xy = loop.state[:, :2]
    near = np.hypot(xy[:, 0] - goal[0], xy[:, 1] - goal[1]) < tolerance_m
    if loop.rows is None:  # every world stepped: masks, not index arrays (the same marks)
        arrival[near & ~reached] = k
        reached |= near
        if loop.droppable:
            running = ~reached | (arrival == k)
            if compaction.should_drop(np.count_nonzero(running), loop.n):
                loop.drop(np.flatnonzero(running))
        return bool(reached.all())
    worlds = loop.rows
    arrival[worlds[near & ~reached[worlds]]] = k
    reached[worlds[near]] = True
    if loop.droppable:
        keep = np.flatnonzero(~reached[worlds] | (arrival[worlds] == k))
        if compaction.should_drop(len(keep), loop.n):
            loop.drop(keep)
    return bool(reached.all())


def _check_finite(state: np.ndarray, t_s: float) -> None:
    """Raise DivergenceError if any world's state is not finite."""
    if np.isfinite(state).all():
        return
    world = int(np.flatnonzero(~np.isfinite(state).all(axis=1))[0])
    raise DivergenceError(
        f"simulation diverged at t = {t_s:.3g} s (world {world}): the robot state is no longer "
        "finite; reduce simulation.dt_s or check the [robot] and [controller] values"
    )


def _meta(batch: Batch, config: SimConfig, loop: _Run) -> dict[str, Any]:
    ref, params = batch.reference, batch.params
    meta: dict[str, Any] = {
        "dt_s": config.dt_s,
        "control_period_s": config.control_period_s,
        "sim_steps": loop.steps,
        "reference_points_m": ref.points_m,
        "reference_length_m": ref.length_m,
        "reference_duration_s": ref.duration_s,
        "robot_radius_m": params.radius_m,
        "reference": ref,
        "robot_params": params,
        **batch.meta,
    }
    if batch.obstacles is not None:
        meta["obstacle_radius_m"] = batch.obstacles.radius_m
        meta["obstacle_active"] = batch.obstacles.active
    if batch.sensor is not None:
        meta |= batch.sensor.meta()
    if batch.faults is not None:
        meta["faults"] = list(batch.faults.specs)
    return meta
