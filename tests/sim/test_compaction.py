"""mecanav.sim.compaction: taking arrived worlds out of a run changes no world's numbers.

A batch whose worlds arrive at different ticks is run twice, once taking the arrived worlds
out (the default) and once stepping every world to the end; every world's recording cut at
its arrival (``Recording.world``) must be equal bit for bit, for every registered avoidance
method and tracker. The recorder's held rows and the row takers are tested alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import mecanav.sim.simulator as sim
from mecanav.metrics.episode import EPISODE_CHANNELS, episode_metrics
from mecanav.perception.health import HealthState
from mecanav.registry import REGISTRIES
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import with_methods
from mecanav.sim import compaction
from mecanav.sim.recording import Recorder


def _batch(family: str, method: str, tracker: str, n: int) -> tuple[list, sim.SimConfig]:
    """The first ``n`` episodes of a family (seed 7) that share one simulator batch."""
    from mecanav.bench.episodes import _group_key

    groups: dict = {}
    for i in range(3 * n):
        s = with_methods(make_family(family).episode(7, i).scenario, method, tracker)
        groups.setdefault(_group_key(s), []).append(s)
    worlds = max(groups.values(), key=len)[:n]
    return worlds, worlds[0].simulation


def _runs(
    worlds: list, cfg: sim.SimConfig, monkeypatch: pytest.MonkeyPatch
) -> tuple[sim.Recording, sim.Recording, list[tuple[int, int]]]:
    """(run taking arrived worlds out, run stepping all, the compactions made: (rows, kept))."""
    made: list[tuple[int, int]] = []
    drop = sim._Run.drop

    def counted(self: sim._Run, keep: np.ndarray) -> None:
        made.append((self.n, len(keep)))
        drop(self, keep)

    monkeypatch.setattr(sim._Run, "drop", counted)
    dropped = sim.run(build_batch(worlds), cfg)
    monkeypatch.setattr(compaction, "DROP_FRACTION", -1.0)
    whole = sim.run(build_batch(worlds), cfg)
    return dropped, whole, made


def assert_worlds_equal(a: sim.Recording, b: sim.Recording) -> None:
    """Every world of two recordings, cut at its arrival, equal bit for bit."""
    assert np.array_equal(a.reached_goal, b.reached_goal)
    assert np.array_equal(a.arrival_index, b.arrival_index)
    for i in range(a.n_worlds):
        wa, wb = a.world(i), b.world(i)
        assert wa.channels.keys() == wb.channels.keys()
        for name, x in wa.channels.items():
            y = wb.channels[name]
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), (i, name)


METHODS = REGISTRIES["avoidance method"].names()
TRACKERS = REGISTRIES["tracker"].names()


def _forced(
    worlds: list, cfg: sim.SimConfig, keep: list[int], tick: int, monkeypatch: pytest.MonkeyPatch
) -> sim.Recording:
    """A run of ``worlds`` that steps only the worlds ``keep`` from tick ``tick`` on."""
    sense = sim._Run.sense

    def dropping(self: sim._Run, k: int, t: float) -> dict:
        if k == tick:
            self.drop(np.array(keep))
            assert self.n == len(keep), "the run could not take its rows apart"
        return sense(self, k, t)

    monkeypatch.setattr(sim._Run, "sense", dropping)
    try:
        return sim.run(build_batch(worlds), cfg)
    finally:
        monkeypatch.setattr(sim._Run, "sense", sense)


def assert_forced_drop_changes_nothing(
    family: str, method: str, tracker: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Worlds 1 and 3 of 4 stepped alone from 3 s on compute what they computed in the
    whole batch, every channel bit for bit; worlds 0 and 2 hold their values of 2.98 s."""
    worlds, cfg = _batch(family, method, tracker, 4)
    cfg = dataclasses.replace(cfg, duration_s=6.0)
    whole = sim.run(build_batch(worlds), cfg)
    part = _forced(worlds, cfg, [1, 3], 150, monkeypatch)
    assert whole.channels.keys() == part.channels.keys()
    for name, x in whole.channels.items():
        y = part.channels[name]
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x[:, [1, 3]].tobytes() == y[:, [1, 3]].tobytes(), name
        assert x[:150].tobytes() == y[:150].tobytes(), name
        held = np.broadcast_to(y[149:150, [0, 2]], y[150:, [0, 2]].shape)
        assert np.array_equal(y[150:, [0, 2]], held, equal_nan=True), name


@pytest.mark.parametrize("method", METHODS)
def test_every_method_computes_the_same_with_fewer_rows(
    method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert_forced_drop_changes_nothing("crossing", method, "kalman", monkeypatch)


@pytest.mark.parametrize("tracker", TRACKERS)
def test_every_tracker_computes_the_same_with_fewer_rows(
    tracker: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert_forced_drop_changes_nothing("static_clutter", "priority_active", tracker, monkeypatch)


def test_arrived_worlds_leave_the_run_and_each_world_is_as_before(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    worlds, cfg = _batch("crossing", "priority_active", "kalman", 4)
    dropped, whole, made = _runs(worlds, cfg, monkeypatch)
    assert len(set(whole.arrival_index.tolist())) > 2  # the worlds arrive apart
    assert made and made[0][0] == 4 and made[0][1] <= 3
    assert_worlds_equal(dropped, whole)
    # the first world to arrive left the run after its arrival: its state stays as it was
    state, i = dropped.channels["state"], int(dropped.arrival_index.argmin())
    assert dropped.arrival_index[i] < len(dropped.t) - 2
    assert (state[-1, i] == state[-2, i]).all()
    assert np.hypot(*(state[-1, i, :2] - dropped.meta["reference"].goal_m)) < 0.01


def test_runs_with_faults_or_odometry_step_every_world() -> None:
    worlds, cfg = _batch("faults", "priority_active", "kalman", 3)
    batch = build_batch(worlds)
    assert batch.faults is not None and not sim._Run(batch, cfg, 10).droppable
    batch = dataclasses.replace(build_batch(worlds[:1]), faults=None, odometry=True)
    assert not sim._Run(batch, cfg, 10).droppable


def test_recorded_channels_can_be_chosen_and_give_the_same_metrics() -> None:
    worlds, cfg = _batch("crossing", "priority_active", "kalman", 3)
    cfg = dataclasses.replace(cfg, duration_s=6.0)
    full = sim.run(build_batch(worlds), cfg)
    few = sim.run(build_batch(worlds), cfg, channels=EPISODE_CHANNELS)
    assert set(few.channels) == {"state", *EPISODE_CHANNELS}
    assert {"track_pos", "wheel_speed", "torque", "obstacles"} <= set(full.channels)
    for i in range(3):
        assert episode_metrics(few.world(i), None) == episode_metrics(full.world(i), None)


def test_recorder_holds_rows_not_given() -> None:
    for n in (3, 80):  # a list of ticks, and a preallocated channel
        rec = Recorder(4)
        a = np.arange(n * 2.0).reshape(n, 2)
        rec.add(0.0, x=a, m=np.zeros(n, np.int8))
        rows = np.array([0, n - 1])
        rec.add(0.02, rows, x=np.full((2, 2), -1.0), m=np.ones(2, np.int8))
        rec.add(0.04, rows[1:], x=np.full((1, 2), -2.0), m=np.full(1, 2, np.int8))
        out = rec.finish(np.zeros(n, bool), np.zeros(n, int), {}).channels
        assert out["x"].shape == (3, n, 2) and out["m"].dtype == np.int8
        assert (out["x"][1, 1:-1] == a[1:-1]).all() and (out["x"][1, [0, -1]] == -1).all()
        assert (out["x"][2, 0] == -1).all() and (out["x"][2, -1] == -2).all()
        assert out["m"][2].tolist() == [1] + [0] * (n - 2) + [2]


def test_take_rows_keeps_types_flags_and_knows_the_world_axis() -> None:
    @dataclasses.dataclass(frozen=True)
    class Inner:
        a: np.ndarray
        cache: object = dataclasses.field(default="x", compare=False)

    @dataclasses.dataclass(frozen=True)
    class Outer:
        t_s: float
        inner: Inner
        b: np.ndarray | None

    ro = np.arange(8.0).reshape(4, 2)
    ro.flags.writeable = False
    out = compaction.take_rows(Outer(1.5, Inner(ro), None), np.array([3, 1]), 4)
    assert out.t_s == 1.5 and out.b is None and out.inner.cache is None
    assert out.inner.a.tolist() == [[6.0, 7.0], [2.0, 3.0]] and not out.inner.a.flags.writeable
    with pytest.raises(compaction.NotCompactableError):
        compaction.take_rows(np.zeros((3, 4)), np.array([0]), 4)
    with pytest.raises(compaction.NotCompactableError):
        compaction.take_rows({"a": 1}, np.array([0]), 4)
    # the health monitor's counters hold the worlds on their second axis
    h = HealthState(
        counts=np.arange(4 * 4 * 6).reshape(4, 4, 6),
        same_range_m=np.zeros((4, 6)),
        same_from_m=np.zeros((4, 6, 2)),
        reason=np.zeros((4, 6), np.int8),
    )
    taken = compaction.take_rows(h, np.array([2]), 4)
    assert (taken.counts == h.counts[:, 2:3]).all() and taken.reason.shape == (1, 6)


def test_should_drop() -> None:
    assert compaction.should_drop(3, 4) and not compaction.should_drop(4, 4)
    assert not compaction.should_drop(0, 4)
