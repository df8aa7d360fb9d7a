"""Stepping N worlds one control tick at a time, each world on its own episode clock.

:func:`mecanav.sim.simulator.run` runs a whole batch on one clock. A :class:`Stepper` holds the
same batch state but lets an outside caller choose every world's velocity command (or wheel
torques) tick by tick, and reset any subset of worlds to new episodes while the others go on,
as an environment for learning needs. Each world therefore keeps its own tick ``k_i`` and time
``t_i = k_i * control_period_s``:

* obstacles are evaluated at each world's own time (their motion is closed form);
* the sonar schedule is each world's own (the sensors due in ``(t_{i,k-1}, t_{i,k}]``), and
  the noise of world i is drawn at counter ``k_i`` (through
  :func:`mecanav.sensing.noise.counter_seeds`), exactly as the simulator draws it;
* the faults of :mod:`mecanav.sim.faults` (``[[faults]]``) are evaluated against each world's
  own time: the sensor kinds rewrite the readings of the sensors due at the world's tick (a
  dead sensor's reading is invalid, so its latest range becomes NaN), the wheel kinds scale
  the torques at each substep time ``(k_i * substeps + j) * dt_s`` as the simulator does; a
  reset splices the new episodes' faults into the schedule;
* an optional tracker (any registered one) takes each world's readings at the world's own
  time: its state keeps an (N,) clock (:mod:`mecanav.perception.rows`), and a reset empties
  the reset worlds' rows;
* the velocity command follows the path through the shared layer of
  :mod:`mecanav.planning.avoidance.command` (progress, carrot, rate limit and leash), always
  engaged; its rows are re-initialised when a world is reset.

The phases of a step are those of a simulator tick: decide (command -> reference -> torque),
integrate (RK4 substeps), then sense at the new tick and check contact and arrival. A world's
numbers depend only on its own episode, never on the other worlds or on N.

Not supported here (a ValueError names them): odometry as the pose source (an encoder bias
therefore has no effect, as in the simulator with the true pose) and the wheel monitor. The
batch's sensor health monitor is not applied: the readings are the faulty sensors' own.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mecanav.control.registry import with_kernels
from mecanav.model import dynamics
from mecanav.perception import rows as tracker_rows
from mecanav.perception.base import Tracker, TrackerInput
from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance import command as cmd
from mecanav.planning.avoidance.policy import body_to_world
from mecanav.sensing import noise
from mecanav.sensing.base import Readings, WorldSnapshot
from mecanav.sensing.sonar import due_per_world
from mecanav.sim.faults import FaultSchedule, apply_sensor_faults, wheel_factor
from mecanav.sim.simulator import Batch, SimConfig
from mecanav.types import Reference
from mecanav.world.obstacles import ObstacleField, obstacle_states, splice_rows


@dataclass(frozen=True)
class Sensed:
    """What the worlds of one step see at their new tick (arrays over the stepped rows)."""

    ranges_m: np.ndarray
    """(R, S) latest range of each sonar [m], NaN for no echo (or no reading yet)."""
    clearance_m: np.ndarray
    """(R,) edge-to-edge distance to the nearest obstacle [m], inf without obstacles."""
    centres_m: np.ndarray
    """(R, K, 2) obstacle centres [m], NaN in inactive slots."""
    velocities_m_s: np.ndarray
    """(R, K, 2) obstacle velocities [m/s], NaN in inactive slots."""
    arrived: np.ndarray
    """(R,) bool: within the goal tolerance, at or after the path's last corner."""


def take_rows(field: ObstacleField, rows: np.ndarray) -> ObstacleField:
    """The obstacles of the worlds ``rows`` only."""
    return ObstacleField(
        **{f.name: getattr(field, f.name)[rows] for f in dataclasses.fields(field)}
    )


def _take_command(state: cmd.CommandState, rows: np.ndarray) -> cmd.CommandState:
    return cmd.CommandState(
        *(getattr(state, f.name)[rows] for f in dataclasses.fields(cmd.CommandState))
    )


def _put_command(state: cmd.CommandState, rows: np.ndarray, new: cmd.CommandState) -> None:
    for f in dataclasses.fields(cmd.CommandState):
        getattr(state, f.name)[rows] = getattr(new, f.name)


def _check_supported(batch: Batch) -> None:
    unsupported = [
        ("perception.pose_source = 'odometry'", batch.odometry),
        ("controller.reallocation", batch.monitor is not None),
    ]  # fmt: skip
    names = [name for name, present in unsupported if present]
    if names:
        raise ValueError(f"stepper: not supported: {', '.join(names)}")


def _schedule(batch: Batch) -> FaultSchedule:
    """The faults of the batch's worlds (an empty schedule without any)."""
    return batch.faults if batch.faults is not None else FaultSchedule.empty(batch.n_worlds)


class Stepper:
    """N worlds stepped tick by tick with per-world episode clocks.

    Args:
        batch: The worlds at their start (from :func:`mecanav.scenario.build.build_batch`).
        config: The clock (dt_s, control_period_s, goal tolerance, kernels).
        options: How velocity commands follow the path.
        tracker: A tracker fed with every world's readings (None: none).
    """

    def __init__(
        self,
        batch: Batch,
        config: SimConfig,
        options: cmd.CommandOptions,
        tracker: Tracker | None = None,
    ) -> None:
        _check_supported(batch)
        self.batch, self.cfg, self.options = batch, config, options
        compiled = config.kernels == "compiled"
        self.controller = with_kernels(batch.controller, compiled)
        self.sensor = batch.sensor  # as the simulator reads it
        n = batch.n_worlds
        n_sensors = self.sensor.n_sensors if self.sensor is not None else 0
        self.state = np.array(batch.initial_state, dtype=float)
        self.tick = np.zeros(n, dtype=np.int64)
        self.seeds = batch.world_seeds().copy()
        self.field = batch.obstacles
        self.faults = _schedule(batch)
        self.held = self.faults.stuck_values()
        """(F,) the ranges the stuck sensors hold [m] (NaN until first read)."""
        self.has_faults = (self.faults.has_sensor_faults, self.faults.has_wheel_faults)
        """Whether some world has sensor faults, wheel faults."""
        self.tracker = tracker
        self.tracker_state = None
        if tracker is not None:
            self.tracker_state = tracker_rows.per_world_clock(tracker.init(n), n)
        self.ranges_m = np.full((n, n_sensors), np.nan)
        self.command = cmd.init_state(batch.reference, n)
        self.targets = cmd.path_targets(batch.reference, self.command, options)
        self.sensed = self._sense(np.arange(n))

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.state.shape[0])

    @property
    def t_s(self) -> np.ndarray:
        """(N,) each world's episode time [s]."""
        return self.tick * self.cfg.control_period_s

    @property
    def tracks(self) -> Tracks | None:
        """The tracker's table of every world at its latest tick (None without a tracker)."""
        if self.tracker is None:
            return None
        return self.tracker.tracks(self.tracker_state)

    def reset(self, rows: np.ndarray, batch: Batch) -> Sensed:
        """Start new episodes in worlds ``rows`` (indices) from the worlds of ``batch``.

        ``batch`` must share the reference, robot, controller and sensor of this stepper's
        batch (:func:`mecanav.scenario.build.batch_key`); only its start states, obstacles,
        faults and seeds are taken.

        Returns:
            What the reset worlds sense at tick 0.
        """
        rows = np.asarray(rows, dtype=np.int64)
        self.state[rows] = batch.initial_state
        self.tick[rows] = 0
        self.seeds[rows] = batch.world_seeds()
        if self.field is not None and batch.obstacles is not None:
            self.field = splice_rows(self.field, rows, batch.obstacles)
        new = _schedule(batch)
        kept = ~np.isin(self.faults.world, rows)
        self.held = np.concatenate([self.held[kept], new.stuck_values()])
        self.faults = self.faults.splice(rows, new)
        self.has_faults = (self.faults.has_sensor_faults, self.faults.has_wheel_faults)
        if self.tracker is not None:
            self.tracker_state = tracker_rows.reset_rows(
                self.tracker, self.tracker_state, rows, self.n_worlds
            )
        self.ranges_m[rows] = np.nan
        _put_command(self.command, rows, cmd.init_state(self.batch.reference, len(rows)))
        return self._refresh(rows)

    def step(self, action: np.ndarray, rows: np.ndarray, torques: bool = False) -> Sensed:
        """One control tick of worlds ``rows`` (indices) under their actions.

        Args:
            action: (R, 3) body-frame velocity commands (vx, vy [m/s], yaw rate [rad/s]), or
                with ``torques`` (R, 4) wheel torques [N m] held over the period.
            rows: The worlds that step (sorted, distinct); the others keep their state and clock.
            torques: Whether ``action`` holds wheel torques.

        Returns:
            What the stepped worlds sense at their new tick.
        """
        rows = np.asarray(rows, dtype=np.int64)
        b, cfg = self.batch, self.cfg
        state = self.state[rows]
        command = _take_command(self.command, rows)
        targets = self._targets_of(rows)
        if torques:
            tau = np.asarray(action, dtype=float)
            v_world, yaw = state[:, 3:5], state[:, 5]
        else:
            v_world, yaw = body_to_world(action, state[:, 2]), np.asarray(action)[:, 2]
        engaged = np.ones(len(rows), dtype=bool)
        new, out = cmd.advance(
            b.reference, command, targets, v_world, engaged, state[:, :3], self.options,
            cfg.control_period_s, yaw_rate=yaw,
        )  # fmt: skip
        if not torques:
            tau = self.controller.torque(state, out.reference)
        self.state[rows] = self._integrate(rows, state, tau)
        _put_command(self.command, rows, new)
        self.tick[rows] += 1
        return self._refresh(rows)

    def _integrate(self, rows: np.ndarray, state: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """RK4 over one control period with torques held; a wheel fault active at a substep's
        time (the world's own) scales its wheel's torque there, as in the simulator. (Four
        substeps in one call equal four calls of one, and a factor 1 leaves a torque as it
        is, bit for bit, so the other worlds' faults never change a world's numbers.)"""
        b, cfg = self.batch, self.cfg
        compiled = cfg.kernels == "compiled"
        if self.has_faults[1]:
            faults = self.faults if self._all(rows) else self.faults.take(rows)[0]
            first = self.tick[rows] * cfg.substeps
            factors = [wheel_factor(faults, (first + j) * cfg.dt_s) for j in range(cfg.substeps)]
            if any(f is not None for f in factors):
                for factor in factors:
                    applied = tau if factor is None else tau * factor
                    state = dynamics.advance(state, applied, cfg.dt_s, 1, b.params, compiled)
                return state
        return dynamics.advance(state, tau, cfg.dt_s, cfg.substeps, b.params, compiled)

    def _all(self, rows: np.ndarray) -> bool:
        """Whether the sorted unique indices ``rows`` are every world."""
        return len(rows) == self.n_worlds

    def _targets_of(self, rows: np.ndarray) -> cmd.PathTargets:
        """The path targets of ``rows`` (computed at their last refresh)."""
        if self._all(rows):
            return self.targets
        t = self.targets
        base = Reference(t.base.pose[rows], t.base.velocity[rows], t.base.acceleration[rows])
        return cmd.PathTargets(
            base, t.direction[rows], t.point_m[rows], t.preferred_m_s[rows], t.carrot_m[rows]
        )

    def _refresh(self, rows: np.ndarray) -> Sensed:
        """Recompute the path targets of ``rows``, then sense them."""
        fresh = cmd.path_targets(
            self.batch.reference, _take_command(self.command, rows), self.options
        )
        if self._all(rows):
            self.targets = fresh
        else:
            for f in dataclasses.fields(cmd.PathTargets):
                whole, part = getattr(self.targets, f.name), getattr(fresh, f.name)
                if f.name == "base":
                    for name in ("pose", "velocity", "acceleration"):
                        getattr(whole, name)[rows] = getattr(part, name)
                else:
                    whole[rows] = part
        return self._sense(rows)

    def _sense(self, rows: np.ndarray) -> Sensed:
        """Obstacles, sonar readings (and the tracker), clearance and arrival of ``rows`` at
        their ticks."""
        b, cfg = self.batch, self.cfg
        t = self.tick[rows] * cfg.control_period_s
        pose = self.state[rows, :3]
        n_r = len(rows)
        clearance = np.full(n_r, np.inf)
        centres = velocities = np.zeros((n_r, 0, 2))
        if self.field is not None:
            field = self.field if self._all(rows) else take_rows(self.field, rows)
            centres, velocities = obstacle_states(field, t)
            d = np.hypot(centres[..., 0] - pose[:, None, 0], centres[..., 1] - pose[:, None, 1])
            gap = np.where(field.active, d - field.radius_m - b.params.radius_m, np.inf)
            clearance = np.min(gap, axis=1, initial=np.inf)
            if self.sensor is not None:
                world = WorldSnapshot(0.0, centres, velocities, field.radius_m, field.active)
                readings = self._read(rows, pose, world, t)
                if self.tracker is not None:
                    self._track(rows, t, readings, world, pose)
        goal = b.reference.goal_m
        near = np.hypot(pose[:, 0] - goal[0], pose[:, 1] - goal[1]) < cfg.goal_tolerance_m
        arrived = near & (t >= b.reference.last_corner_time_s)
        return Sensed(self.ranges_m[rows].copy(), clearance, centres, velocities, arrived)

    def _read(
        self, rows: np.ndarray, pose: np.ndarray, world: WorldSnapshot, t: np.ndarray
    ) -> Readings | None:
        """The readings of ``rows`` at their ticks: every sensor read at counter k_i, kept
        where it was due, rewritten by the active sensor faults; the latest ranges updated
        (a due reading that is invalid, a dead sensor's, leaves NaN). None without faults
        and tracker (only the latest ranges are needed)."""
        sensor, config = self.sensor, self.sensor.config
        ticks = self.tick[rows]
        t_prev = np.where(ticks == 0, -1.0, (ticks - 1) * self.cfg.control_period_s)
        due = due_per_world(t_prev, t, config)
        seeds = noise.counter_seeds(self.seeds[rows], ticks)
        every = config.n_groups * config.cycle_s  # an interval in which every sensor fires
        read = sensor.read(pose, world, seeds, 0, -1.0, every).ranges_m
        if not self.has_faults[0] and self.tracker is None:  # the latest ranges only
            self.ranges_m[rows] = np.where(due, read, self.ranges_m[rows])
            return None
        ranges, fired = np.where(due, read, np.nan), due
        if self.has_faults[0]:
            whole = self._all(rows)
            faults, kept = (self.faults, None) if whole else self.faults.take(rows)
            held = self.held if whole else self.held[kept]
            ranges, fired, held = apply_sensor_faults(faults, held, t, ranges, due)
            if whole:
                self.held = held
            else:
                self.held[kept] = held
        self.ranges_m[rows] = np.where(due, ranges, self.ranges_m[rows])
        invalid = due & ~fired
        return Readings(ranges, fired, sensor.layout, invalid if invalid.any() else None)

    def _track(
        self,
        rows: np.ndarray,
        t: np.ndarray,
        readings: Readings,
        world: WorldSnapshot,
        pose: np.ndarray,
    ) -> None:
        """The tracker's update of ``rows`` at their own times."""
        inp = TrackerInput(t, readings, world, pose, pose, self.targets.direction[rows])
        n = self.n_worlds
        if self._all(rows):
            self.tracker_state = self.tracker.update(self.tracker_state, inp)
            return
        part = self.tracker.update(tracker_rows.take_rows(self.tracker_state, rows, n), inp)
        self.tracker_state = tracker_rows.put_rows(self.tracker_state, rows, part, n)
