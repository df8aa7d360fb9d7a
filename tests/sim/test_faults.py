"""Faults as scenario input: the specs, their time windows, and what they do to a run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.runner import full_summary, simulate
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import scenario_from_dict
from mecanav.sim.export import trace_table
from mecanav.sim.faults import (
    FaultSchedule,
    FaultSpec,
    active_labels,
    apply_sensor_faults,
    encoder_bias,
    stuck_init,
    wheel_factor,
    wheel_factors,
)
from mecanav.sim.simulator import run


def test_fault_spec_rules() -> None:
    assert FaultSpec("wheel_dead", wheel=2).label == "wheel_dead:w2"
    assert FaultSpec("sensor_stuck", sensor=1, value=0.5).label == "sensor_stuck:s1"
    bad = [
        (dict(kind="wheel_dead", sensor=1), "wheel: required"),
        (dict(kind="wheel_dead", wheel=1, sensor=2), "sensor: not used"),
        (dict(kind="sensor_dead", sensor=1, value=1.0), "value: not used"),
        (dict(kind="wheel_slip", wheel=1), "value: kind = 'wheel_slip' needs"),
        (dict(kind="wheel_slip", wheel=1, value=1.0), r"\[0, 1\)"),
        (dict(kind="encoder_bias", wheel=1), "needs the bias"),
        (dict(kind="sensor_stuck", sensor=1, value=-1.0), "stuck range"),
        (dict(kind="wheel_dead", wheel=1, start_s=3.0, end_s=3.0), "end_s: must be after"),
        (dict(kind="wheel_dead", wheel=0), "wheel: must be finite and in"),
    ]
    for kwargs, message in bad:
        with pytest.raises(ValueError, match=message):
            FaultSpec(**kwargs)


def _schedule() -> FaultSchedule:
    faults = FaultSchedule.from_specs(
        [
            [FaultSpec("wheel_dead", wheel=2, start_s=1.0, end_s=2.0)],
            [
                FaultSpec("wheel_slip", wheel=4, value=0.25),
                FaultSpec("encoder_bias", wheel=1, value=0.5, start_s=0.5),
            ],
            [],
        ]
    )
    assert faults is not None
    return faults


def test_wheel_faults_act_per_world_inside_their_window() -> None:
    faults = _schedule()
    assert FaultSchedule.from_specs([[], []]) is None
    at0 = wheel_factor(faults, 0.0)
    assert at0 is not None and at0.shape == (3, 4)
    np.testing.assert_array_equal(at0, [[1, 1, 1, 1], [1, 1, 1, 0.25], [1, 1, 1, 1]])
    np.testing.assert_array_equal(wheel_factor(faults, 1.0)[0], [1, 0, 1, 1])
    np.testing.assert_array_equal(wheel_factor(faults, 2.0)[0], [1, 1, 1, 1])  # end excluded
    assert encoder_bias(faults, 0.4) is None
    np.testing.assert_array_equal(encoder_bias(faults, 0.5)[1], [0.5, 0, 0, 0])
    assert wheel_factor(None, 1.0) is None and encoder_bias(None, 1.0) is None
    t = np.arange(0.0, 3.0, 0.02)
    many = wheel_factors(faults, t)
    ones = np.ones((3, 4))
    singles = [wheel_factor(faults, float(x)) for x in t]
    np.testing.assert_array_equal(many, np.stack([ones if f is None else f for f in singles]))
    assert wheel_factors(faults, np.array([5.0])) is not None  # the slip never ends
    assert wheel_factors(None, t) is None
    labels = active_labels(faults.specs[0], np.array([0.0, 1.5, 2.5]))
    assert labels == ["", "wheel_dead:w2", ""]


def test_sensor_faults_rewrite_the_readings() -> None:
    faults = FaultSchedule.from_specs(
        [
            [
                FaultSpec("sensor_dead", sensor=1),
                FaultSpec("sensor_stuck", sensor=2, value=0.7),
                FaultSpec("dropout_burst", sensor=3, start_s=1.0, end_s=2.0),
                FaultSpec("sensor_stuck", sensor=4),
            ],
            [],
        ]
    )
    held = stuck_init(faults, 6)
    ranges = np.arange(12, dtype=float).reshape(2, 6) / 10 + 1.0
    fired = np.ones(6, dtype=bool)
    r, f, held = apply_sensor_faults(faults, held, 1.5, ranges, fired)
    f = np.broadcast_to(f, r.shape)
    assert not f[0, 0] and np.isnan(r[0, 0])  # dead: discarded
    assert f[0, 1] and r[0, 1] == 0.7  # stuck at its value
    assert f[0, 2] and np.isnan(r[0, 2])  # dropout: fired, no echo
    assert r[0, 3] == ranges[0, 3]  # stuck without a value: holds its first echo
    np.testing.assert_array_equal(r[1], ranges[1])  # the other world is untouched
    np.testing.assert_array_equal(ranges, np.arange(12).reshape(2, 6) / 10 + 1.0)  # not mutated
    later = ranges + 1.0
    r2, _, _ = apply_sensor_faults(faults, held, 2.5, later, fired)
    assert r2[0, 3] == ranges[0, 3] and r2[0, 2] == later[0, 2]  # still held; burst over
    r3, _, _ = apply_sensor_faults(faults, held, 2.5, later, np.zeros(6, dtype=bool))
    np.testing.assert_array_equal(r3, later)  # nothing fired, nothing changed


SHORT = {
    "path": {"shape": "polyline", "points_m": [[0, 0], [1.2, 0], [1.2, 1.0]], "speed_m_s": 0.3},
    "sonar": {"enabled": False},
    "simulation": {"duration_s": 9.0},
}


def _scenario(faults: list[dict], **sections: dict) -> object:
    return scenario_from_dict({"name": "f", **SHORT, **sections, "faults": faults})


def test_dead_wheel_is_detected_reallocated_and_recorded() -> None:
    sc = _scenario([{"kind": "wheel_dead", "wheel": 3, "start_s": 2.0}])
    rec = simulate(sc)
    summary = full_summary(rec, None)
    assert summary["reached_goal"]
    (found,) = summary["wheel_faults_detected"]
    assert found["wheel"] == 3 and 2.0 < found["t_s"] < 2.5 and found["effectiveness"] == 0.0
    assert summary["wheels_failed"] == [3] and summary["actuation_rank"] == 3
    assert summary["faults"][0]["kind"] == "wheel_dead"
    after = rec.t > 2.0
    assert np.all(rec.channels["torque"][after, 0, 2] == 0.0)  # the dead motor gives nothing
    assert np.abs(rec.channels["torque"][:, 0]).max() <= sc.robot.max_wheel_torque_nm
    cols, rows = trace_table(rec)
    assert cols[-4:] == ["health1", "health2", "health3", "health4"]
    assert rows[-1, -4:].tolist() == [1.0, 1.0, 0.0, 1.0]
    off = dataclasses.replace(
        sc,
        controller=dataclasses.replace(
            sc.controller,
            reallocation=dataclasses.replace(sc.controller.reallocation, enabled=False),
        ),
    )
    blind = full_summary(simulate(off), None)
    assert summary["tracking_error_max_m"] < blind["tracking_error_max_m"]


def test_slipping_wheel_estimate_and_no_false_alarm_without_faults() -> None:
    sc = _scenario([{"kind": "wheel_slip", "wheel": 1, "start_s": 1.0, "value": 0.3}])
    rec = simulate(sc)
    health = rec.channels["wheel_health"][:, 0]
    assert health[-1, 0] == pytest.approx(0.3, abs=0.1) and np.all(health[:, 1:] == 1.0)
    clean = simulate(_scenario([]))
    assert np.all(clean.channels["wheel_health"] == 1.0)
    assert "faults" not in full_summary(clean, None)


def test_encoder_bias_moves_the_odometry_only() -> None:
    perception = {"pose_source": "odometry"}
    biased = simulate(
        _scenario([{"kind": "encoder_bias", "wheel": 1, "value": 2.0}], perception=perception)
    )
    clean = simulate(_scenario([], perception=perception))
    drift = np.abs(biased.channels["pose_est"][-1, 0] - clean.channels["pose_est"][-1, 0])
    assert drift.max() > 0.01
    np.testing.assert_array_equal(biased.channels["state"], clean.channels["state"])


def test_world_of_a_faulty_batch_equals_the_world_alone() -> None:
    a = _scenario([{"kind": "wheel_dead", "wheel": 2, "start_s": 1.5}])
    b = _scenario([{"kind": "wheel_slip", "wheel": 4, "start_s": 0.5, "value": 0.5}])
    c = _scenario([])
    batch = run(build_batch([a, b, c]), a.simulation)
    for i, sc in enumerate((a, b, c)):
        alone = run(build_batch([sc]), sc.simulation)
        np.testing.assert_array_equal(
            batch.channels["state"][: alone.t.size, i], alone.channels["state"][:, 0]
        )


def test_sensor_faults_in_a_run_are_recorded() -> None:
    sc = scenario_from_dict(
        {
            "name": "s",
            "path": {"shape": "polyline", "points_m": [[0, 0], [1.5, 0]], "speed_m_s": 0.3},
            "simulation": {"duration_s": 2.0},
            "obstacles": [{"radius_m": 0.15, "position_m": [1.0, 0.6]}],
            "faults": [
                {"kind": "sensor_dead", "sensor": 1},
                {"kind": "sensor_stuck", "sensor": 2, "value": 3.0},
            ],
        }
    )
    rec = simulate(sc)
    fired, ranges = rec.channels["fired"][:, 0], rec.channels["sonar"][:, 0]
    assert not fired[:, 0].any() and fired[:, 1].any()
    assert np.all(ranges[fired[:, 1], 1] == 3.0)
    assert fired[:, 2].any() and not np.all(ranges[fired[:, 2], 2] == 3.0)  # others untouched
    assert [f["kind"] for f in full_summary(rec, None)["faults"]] == ["sensor_dead", "sensor_stuck"]


def _of_worlds(*per_world: tuple[FaultSpec, ...]) -> FaultSchedule:
    schedule = FaultSchedule.from_specs(per_world)
    assert schedule is not None
    return schedule


def test_faults_at_per_world_times_match_each_world_at_its_time() -> None:
    slip = FaultSpec("wheel_slip", wheel=2, start_s=1.0, end_s=2.0, value=0.5)
    dead = FaultSpec("wheel_dead", wheel=4, start_s=3.0)
    schedule = _of_worlds((slip,), (dead,), (slip, dead))
    t = np.array([1.5, 2.5, 3.5])
    factor = wheel_factor(schedule, t)
    for i in range(3):
        alone = wheel_factor(schedule, float(t[i]))
        assert np.array_equal(factor[i], np.ones(4) if alone is None else alone[i])
    assert factor[0, 1] == 0.5 and factor[1, 3] == 1.0 and factor[2, 3] == 0.0
    assert factor[2, 1] == 1.0  # world 2's slip ended at 2 s


def test_take_and_splice_keep_each_worlds_faults() -> None:
    stuck = FaultSpec("sensor_stuck", sensor=3, value=0.7)
    dead = FaultSpec("sensor_dead", sensor=1, start_s=0.5)
    slip = FaultSpec("wheel_slip", wheel=1, value=0.25)
    schedule = _of_worlds((stuck,), (), (dead, slip))
    part, kept = schedule.take(np.array([0, 2]))
    assert part.n_worlds == 2 and part.specs == ((stuck,), (dead, slip))
    assert np.array_equal(part.world, [0, 1, 1]) and np.array_equal(kept, [0, 1, 2])
    other = _of_worlds((slip,), (stuck,))
    spliced = schedule.splice(np.array([2, 1]), other)
    assert spliced.specs == ((stuck,), (stuck,), (slip,))
    again = _of_worlds((stuck,), (stuck,), (slip,))
    for t in (0.0, 1.0):
        assert np.array_equal(wheel_factor(spliced, t), wheel_factor(again, t))
        ranges = np.full((3, 6), 2.0)
        got = apply_sensor_faults(spliced, spliced.stuck_values(), t, ranges, np.ones(6, bool))
        want = apply_sensor_faults(again, again.stuck_values(), t, ranges, np.ones(6, bool))
        assert np.array_equal(got[0], want[0])
    empty = FaultSchedule.empty(2)
    assert not empty.has_sensor_faults and not empty.has_wheel_faults
    assert wheel_factor(empty, np.zeros(2)) is None
