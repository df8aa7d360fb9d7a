"""The packed tick of the Kalman tracker against its kernels stage by stage, bit for bit."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.base import TrackerInput
from mecanav.perception.kalman import packed as py_packed
from mecanav.perception.kalman.compiled import packed as nb_packed
from mecanav.perception.kalman.packed import PackedState
from mecanav.perception.kalman.state import KalmanState
from mecanav.sensing.base import WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig

DT_S = 0.02

# Three worlds passing a standing disc (its size fit comes to hold), a disc crossing the path
# and two discs side by side (world 1 shifted); the crossing disc vanishes at 7 s and one of
# the pair at 10 s, so that their tracks time out.
CENTRES = np.array([[2.0, 0.65], [3.2, -1.6], [3.6, 0.8], [3.6, 1.15]])
VELOCITY = np.array([[0.0, 0.0], [0.0, 0.32], [0.0, 0.0], [0.0, 0.0]])
RADII = np.array([0.3, 0.15, 0.12, 0.12])
VANISH = np.array([np.inf, 7.0, 10.0, np.inf])


def scene(n_ticks: int, sensor: object) -> list[TrackerInput]:
    """The scene's inputs, tick by tick, for three worlds (the robots drive along +x)."""
    shift = np.array([0.0, 0.15, -0.1])[:, None, None] * np.array([1.0, 0.5])
    radii = np.tile(RADII, (3, 1))
    path = np.tile([1.0, 0.0], (3, 1))
    seeds = np.array([5, 6, 7], np.uint64)
    out = []
    for k in range(n_ticks):
        t = k * DT_S
        pose = np.stack([np.full(3, 0.3 * t), [0.0, 0.05, -0.05], [0.0, 0.01 * t, -0.01 * t]], 1)
        centre = CENTRES[None] + shift + VELOCITY[None] * t
        active = np.tile(t < VANISH, (3, 1))
        world = WorldSnapshot(t, centre, np.tile(VELOCITY, (3, 1, 1)), radii, active)
        readings = sensor.read(pose, world, seeds, k, t - DT_S, t)
        out.append(TrackerInput(t, readings, world, pose, pose + 0.002 * k / n_ticks, path))
    return out


def _arrays(obj: object, name: str = "state") -> dict[str, np.ndarray]:
    """Every array of a state or table by its dotted name (the compact form left out)."""
    if obj is None or isinstance(obj, bool | int | float | np.ndarray):
        return {name: np.asarray(obj)}
    out: dict[str, np.ndarray] = {}
    for f in dataclasses.fields(obj):
        if f.name != "compact":
            out.update(_arrays(getattr(obj, f.name), f"{name}.{f.name}"))
    return out


def _assert_same(a: object, b: object, where: str) -> None:
    """The same arrays, dtypes, shapes and bytes."""
    xa, xb = _arrays(a), _arrays(b)
    assert xa.keys() == xb.keys(), where
    for k, x in xa.items():
        y = xb[k]
        assert (x.dtype, x.shape) == (y.dtype, y.shape), f"{where}: {k}"
        assert x.tobytes() == y.tobytes(), f"{where}: {k} differs"


def _trackers(options: dict | None = None) -> tuple[object, object]:
    """The packed tracker and the same tracker stage by stage."""
    sensor = make_sensor("sonar", SonarConfig(dropout_prob=0.05))
    config = PerceptionConfig(method="kalman", options=options)
    packed, staged = make_tracker(config, sensor), make_tracker(config, sensor)
    staged.packed_max_worlds = 0
    return packed, staged


# The defaults, and close tracks merged whatever their velocities (merges in this scene).
OPTIONS = ({}, {"merge_radius_m": 0.45, "merge_velocity_chi2": 1e12})


@pytest.mark.parametrize("options", OPTIONS)
def test_packed_tick_equals_the_stages_tick_by_tick(options: dict) -> None:
    packed, staged = _trackers(options)
    inputs = scene(700, packed.context.sensor)
    sa, sb = packed.init(3), staged.init(3)
    events = {"births": 0, "deaths": 0, "merges": 0, "fit": 0}
    for k, inp in enumerate(inputs):
        prev = sb
        if k in (150, 420):  # a state rebuilt from its fields (packed again by the next tick)
            sa = dataclasses.replace(sa)
        if k == 300:  # the reference's state taken over
            sa = sb
        sa, sb = packed.update(sa, inp), staged.update(sb, inp)
        assert type(sa) is PackedState and type(sb) is KalmanState
        ta, tb = packed.tracks(sa), staged.tracks(sb)
        _assert_same(ta, tb, f"table of tick {k}")
        _assert_same(sa, sb, f"state of tick {k}")
        gone = (prev.track_id >= 0) & ~(prev.track_id[..., None] == sb.track_id[:, None]).any(-1)
        events["births"] += int(np.sum(sb.next_id - prev.next_id))
        events["deaths"] += int(np.sum(gone))
        timeout = packed.options.track_timeout_s
        events["merges"] += int(np.sum(gone & (inp.t_s - prev.last_seen_s <= timeout - DT_S)))
        r0 = packed.options.obstacle_radius_m
        events["fit"] += int(np.any(tb.radius_m[tb.track_id >= 0] != r0))
    assert events["births"] >= 6 and events["deaths"] >= 3 and events["fit"] >= 50, events
    assert events["merges"] >= 1, events


def test_packed_tick_without_readings_and_with_expiry() -> None:
    packed, staged = _trackers()
    inputs = scene(120, packed.context.sensor)
    sa, sb = packed.init(3), staged.init(3)
    for inp in inputs:
        sa, sb = packed.update(sa, inp), staged.update(sb, inp)
    assert np.any(sb.track_id >= 0)
    quiet = dataclasses.replace(inputs[-1].readings, fired=np.zeros(6, dtype=bool))
    for j in range(1, 160):  # silence until every track times out (3.2 s)
        inp = dataclasses.replace(inputs[-1], t_s=inputs[-1].t_s + j * DT_S, readings=quiet)
        sa, sb = packed.update(sa, inp), staged.update(sb, inp)
        _assert_same(packed.tracks(sa), staged.tracks(sb), f"silent tick {j}")
        _assert_same(sa, sb, f"silent tick {j}")
    assert not np.any(sb.track_id >= 0)


def test_packed_state_reads_pickles_and_rebuilds() -> None:
    packed, _ = _trackers()
    state = packed.init(2)
    for inp in scene(60, packed.context.sensor):
        inp = dataclasses.replace(
            inp, readings=dataclasses.replace(
                inp.readings, ranges_m=inp.readings.ranges_m[:2],
                fired=np.broadcast_to(inp.readings.fired, (3, 6))[:2],
            ), pose=inp.pose[:2], pose_est=inp.pose_est[:2], path_dir=inp.path_dir[:2],
        )  # fmt: skip
        state = packed.update(state, inp)
    assert len(state.__dict__) < 8  # the arrays not made yet
    table = packed.tracks(state)
    assert packed.tracks(state) is table
    for name, a in {**_arrays(state), **_arrays(table, "table")}.items():
        assert not a.flags.writeable or a.ndim == 0, name
    assert np.array_equal(table.track_id, state.track_id)
    again = pickle.loads(pickle.dumps(state))
    assert type(again) is KalmanState
    _assert_same(again, state, "pickled")
    rebuilt = dataclasses.replace(state, t_s=state.t_s)
    assert type(rebuilt) is PackedState and "_packed" not in rebuilt.__dict__
    _assert_same(rebuilt, state, "rebuilt")
    with pytest.raises(ValueError, match="must not decrease"):
        packed.update(state, dataclasses.replace(inp, t_s=inp.t_s - 1.0))


def test_packed_ticks_write_new_blocks_unless_told_to_reuse() -> None:
    packed, _ = _trackers()
    inputs = scene(30, packed.context.sensor)
    states = [packed.init(3)]
    for inp in inputs:
        states.append(packed.update(states[-1], inp))
    bases = [s.__dict__["_packed"][0].base for s in states[1:]]
    assert len({id(b) for b in bases}) == len(bases)  # a history kept holds


def test_packed_ticks_told_to_reuse_write_two_block_sets_in_turn() -> None:
    packed, staged = _trackers()
    inputs = [dataclasses.replace(inp, reuse=True) for inp in scene(80, packed.context.sensor)]
    sa, sb = packed.init(3), staged.init(3)
    blocks = []
    for inp in inputs[:60]:
        sa, sb = packed.update(sa, inp), staged.update(sb, inp)
        blocks.append(sa.__dict__["_packed"][0].base)
    assert blocks[0] is not blocks[1] and blocks[1] is not blocks[2]
    assert all(blocks[k] is blocks[k + 2] for k in range(58))
    kept = dataclasses.replace(sa)  # (its arrays copied out of the blocks)
    kept = KalmanState(*[copy.deepcopy(getattr(kept, f.name)) for f in dataclasses.fields(kept)])
    older = sa
    sa = packed.update(sa, inputs[60])
    fork = packed.update(older, inputs[60])  # not the last state returned: new blocks
    base = fork.__dict__["_packed"][0].base
    assert base is not blocks[-1] and base is not blocks[-2]
    _assert_same(fork, sa, "the same update again")
    _assert_same(older, kept, "the state the update continued from")
    sb = staged.update(sb, inputs[60])
    _assert_same(sa, sb, "after the fork")


def test_segment_numbers_agree() -> None:
    names = [k for k in vars(nb_packed) if k[:2] in ("F_", "I_", "B_", "D_", "C_")]
    assert len(names) == 40
    for k in names:
        assert getattr(py_packed, k) == getattr(nb_packed, k), k
    o = py_packed.offsets(3, 8, 32)
    # per slot: the filter's 22 floats, the fits' 20, the moving fits' 32 echoes of 6 and 6,
    # the table's 22; per world the path direction; the two times
    assert o[0, -1] == 2 + 3 * 8 * (22 + 20 + 32 * 6 + 6 + 22) + 3 * 2
    assert list(o[1:, -1]) == [2 + 3 * (8 * 4 + 1), 3 * 8 * 5, 3 * 8 * 2]
