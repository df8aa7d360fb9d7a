"""The worlds behind the environments: episodes, observations, rewards and episode metrics.

:class:`Worlds` holds a :class:`mecanav.sim.stepper.Stepper` of N worlds and everything an
environment adds to it: where each world's episodes come from (a family or a scenario file,
episode ``index`` of a per-world ``seed``), the observation, the reward terms, termination and
truncation, and running accumulators of the benchmark's episode metrics
(:mod:`mecanav.metrics.episode`) reported when an episode ends. The single and the vector
environment are thin layers over it, so world i of a vector env runs exactly the arithmetic
of a single env with the same seed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.metrics.episode import DANGER_M, EPISODE_METRICS, STOPPED_M_S
from mecanav.perception import Tracker, available_trackers, make_tracker
from mecanav.planning.avoidance.policy import (
    ObstacleTable,
    PolicyOptions,
    clip_action,
    observation,
)
from mecanav.scenario.build import batch_key, build_batch
from mecanav.scenario.config import Scenario, load_scenario
from mecanav.scenario.families import make_family
from mecanav.sim.simulator import Batch
from mecanav.sim.stepper import Sensed, Stepper


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (every term is documented in docs/gym.md)."""

    progress: float = 1.0
    """Per metre of progress along the path."""
    collision: float = 10.0
    """Penalty of a step that ends in contact (edge-to-edge distance < 0)."""
    danger: float = 1.0
    """Penalty per metre the clearance is below ``danger_m``, each step."""
    danger_m: float = DANGER_M
    """Edge-to-edge distance below which the danger term applies [m]."""
    time: float = 0.1
    """Cost per second of simulated time."""
    arrival: float = 10.0
    """Bonus of the step that reaches the goal."""


class EpisodeSource:
    """Scenario of episode ``index`` for a seed: a family's episode or a scenario file's.

    Args:
        family: Registered family name (ignored when ``scenario`` is given).
        family_options: The family's options (a dict or its options object; None: defaults).
        scenario: A scenario file, or a Scenario; each episode is it with simulation seed
            ``seed + index``.
    """

    def __init__(
        self,
        family: str = "oblique",
        family_options: Any = None,
        scenario: str | Path | Scenario | None = None,
    ) -> None:
        self.family = None
        self.scenario = None
        if scenario is not None:
            self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        else:
            try:
                self.family = make_family(family, family_options)
            except ValueError as exc:
                raise ValueError(f"family: {exc}".replace("family: method: ", "family: ")) from None

    def scenario_of(self, seed: int, index: int) -> Scenario:
        """The scenario of episode ``index`` for ``seed`` (seed and index >= 0), as the
        environment runs it (see :func:`for_env`)."""
        if self.scenario is not None:
            return for_env(self.scenario.with_seed(int(seed) + int(index)))
        return for_env(self.family.episode(int(seed), int(index)).scenario)

    def first(self) -> Scenario:
        """Episode 0 for seed 0, the template of spaces and limits."""
        return self.scenario_of(0, 0)


def for_env(s: Scenario) -> Scenario:
    """The scenario as an environment runs it: its faults kept, but without the wheel monitor
    and the sensor health monitor (the policy gets the faulty readings themselves and chooses
    the commands) and with the true pose (``pose_source = "true"``: the policy observes the
    true pose, so an encoder bias has no effect)."""
    controller = dataclasses.replace(
        s.controller, reallocation=dataclasses.replace(s.controller.reallocation, enabled=False)
    )
    perception = dataclasses.replace(s.perception, pose_source="true")
    health = dataclasses.replace(s.health, enabled=False)
    return dataclasses.replace(s, controller=controller, perception=perception, health=health)


def horizon_ticks(s: Scenario, batch: Batch) -> int:
    """Control ticks of the time limit (the simulator's duration rule)."""
    horizon = s.simulation.duration_s
    if horizon is None:
        horizon = batch.reference.duration_s + 10.0
    return int(np.floor(horizon / s.simulation.control_period_s + 1e-9))


class _Metrics:
    """Running accumulators of the episode metrics of N worlds (vectorized)."""

    def __init__(self, n: int, dt: float) -> None:
        self.dt = dt
        self.length = np.zeros(n)
        self.min_clear = np.full(n, np.inf)
        self.danger_ticks = np.zeros(n, dtype=np.int64)
        self.contacts = np.zeros(n, dtype=np.int64)
        self.in_contact = np.zeros(n, dtype=bool)
        self.jerk_sum = np.zeros(n)
        self.n_v = np.zeros(n, dtype=np.int64)
        self.v1 = np.zeros((n, 2))
        self.v2 = np.zeros((n, 2))
        self.moved = np.zeros(n, dtype=bool)
        self.stopped_ticks = np.zeros(n, dtype=np.int64)
        self.xy = np.zeros((n, 2))

    def start(self, rows: np.ndarray, state: np.ndarray, clear: np.ndarray) -> None:
        for name in ("length", "jerk_sum"):
            getattr(self, name)[rows] = 0.0
        for name in ("danger_ticks", "contacts", "n_v", "stopped_ticks"):
            getattr(self, name)[rows] = 0
        self.min_clear[rows] = np.inf
        self.in_contact[rows] = False
        self.moved[rows] = False
        self.add(rows, state, clear, first=True)

    def add(
        self, rows: np.ndarray, state: np.ndarray, clear: np.ndarray, first: bool = False
    ) -> None:
        """Fold in the tick of ``rows`` with states (R, 6) and clearances (R,)."""
        xy, v = state[:, :2], state[:, 3:5]
        if not first:
            d = xy - self.xy[rows]
            self.length[rows] += np.hypot(d[:, 0], d[:, 1])
        self.xy[rows] = xy
        self.min_clear[rows] = np.minimum(self.min_clear[rows], clear)
        self.danger_ticks[rows] += clear < DANGER_M
        contact = clear < 0
        self.contacts[rows] += contact & ~self.in_contact[rows]
        self.in_contact[rows] = contact
        n_v = self.n_v[rows]
        jerk = ((v - self.v1[rows]) - (self.v1[rows] - self.v2[rows])) / (self.dt * self.dt)
        self.jerk_sum[rows] += np.where(n_v >= 2, np.sum(jerk * jerk, axis=1), 0.0)
        self.v2[rows], self.v1[rows] = self.v1[rows], v
        self.n_v[rows] = n_v + 1
        slow = np.hypot(v[:, 0], v[:, 1]) < STOPPED_M_S
        self.moved[rows] |= ~slow
        self.stopped_ticks[rows] += slow & self.moved[rows]

    def report(self, i: int, reached: bool, t_s: float, has_obstacles: bool) -> dict[str, Any]:
        """The metrics of world i's finished episode, keyed as EPISODE_METRICS."""
        collided = bool(self.contacts[i] > 0)
        n_j = int(self.n_v[i]) - 2
        out: dict[str, Any] = {name: None for name, _, _ in EPISODE_METRICS}
        out |= {
            "success": reached and not collided,
            "collided": collided,
            "contacts": int(self.contacts[i]),
            "timeout": not reached,
            "time_to_goal_s": t_s if reached else None,
            "path_length_m": float(self.length[i]),
            "min_clearance_m": float(self.min_clear[i]) if has_obstacles else None,
            "danger_time_s": float(self.danger_ticks[i] * self.dt) if has_obstacles else 0.0,
            "jerk_m2_s6": float(self.jerk_sum[i] / n_j) if n_j > 0 else 0.0,
            "time_stopped_s": float(self.stopped_ticks[i] * self.dt),
        }
        return out


@dataclass(frozen=True)
class StepResult:
    """One step of the stepped worlds (arrays over those rows)."""

    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    arrived: np.ndarray
    clearance_m: np.ndarray
    progress_m: np.ndarray


class Worlds:
    """N worlds of episodes from one source (see the module docstring).

    Args:
        source: Where episodes come from.
        n_worlds: N.
        command: Action limits and how commands follow the path.
        weights: Reward weights.
        action_repeat: Control ticks per step (the action is held).
        action_type: ``"velocity"`` (vx, vy, yaw rate in the body frame) or ``"torque"``.
        obstacle_slots: K rows of the obstacle table (0: no table).
        terminate_on_contact: End the episode at the first contact.
        tracker: Whose table the ``obstacles`` rows show: None for the truth (every obstacle),
            or a registered tracker's name ("oracle", "kalman", "two_point") for its tracks,
            with the scenario's ``[perception]`` settings when it names that tracker, else the
            tracker's defaults.

    Raises:
        ValueError: for a bad action type, action repeat or tracker name.
    """

    def __init__(
        self,
        source: EpisodeSource,
        n_worlds: int,
        command: PolicyOptions,
        weights: RewardWeights,
        action_repeat: int = 1,
        action_type: str = "velocity",
        obstacle_slots: int = 0,
        terminate_on_contact: bool = True,
        tracker: str | None = None,
    ) -> None:
        if tracker is not None and tracker not in available_trackers():
            raise ValueError(
                f"tracker: must be None or one of {', '.join(available_trackers())} "
                f"(got {tracker!r})"
            )
        if action_type not in ("velocity", "torque"):
            raise ValueError(f"action_type: must be 'velocity' or 'torque' (got {action_type!r})")
        if not isinstance(action_repeat, int) or action_repeat < 1:
            raise ValueError(f"action_repeat: must be an integer >= 1 (got {action_repeat!r})")
        self.source, self.n = source, n_worlds
        self.command, self.weights = command, weights
        self.action_repeat, self.action_type = action_repeat, action_type
        self.slots, self.terminate_on_contact = obstacle_slots, terminate_on_contact
        self.tracker = tracker
        self.template = source.first()
        self.seed = np.zeros(n_worlds, dtype=np.int64)
        self.index = np.zeros(n_worlds, dtype=np.int64)
        self.max_ticks = np.zeros(n_worlds, dtype=np.int64)
        self.scenarios: list[Scenario] = [self.template] * n_worlds
        self.stepper: Stepper | None = None
        self.sensed: Sensed | None = None
        self.metrics = _Metrics(n_worlds, self.template.simulation.control_period_s)

    @property
    def params(self):
        """The robot's parameters."""
        return self.template.robot

    def start(self, rows: np.ndarray, seeds: np.ndarray, indices: np.ndarray) -> None:
        """Start episode ``indices`` of ``seeds`` in worlds ``rows``.

        Raises:
            ValueError: if the worlds' episodes do not share robot, path and clock.
        """
        rows = np.asarray(rows, dtype=np.int64)
        scenarios = [self.source.scenario_of(s, i) for s, i in zip(seeds, indices, strict=True)]
        whole = len(rows) == self.n
        fresh = self.stepper is None or (
            whole and batch_key(scenarios[0]) != batch_key(self.scenarios[0])
        )
        key = batch_key(scenarios[0] if fresh else self.scenarios[0])
        if any(batch_key(s) != key for s in scenarios):
            raise ValueError(
                f"{self.template.name}: these episodes do not share robot, path and clock, so "
                "they cannot share a vector env; use num_envs = 1 or a family whose episodes "
                "share a path"
            )
        batch = build_batch(scenarios)
        if fresh:
            tracker = _make_tracker(self.tracker, scenarios[0], batch)
            self.stepper = Stepper(batch, scenarios[0].simulation, self.command, tracker)
            self.sensed = self.stepper.sensed
        else:
            self._merge(rows, self.stepper.reset(rows, batch))
        for j, r in enumerate(rows):
            self.scenarios[r] = scenarios[j]
        self.seed[rows], self.index[rows] = seeds, indices
        self.max_ticks[rows] = [horizon_ticks(s, batch) for s in scenarios]
        self.metrics.start(rows, self.stepper.state[rows], self.sensed.clearance_m[rows])

    def _merge(self, rows: np.ndarray, part: Sensed) -> None:
        """Write the sensed rows into the whole batch's view."""
        if self.sensed is None or len(rows) == self.n:
            self.sensed = part
            return
        whole = self.sensed
        k = max(whole.centres_m.shape[1], part.centres_m.shape[1])
        fields = {}
        for f in dataclasses.fields(Sensed):
            a, b = getattr(whole, f.name), getattr(part, f.name)
            if a.ndim == 3:
                a, b = _pad_slots(a, k), _pad_slots(b, k)
            a = a.copy()
            a[rows] = b
            fields[f.name] = a
        self.sensed = Sensed(**fields)

    def step(self, action: np.ndarray, rows: np.ndarray) -> StepResult:
        """``action_repeat`` ticks of worlds ``rows``; rewards summed over the ticks."""
        rows = np.asarray(rows, dtype=np.int64)
        st, w = self.stepper, self.weights
        torques = self.action_type == "torque"
        if torques:
            limit = self.params.max_wheel_torque_nm
            a = np.clip(
                np.nan_to_num(np.asarray(action, dtype=float).reshape(-1, 4)), -limit, limit
            )
        else:
            a = clip_action(action, self.command)
        reward = np.zeros(len(rows))
        done = np.zeros(len(rows), dtype=bool)
        arrived = contact = done.copy()
        progress = np.zeros(len(rows))
        live = np.arange(len(rows))
        period = self.template.simulation.control_period_s
        for _ in range(self.action_repeat):
            r = rows[live]
            tau0 = st.command.progress_s[r].copy()
            sensed = st.step(a[live], r, torques=torques)
            self._merge(r, sensed)
            self.metrics.add(r, st.state[r], sensed.clearance_m)
            gain = (st.command.progress_s[r] - tau0) * st.batch.reference.speed_m_s
            hit = sensed.clearance_m < 0
            intrusion = np.maximum(0.0, w.danger_m - sensed.clearance_m)
            reward[live] += (
                w.progress * gain - w.collision * hit - w.danger * intrusion - w.time * period
                + w.arrival * sensed.arrived
            )  # fmt: skip
            progress[live] += gain
            arrived[live] |= sensed.arrived
            contact[live] |= hit
            ended = sensed.arrived | (hit & self.terminate_on_contact)
            ended |= st.tick[r] >= self.max_ticks[r]
            done[live] |= ended
            live = live[~ended]
            if len(live) == 0:
                break
        terminated = arrived | (contact & self.terminate_on_contact)
        truncated = done & ~terminated
        clearance = self.sensed.clearance_m[rows]
        return StepResult(reward, terminated, truncated, arrived, clearance, progress)

    def observe(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The observation of worlds ``rows`` (all when None)."""
        st = self.stepper
        rows = np.arange(self.n) if rows is None else np.asarray(rows, dtype=np.int64)
        state = st.state[rows]
        table = None
        if self.slots and st.tracker is not None:
            table = _tracked(st, rows)
        elif self.slots:
            s = self.sensed
            if st.field is None:
                empty = np.zeros((len(rows), 0))
                table = ObstacleTable(np.zeros((len(rows), 0, 2)), np.zeros((len(rows), 0, 2)),
                                      empty, empty.astype(bool))  # fmt: skip
            else:
                k = st.field.n_slots
                table = ObstacleTable(
                    _pad_slots(s.centres_m, k)[rows], _pad_slots(s.velocities_m_s, k)[rows],
                    st.field.radius_m[rows], st.field.active[rows],
                )  # fmt: skip
        range_max = st.sensor.range_max_m if st.sensor is not None else 0.0
        return observation(
            st.ranges_m[rows], range_max, state[:, :3], state[:, 3:], st.batch.reference.goal_m,
            st.targets.carrot_m[rows], table, self.slots,
        )  # fmt: skip

    def report(self, i: int, arrived: bool) -> dict[str, Any]:
        """The benchmark metrics of world i's episode that just ended."""
        t = float(self.stepper.tick[i] * self.template.simulation.control_period_s)
        has_obstacles = bool(self.scenarios[i].obstacles)
        return self.metrics.report(i, arrived, t, has_obstacles)


def _pad_slots(a: np.ndarray, k: int) -> np.ndarray:
    """(N, K0, 2) padded with NaN to (N, k, 2)."""
    if a.shape[1] == k:
        return a
    out = np.full((a.shape[0], k, a.shape[2]), np.nan)
    out[:, : a.shape[1]] = a
    return out


def _make_tracker(name: str | None, s: Scenario, batch: Batch) -> Tracker | None:
    """The tracker ``name`` for the episodes of ``s`` (None: none): the scenario's
    ``[perception]`` settings when it names that tracker, else the tracker's defaults."""
    if name is None:
        return None
    config = s.perception
    if config.method != name:
        config = dataclasses.replace(config, method=name, options=None)
    return make_tracker(config, batch.sensor, batch.params.radius_m)


def _tracked(st: Stepper, rows: np.ndarray) -> ObstacleTable:
    """The tracker's table of worlds ``rows`` as an obstacle table (world frame).

    The radius of a track is the tracker's assumed obstacle radius (``obstacle_radius_m`` of
    its options); a tracker without one (the oracle, whose tracks are the true obstacles)
    reports the radius of the obstacle at the track's position.
    """
    tracks = st.tracks
    centres = np.asarray(tracks.position_m)[rows]
    velocities = np.asarray(tracks.velocity_m_s)[rows]
    valid = np.asarray(tracks.valid)[rows]
    radius = getattr(st.tracker.options, "obstacle_radius_m", None)
    if radius is not None:
        radii = np.where(valid, float(radius), 0.0)
    elif st.field is None:
        radii = np.zeros(valid.shape)
    else:
        truth = _pad_slots(st.sensed.centres_m, st.field.n_slots)[rows]
        same = np.all(centres[:, :, None, :] == truth[:, None, :, :], axis=-1)
        same &= st.field.active[rows][:, None, :]
        radius_of = np.where(same, st.field.radius_m[rows][:, None, :], 0.0)
        radii = np.max(radius_of, axis=2, initial=0.0)
    return ObstacleTable(centres, velocities, radii, valid)
