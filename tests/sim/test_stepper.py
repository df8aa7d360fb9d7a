"""The stepper: per-world clocks match the simulator's single clock, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.gym.core import for_env
from mecanav.perception import available_trackers
from mecanav.perception.base import with_kernels
from mecanav.perception.config import PerceptionConfig
from mecanav.planning.avoidance.policy import PolicyOptions, observation, pursue_carrot
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import AvoidanceConfig
from mecanav.scenario.families import make_family
from mecanav.sensing import noise
from mecanav.sensing.sonar import SonarConfig, due_per_world, due_sensors
from mecanav.sim.simulator import run
from mecanav.sim.stepper import Stepper
from mecanav.world.obstacles import ObstacleField, obstacle_states, splice_rows

POLICY = "mecanav.planning.avoidance.policy:pursue_carrot"


def test_counter_seeds_draw_what_the_counter_draws() -> None:
    seeds = np.array([0, 7, 2**63 + 5], dtype=np.uint64)
    counters = np.array([3, 0, 912345])
    moved = noise.counter_seeds(seeds, counters)
    for i in range(3):
        expect = noise.normal(seeds[i : i + 1], int(counters[i]), (6,), stream=4)
        assert np.array_equal(noise.normal(moved[i : i + 1], 0, (6,), stream=4), expect)
    x = np.array([1, 2**64 - 1, 12345], dtype=np.uint64)
    assert np.array_equal(noise.unmix64(noise.mix64(x)), x)


@pytest.mark.parametrize("firing", ["simultaneous", "groups"])
def test_due_per_world_is_due_sensors_row_by_row(firing: str) -> None:
    config = SonarConfig(firing=firing)
    t_prev = np.array([-1.0, 0.0, 0.02, 0.5, 1.0, 0.3])
    t_now = np.array([0.0, 0.02, 0.04, 0.52, 1.0, 0.36])
    rows = due_per_world(t_prev, t_now, config)
    for i in range(len(t_now)):
        assert np.array_equal(rows[i], due_sensors(t_prev[i], t_now[i], config))


def test_obstacles_at_per_world_times_match_each_world_at_its_time() -> None:
    family = make_family("patrol")
    field = build_batch([family.episode(0, i).scenario for i in range(3)]).obstacles
    t = np.array([0.0, 3.7, 12.04])
    pos, vel = obstacle_states(field, t)
    for i in range(3):
        p, v = obstacle_states(field, float(t[i]))
        assert np.array_equal(pos[i], p[i], equal_nan=True)
        assert np.array_equal(vel[i], v[i], equal_nan=True)


def test_splice_rows_keeps_the_other_worlds_states() -> None:
    family = make_family("multi")
    a = build_batch([family.episode(0, i).scenario for i in range(3)]).obstacles
    b = build_batch([family.episode(1, 9).scenario]).obstacles
    spliced = splice_rows(a, np.array([1]), b)
    assert isinstance(spliced, ObstacleField)
    pa, _ = obstacle_states(a, 2.5)
    pb, _ = obstacle_states(b, 2.5)
    ps, _ = obstacle_states(spliced, 2.5)
    assert np.array_equal(ps[0, : a.n_slots], pa[0], equal_nan=True)
    assert np.array_equal(ps[1, : b.n_slots], pb[0], equal_nan=True)


def test_stepper_under_a_policy_is_the_simulator_with_the_policy_method() -> None:
    """The stepper (each world on its own clock) driven by a policy reproduces, bit for bit,
    the simulator running the same policy as its avoidance method."""
    options = PolicyOptions(path=POLICY)
    episode = make_family("crossing", {"length_m": 3.0}).episode(2, 0).scenario
    scenario = dataclasses.replace(for_env(episode), avoidance=AvoidanceConfig("policy", options))
    rec = run(build_batch([scenario]), scenario.simulation)
    stepper = Stepper(build_batch([scenario]), scenario.simulation, options)
    states = [stepper.state.copy()]
    ranges = [stepper.ranges_m.copy()]
    rows = np.array([0])
    for _ in range(len(rec.t) - 1):
        obs = observation(
            stepper.ranges_m, stepper.sensor.range_max_m, stepper.state[:, :3],
            stepper.state[:, 3:], stepper.batch.reference.goal_m, stepper.targets.carrot_m,
        )  # fmt: skip
        stepper.step(pursue_carrot(obs), rows)
        states.append(stepper.state.copy())
        ranges.append(stepper.ranges_m.copy())
    assert len(rec.t) > 100
    assert np.array_equal(np.array(states), rec.channels["state"])
    latest = np.array(ranges)
    heard = np.isfinite(latest)
    assert heard.any()
    fired = rec.channels["fired"][:, 0]
    assert np.array_equal(
        latest[1:, 0][fired[1:]], rec.channels["sonar"][1:, 0][fired[1:]], equal_nan=True
    )


def _policy_run(scenario, options: PolicyOptions) -> tuple[np.ndarray, np.ndarray]:
    """States (T, 1, 6) and latest ranges (T, 1, S) of the stepper driven by pursue_carrot for
    as many ticks as the simulator records."""
    stepper = Stepper(build_batch([scenario]), scenario.simulation, options)
    states, ranges = [stepper.state.copy()], [stepper.ranges_m.copy()]
    n_ticks = round(scenario.simulation.duration_s / scenario.simulation.control_period_s)
    for _ in range(n_ticks):
        obs = observation(
            stepper.ranges_m, stepper.sensor.range_max_m, stepper.state[:, :3],
            stepper.state[:, 3:], stepper.batch.reference.goal_m, stepper.targets.carrot_m,
        )  # fmt: skip
        stepper.step(pursue_carrot(obs), np.array([0]))
        states.append(stepper.state.copy())
        ranges.append(stepper.ranges_m.copy())
    return np.array(states), np.array(ranges)


@pytest.mark.parametrize("index", range(6))
def test_stepper_with_a_fault_is_the_simulator_with_that_fault(index: int) -> None:
    """Every fault kind of the `faults` family: the stepper's trajectory under the policy is
    the simulator's bit for bit, and its readings equal the simulator's wherever the
    simulator reports a sensor fired; a dead sensor's due readings are NaN."""
    options = PolicyOptions(path=POLICY)
    episode = make_family("faults", {"length_m": 3.0}).episode(2, index)
    scenario = dataclasses.replace(
        for_env(episode.scenario), avoidance=AvoidanceConfig("policy", options)
    )
    sim = dataclasses.replace(scenario.simulation, duration_s=8.0)
    scenario = dataclasses.replace(scenario, simulation=sim)
    rec = run(build_batch([scenario]), scenario.simulation)
    states, latest = _policy_run(scenario, options)
    assert len(rec.t) == len(states) > 300
    assert np.array_equal(states, rec.channels["state"])
    fired = rec.channels["fired"][:, 0]
    assert np.array_equal(latest[:, 0][fired], rec.channels["sonar"][:, 0][fired], equal_nan=True)
    clean = dataclasses.replace(scenario, faults=())
    clean_states, _ = _policy_run(clean, options)
    kind, fault = episode.params["fault_kind"], episode.scenario.faults[0]
    if kind in ("wheel_dead", "wheel_slip"):
        assert not np.array_equal(states, clean_states)
    elif kind == "encoder_bias":  # the environments' pose is the true one
        assert np.array_equal(states, clean_states)
    else:
        s = fault.sensor - 1
        if kind == "sensor_dead":
            assert np.all(np.isnan(latest[:, 0, s]))
        elif kind == "sensor_stuck":
            assert np.all(latest[1:, 0, s] == fault.value)
        else:  # a dropout burst: no echo inside its window, from the first reading in it
            t = rec.t
            inside = (t >= fault.start_s + 0.1) & (t < fault.end_s)
            assert inside.sum() > 20 and np.all(np.isnan(latest[inside, 0, s]))


@pytest.mark.parametrize("index", [0, 3])
@pytest.mark.parametrize("name", available_trackers())
def test_one_worlds_tracker_on_its_own_clock_is_the_simulators(name: str, index: int) -> None:
    """One world with a fault (a dead sensor, a dead wheel): the stepper's tracker, on its
    per-world clock, gives the table the simulator records, bit for bit (both on the numpy
    arithmetic; the simulator's compiled kalman kernels agree with it to about 1e-15 m)."""
    options = PolicyOptions(path=POLICY)
    episode = make_family("faults", {"length_m": 3.0}).episode(2, index).scenario
    sim = dataclasses.replace(episode.simulation, duration_s=8.0, kernels="numpy")
    scenario = dataclasses.replace(
        for_env(episode), avoidance=AvoidanceConfig("policy", options),
        perception=PerceptionConfig(method=name), simulation=sim,
    )  # fmt: skip
    batch = build_batch([scenario])
    batch.tracker = with_kernels(batch.tracker, False)
    rec = run(batch, scenario.simulation)
    stepper = Stepper(build_batch([scenario]), sim, options, with_kernels(batch.tracker, False))
    ids, pos = [stepper.tracks.track_id.copy()], [stepper.tracks.position_m.copy()]
    for _ in range(len(rec.t) - 1):
        obs = observation(
            stepper.ranges_m, stepper.sensor.range_max_m, stepper.state[:, :3],
            stepper.state[:, 3:], stepper.batch.reference.goal_m, stepper.targets.carrot_m,
        )  # fmt: skip
        stepper.step(pursue_carrot(obs), np.array([0]))
        ids.append(stepper.tracks.track_id.copy())
        pos.append(stepper.tracks.position_m.copy())
    assert np.array_equal(np.array(ids), rec.channels["track_id"])
    assert np.any(rec.channels["track_id"] >= 0)
    assert np.array_equal(np.array(pos), rec.channels["track_pos"], equal_nan=True)
