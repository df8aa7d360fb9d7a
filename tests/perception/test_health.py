"""The sensor health monitor: each kind of evidence fails a sensor, contradiction recovers it,
worlds are independent, and in a run a stuck or dead sensor is found and its readings dropped."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.perception.health import (
    REASONS,
    HealthOptions,
    SensorHealthMonitor,
    expected_echoes,
    health_step,
    trusted_readings,
)
from mecanav.perception.tracks import Tracks
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import scenario_from_dict
from mecanav.scenario.validate import ConfigError
from mecanav.sensing.base import Readings
from mecanav.sensing.layout import SonarLayout
from mecanav.sim.simulator import run

LAYOUT = SonarLayout.paper()
OPTS = HealthOptions()


def monitor(options: HealthOptions = OPTS, compiled: bool = True) -> SensorHealthMonitor:
    return SensorHealthMonitor(options, LAYOUT, np.radians(15.0), 4.0, compiled)


def readings(ranges: np.ndarray, fired: np.ndarray, invalid: np.ndarray | None = None) -> Readings:
    return Readings(np.asarray(ranges, float), np.asarray(fired, bool), LAYOUT, invalid)


def reason(state, world: int, sensor: int) -> str:
    return REASONS[int(state.reason[world, sensor])]


def test_invalid_readings_fail_a_sensor_and_valid_ones_recover_it() -> None:
    m = monitor()
    s = m.init(1)
    pose = np.zeros((1, 3))
    none = np.full((1, 6), np.nan)
    invalid = np.zeros((1, 6), bool)
    invalid[0, 2] = True
    fired = ~invalid
    for i in range(OPTS.invalid_count):
        assert reason(s, 0, 2) == "ok", i
        s = m.step(s, readings(none, fired, invalid), pose, None, 0.06 * i)
    assert reason(s, 0, 2) == "invalid"
    assert s.ok.sum() == 5
    for i in range(OPTS.recover_count):
        assert reason(s, 0, 2) == "invalid"
        s = m.step(s, readings(none, np.ones((1, 6), bool)), pose, None, 1 + 0.06 * i)
    assert s.ok.all()


def test_a_repeated_range_fails_a_sensor_only_while_the_robot_moves() -> None:
    m = monitor()
    fired = np.zeros((1, 6), bool)
    fired[0, 0] = True
    ranges = np.full((1, 6), np.nan)
    ranges[0, 0] = 1.234
    # sensor 1 points along +x: standing still proves nothing; moving across its axis (y)
    # or along it (x) by stuck_motion_m over the equal echoes marks it stuck
    for step, expected in (((0.0, 0.0), "ok"), ((0.0, 0.03), "stuck"), ((0.03, 0.0), "stuck")):
        s = m.init(1)
        for i in range(OPTS.stuck_count + 2):
            pose = np.array([[step[0] * i, step[1] * i, 0.0]])
            s = m.step(s, readings(ranges, fired), pose, None, 0.06 * i)
        assert reason(s, 0, 0) == expected
    # too little travel over the equal echoes: not stuck
    s = m.init(1)
    for i in range(OPTS.stuck_count + 2):
        pose = np.array([[0.0, 0.5 * OPTS.stuck_motion_m * i / (OPTS.stuck_count + 1), 0.0]])
        s = m.step(s, readings(ranges, fired), pose, None, 0.06 * i)
    assert reason(s, 0, 0) == "ok"
    for i in range(OPTS.stuck_count + 2):  # and stuck again from a real stuck run
        s = m.step(s, readings(ranges, fired), np.array([[0.03 * i, 0.0, 0.0]]), None, 1 + i)
    assert reason(s, 0, 0) == "stuck"
    # a changing range contradicts: trusted again after recover_count of them
    for i in range(OPTS.recover_count):
        ranges = ranges.copy()
        ranges[0, 0] = 1.0 - 0.01 * i
        s = m.step(s, readings(ranges, fired), np.zeros((1, 3)), None, 2 + i)
    assert s.ok.all()


def one_track(position: tuple[float, float], t_s: float, n_readings: int = 20) -> Tracks:
    n, k = 1, 2
    track_id = np.array([[0, -1]])
    pos = np.full((n, k, 2), np.nan)
    pos[0, 0] = position
    return Tracks(
        track_id=track_id,
        position_m=pos,
        velocity_m_s=np.zeros((n, k, 2)),
        covariance=np.zeros((n, k, 4, 4)),
        age_s=np.array([[5.0, np.nan]]),
        n_readings=np.array([[n_readings, 0]]),
        last_seen_s=np.array([[t_s, np.nan]]),
        direction=np.zeros((n, k), np.int8),
    )


def test_a_sensor_silent_on_a_track_inside_its_cone_is_failed() -> None:
    m = monitor()
    s = m.init(1)
    pose = np.zeros((1, 3))
    fired = np.ones((1, 6), bool)
    silence = np.full((1, 6), np.nan)
    for i in range(OPTS.silent_count):
        t = 0.06 * i
        s = m.step(s, readings(silence, fired), pose, one_track((1.5, 0.0), t), t)
    # both forward sensors (at ±10°, pointing ahead) have the track in their cone core
    assert [reason(s, 0, j) for j in range(6)] == ["disagrees"] * 2 + ["ok"] * 4
    # a stale track or a young one is no evidence
    for track in (one_track((1.5, 0.0), -10.0), one_track((1.5, 0.0), 0.0, n_readings=1)):
        s = m.init(1)
        for i in range(OPTS.silent_count + 2):
            s = m.step(s, readings(silence, fired), pose, track, 0.06 * i)
        assert s.ok.all()


def random_ticks(seed: int, n: int, ticks: int):
    """Random readings with some sensors dead, repeated ranges and silences against tracks."""
    rng = np.random.default_rng(seed)
    dead = rng.random((n, 6)) < 0.2
    dead[0, 0] = True
    stuck = (rng.random((n, 6)) < 0.15) & ~dead
    stuck[1, 0] = True
    deaf = np.zeros((n, 6), bool)
    deaf[2, 1] = True
    for t in range(ticks):
        values = np.round(rng.uniform(0.3, 3, (n, 6)), 1)
        ranges = np.where(stuck, 1.5, np.where(rng.random((n, 6)) < 0.5, values, np.nan))
        ranges[deaf] = np.nan
        fired = ((rng.random((n, 6)) < 0.7) | stuck | deaf) & ~dead
        invalid = ((rng.random((n, 6)) < 0.3) & ~fired) | dead
        pose = rng.normal(size=(n, 3)) * 0.01 + np.array([[0.03 * t, 0, 0]])
        expected = rng.random((n, 6)) < 0.8
        yield readings(ranges, fired, invalid), pose, expected, 0.06 * t


def _rows(r: Readings, i: int) -> Readings:
    return readings(r.ranges_m[i : i + 1], r.fired[i : i + 1], r.invalid[i : i + 1])


@pytest.mark.parametrize("compiled", [True, False])
def test_world_i_does_not_depend_on_the_batch(compiled: bool) -> None:
    n = 5
    m = monitor(compiled=compiled)
    states = [m.init(n)] + [m.init(1) for _ in range(n)]
    for r, pose, _, t in random_ticks(3, n, 40):
        states[0] = m.step(states[0], r, pose, None, t)
        for i in range(n):
            states[1 + i] = m.step(states[1 + i], _rows(r, i), pose[i : i + 1], None, t)
    assert states[0].reason.any()
    for i in range(n):
        for f in dataclasses.fields(states[0]):
            got, alone = getattr(states[0], f.name), getattr(states[1 + i], f.name)
            axis = 1 if f.name == "counts" else 0
            np.testing.assert_array_equal(np.take(got, [i], axis), alone)


def test_kernel_agrees_with_the_numpy_reference() -> None:
    fast, slow = monitor(compiled=True), monitor(compiled=False)
    n = 8
    a, b = fast.init(n), slow.init(n)
    seen = set()
    for r, pose, expected, _ in random_ticks(11, n, 80):
        a = fast._kernel_step(a, r, pose, expected)
        b = health_step(b, r, pose, expected, LAYOUT, OPTS)
        for f in dataclasses.fields(a):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
        seen |= set(np.unique(a.reason).tolist())
    assert seen == {0, 1, 2, 3}


def test_expected_echoes_kernel_agrees_with_the_numpy_reference() -> None:
    rng = np.random.default_rng(5)
    n, k = 64, 6
    tracks = _random_tracks(rng, n, k)
    pose = np.column_stack([rng.normal(size=(n, 2)), rng.uniform(-4, 4, n)])
    m = monitor()
    fast = m._expected(tracks, pose, 1.0)
    slow = expected_echoes(tracks, pose, LAYOUT, np.radians(15.0), 4.0, 1.0, OPTS)
    np.testing.assert_array_equal(fast, slow)
    assert 0 < slow.sum() < slow.size


def _random_tracks(rng: np.random.Generator, n: int, k: int) -> Tracks:
    track_id = np.where(rng.random((n, k)) < 0.7, 1, -1)
    return Tracks(
        track_id=track_id,
        position_m=rng.uniform(-3, 3, (n, k, 2)),
        velocity_m_s=np.zeros((n, k, 2)),
        covariance=np.zeros((n, k, 4, 4)),
        age_s=np.full((n, k), 5.0),
        n_readings=rng.integers(0, 12, (n, k)),
        last_seen_s=np.where(rng.random((n, k)) < 0.8, rng.uniform(0.5, 1.0, (n, k)), np.nan),
        direction=np.zeros((n, k), np.int8),
    )


def test_the_fused_step_with_tracks_agrees_with_the_numpy_reference() -> None:
    rng = np.random.default_rng(9)
    fast, n = monitor(compiled=True), 8
    a, b = fast.init(n), fast.init(n)
    seen, expected_any = set(), 0
    for r, pose, _, _ in random_ticks(12, n, 80):
        tracks = _random_tracks(rng, n, 3)
        before = {f.name: np.copy(getattr(a, f.name)) for f in dataclasses.fields(a)}
        new = fast.step(a, r, pose, tracks, 1.0)
        for name, value in before.items():  # the state passed in is left as it was
            np.testing.assert_array_equal(getattr(a, name), value)
        expected = expected_echoes(tracks, pose, LAYOUT, np.radians(15.0), 4.0, 1.0, OPTS)
        b = health_step(b, r, pose, expected, LAYOUT, OPTS)
        a = new
        for f in dataclasses.fields(a):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
        seen |= set(np.unique(a.reason).tolist())
        expected_any += int(expected.any())
    assert expected_any > 0 and len(seen) >= 3


def test_the_fused_step_with_reuse_alternates_two_sets_and_agrees() -> None:
    """With ``reuse`` a step from the state the last one returned writes into the arrays of
    that state's predecessor; the states equal those of steps into new arrays, a step from an
    older state writes new arrays, and a state's arrays hold until the next-but-one step."""
    rng = np.random.default_rng(11)
    reused, fresh, n = monitor(compiled=True), monitor(compiled=True), 4
    a, b = reused.init(n), fresh.init(n)
    history: list = []
    for i, (r, pose, _, _) in enumerate(random_ticks(13, n, 40)):
        tracks = _random_tracks(rng, n, 3)
        new = reused.step(a, r, pose, tracks, 1.0, reuse=True)
        b = fresh.step(b, r, pose, tracks, 1.0)
        for f in dataclasses.fields(b):
            np.testing.assert_array_equal(getattr(new, f.name), getattr(b, f.name))
        if i >= 2:
            assert new.counts is history[-2][0].counts  # the set two steps back, again
            assert new.counts is not a.counts
        history.append(
            (new, {f.name: np.copy(getattr(new, f.name)) for f in dataclasses.fields(new)})
        )
        kept, values = history[-2] if i >= 1 else history[-1]
        for name, value in values.items():  # the previous step's state still holds
            np.testing.assert_array_equal(getattr(kept, name), value)
        a = new
    r, pose, _, _ = next(iter(random_ticks(14, n, 1)))
    tracks = _random_tracks(rng, n, 3)
    other = dataclasses.replace(b)  # (equal to the latest state, but not the one written)
    branch = reused.step(other, r, pose, tracks, 1.0, reuse=True)
    assert all(branch.counts is not h[0].counts for h in history)
    expected = fresh.step(b, r, pose, tracks, 1.0)
    for f in dataclasses.fields(expected):
        np.testing.assert_array_equal(getattr(branch, f.name), getattr(expected, f.name))


def test_trusted_readings_drop_failed_sensors() -> None:
    r = readings(np.array([[1.0, 2.0, np.nan, 3.0, np.nan, 4.0]]), np.ones((1, 6), bool))
    ok = np.array([[True, False, True, True, True, True]])
    t = trusted_readings(r, ok)
    assert t.fired.tolist() == [[True, False, True, True, True, True]]
    assert np.isnan(t.ranges_m[0, 1]) and t.ranges_m[0, 0] == 1.0


STRAIGHT = {
    "name": "health",
    "path": {"points_m": [[0, 0], [5, 0]], "speed_m_s": 0.3},
    "obstacles": [{"radius_m": 0.15, "position_m": [2.5, 1.5]}],
    "avoidance": {"method": "priority_predictive"},
    "simulation": {"duration_s": 8.0},
}


def _run(extra: dict):
    sc = scenario_from_dict({**STRAIGHT, **extra})
    return run(build_batch([sc]), sc.simulation).world(0)


@pytest.mark.parametrize(
    "fault",
    [{"kind": "sensor_stuck", "sensor": 1, "value": 0.8}, {"kind": "sensor_dead", "sensor": 2}],
)
def test_a_stuck_or_dead_forward_sensor_is_found_and_ignored(fault: dict) -> None:
    rec = _run({"faults": [fault]})
    ok = rec.channels["sensor_ok"][:, 0]
    failed_at = rec.t[np.argmax(~ok[:, fault["sensor"] - 1])]
    assert 0 < failed_at < 1.5
    others = np.delete(ok, fault["sensor"] - 1, axis=1)
    assert others.all()
    assert not ok[-1, fault["sensor"] - 1]
    if fault["kind"] == "sensor_stuck":
        # after the verdict the tracker no longer gets the phantom echo
        after = rec.t > failed_at + 0.1
        assert not rec.channels["fired"][after, 0, 0].any()
        assert rec.channels["fired"][after, 0, 1].any()


def test_fault_free_run_trusts_every_sensor_and_the_monitor_can_be_switched_off() -> None:
    rec = _run({})
    assert rec.channels["sensor_ok"].all()
    off = _run({"health": {"enabled": False}})
    assert "sensor_ok" not in off.channels
    np.testing.assert_array_equal(off.channels["state"], rec.channels["state"])


def test_health_section_is_validated() -> None:
    with pytest.raises(ConfigError, match=r"health\.silent_count"):
        scenario_from_dict({**STRAIGHT, "health": {"silent_count": 0}})
    with pytest.raises(ConfigError, match="did you mean 'stuck_count'"):
        scenario_from_dict({**STRAIGHT, "health": {"stuck_cnt": 3}})


def _fused_states(n: int, n_spans: int, rows: slice, monkeypatch: pytest.MonkeyPatch) -> list:
    """The fused step's states of worlds ``rows`` of n random worlds, ticks of random tracks,
    the worlds cut into ``n_spans`` spans (1: the serial kernel)."""
    import mecanav.perception.health as health

    monkeypatch.setattr(health, "spans", lambda n_worlds, min_worlds=0: n_spans)
    rng, m = np.random.default_rng(21), monitor(compiled=True)
    state, out = None, []
    for r, pose, _, _ in random_ticks(22, n, 30):
        tracks = _random_tracks(rng, n, 3)
        part = Readings(r.ranges_m[rows], r.fired[rows], r.layout, r.invalid[rows])
        sub = Tracks(*(
            None if (v := getattr(tracks, f.name)) is None else v[rows]
            for f in dataclasses.fields(Tracks)
        ))  # fmt: skip
        state = m.init(part.ranges_m.shape[0]) if state is None else state
        state = m.step(state, part, pose[rows], sub, 1.0, reuse=True)
        out.append({f.name: np.copy(getattr(state, f.name)) for f in dataclasses.fields(state)})
    return out


def test_the_threaded_fused_step_is_the_serial_one_bit_for_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    n, every = 83, slice(None)
    serial = _fused_states(n, 1, every, monkeypatch)
    assert any(s["reason"].any() for s in serial)
    for n_spans in (2, 3, 5):
        threaded = _fused_states(n, n_spans, every, monkeypatch)
        for a, b in zip(serial, threaded, strict=True):
            for name in a:
                assert a[name].tobytes() == b[name].tobytes(), name


def test_the_threaded_fused_step_world_is_independent_of_the_batch(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    whole = _fused_states(83, 2, slice(None), monkeypatch)
    rows = slice(13, 83)
    part = _fused_states(83, 2, rows, monkeypatch)
    for a, b in zip(whole, part, strict=True):
        for name in a:
            axis = 1 if name == "counts" else 0
            got = a[name][:, rows] if axis else a[name][rows]
            assert np.ascontiguousarray(got).tobytes() == b[name].tobytes(), name
