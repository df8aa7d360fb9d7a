"""mecanav.sim.recording: the recorder's stacking equals ``np.stack`` of the recorded ticks."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.sim import recording
from mecanav.sim.recording import Recorder


def _ticks(rng: np.random.Generator, n_ticks: int) -> list[dict[str, np.ndarray]]:
    """Channels of several shapes and dtypes, some of them read-only broadcast views."""
    fired = np.broadcast_to(np.array([True, False, True]), (2, 3))
    return [
        {
            "state": rng.normal(size=(2, 6)),
            "mode": rng.integers(0, 3, size=2).astype(np.int8),
            "fired": fired,
            "track_cov": rng.normal(size=(2, 4, 2, 2)),
            "empty": np.zeros((2, 0, 2)),
        }
        for _ in range(n_ticks)
    ]


def assert_stacked(channels: dict[str, np.ndarray], ticks: list[dict[str, np.ndarray]]) -> None:
    """Each recorded channel is its ticks' arrays stacked: same dtype, shape and bytes, a
    writable C-contiguous array."""
    for name in ticks[0]:
        expected = np.stack([t[name] for t in ticks])
        got = channels[name]
        assert got.dtype == expected.dtype and got.shape == expected.shape
        assert got.tobytes() == expected.tobytes()
        assert got.flags.writeable and got.flags.c_contiguous


@pytest.mark.parametrize("n_ticks", [1, 7, 300])
def test_finish_equals_np_stack(n_ticks: int) -> None:
    ticks = _ticks(np.random.default_rng(3), n_ticks)
    rec = Recorder()
    for k, channels in enumerate(ticks):
        rec.add(0.02 * k, **channels)
    out = rec.finish(np.zeros(2, bool), np.zeros(2, int), {})
    assert_stacked(out.channels, ticks)
    assert np.array_equal(out.t, 0.02 * np.arange(n_ticks))


def test_finish_rejects_unequal_shapes() -> None:
    rec = Recorder()
    rec.add(0.0, x=np.zeros((1, 3)))
    rec.add(0.02, x=np.zeros((1, 4)))
    with pytest.raises(ValueError):
        rec.finish(np.zeros(1, bool), np.zeros(1, int), {})


def _wide_ticks(rng: np.random.Generator, n_ticks: int, n: int) -> list[dict[str, np.ndarray]]:
    """Channels of N worlds (enough to be preallocated), one of them a strided view."""
    cov = rng.normal(size=(n_ticks, n, 3, 4, 4))
    return [
        {
            "state": rng.normal(size=(n, 6)),
            "mode": rng.integers(0, 3, size=n).astype(np.int8),
            "fired": np.broadcast_to(np.array([True, False]), (n, 2)),
            "track_cov": cov[k][..., :2, :2],
            "small": rng.normal(size=(2, 3)),
        }
        for k in range(n_ticks)
    ]


@pytest.mark.parametrize(("n_ticks", "capacity"), [(1, 1), (5, 9), (9, 9), (12, 9)])
def test_preallocated_channels_equal_np_stack(n_ticks: int, capacity: int) -> None:
    n = recording.BUFFER_MIN_WORLDS
    ticks = _wide_ticks(np.random.default_rng(4), n_ticks, n)
    rec = Recorder(capacity)
    for k, channels in enumerate(ticks):
        rec.add(0.02 * k, **channels)
    assert set(rec._buffers) == (
        {"state", "mode", "fired", "track_cov"} if n_ticks <= capacity else set()
    )
    out = rec.finish(np.zeros(n, bool), np.zeros(n, int), {})
    assert list(out.channels) == list(ticks[0])
    assert_stacked(out.channels, ticks)


@pytest.mark.parametrize("capacity", [None, 3, 9])
def test_slot_channels_are_copied_at_any_size(capacity: int | None) -> None:
    """A channel named in ``slots`` is recorded as its values at the tick it was added, even
    when the caller writes the same array again afterwards (a small batch, with or without a
    capacity, and past a full one); the others are kept as they are handed over."""
    rng = np.random.default_rng(5)
    reused, values = np.zeros((2, 3)), []
    rec = Recorder(capacity, slots=("ref", "cov"))
    cov = np.zeros((2, 4, 4))
    for k in range(5):
        reused[...] = rng.normal(size=(2, 3))
        cov[...] = rng.normal(size=(2, 4, 4))
        state = rng.normal(size=(2, 6))
        values.append({"state": state, "ref": reused.copy(), "cov": cov[..., :2, :2].copy()})
        rec.add_all(0.02 * k, None, {"state": state, "ref": reused, "cov": cov[..., :2, :2]})
    assert ("ref" in rec._buffers) == (capacity == 9)
    out = rec.finish(np.zeros(2, bool), np.zeros(2, int), {})
    assert list(out.channels) == ["state", "ref", "cov"]
    assert_stacked(out.channels, values)


def test_a_tick_of_another_shape_or_dtype_turns_the_channel_back_into_a_list() -> None:
    n = recording.BUFFER_MIN_WORLDS
    rows = [np.arange(2.0 * n).reshape(n, 2), np.ones((n, 2)), np.ones((n, 2), dtype=np.int64)]
    rec = Recorder(8)
    for k, row in enumerate(rows):
        rec.add(0.02 * k, x=row)
    out = rec.finish(np.zeros(n, bool), np.zeros(n, int), {})
    expected = np.stack(rows)
    assert out.channels["x"].dtype == expected.dtype
    assert out.channels["x"].tobytes() == expected.tobytes()
    rec = Recorder(8)
    rec.add(0.0, x=np.zeros((n, 3)))
    rec.add(0.02, x=np.zeros((n, 4)))
    with pytest.raises(ValueError):
        rec.finish(np.zeros(n, bool), np.zeros(n, int), {})


def test_a_run_records_the_same_channels_preallocated_as_stacked(monkeypatch) -> None:
    """Every channel of a tracked, planned batch run, byte for byte, both ways (the strided
    covariance block passed as it is to a preallocated channel)."""
    import dataclasses

    from mecanav.reproduce import with_method
    from mecanav.scenario.build import build_batch
    from mecanav.scenario.families import crossing_scenario, crossing_sweep, straight_base
    from mecanav.sim import simulator

    base = with_method(straight_base(), "priority_predictive")
    sweep = crossing_sweep(3, np.random.default_rng(2), crossing_m=(0.6, 1.2))
    worlds = [crossing_scenario(base, c) for c in sweep]
    cfg = dataclasses.replace(worlds[0].simulation, duration_s=4.0)
    stacked = simulator.run(build_batch(worlds), cfg)
    for module in (recording, simulator):
        monkeypatch.setattr(module, "BUFFER_MIN_WORLDS", 1)
    buffered = simulator.run(build_batch(worlds), cfg)
    assert "track_cov" in stacked.channels and "sonar" in stacked.channels
    assert list(buffered.channels) == list(stacked.channels)
    for name, a in stacked.channels.items():
        b = buffered.channels[name]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name


def _strided_sources(rng: np.random.Generator) -> list[np.ndarray]:
    """Strided arrays of the layouts the recorder meets (and some it does not): slices of
    the last axes, broadcast rows, reversed and stepped axes, NaNs of several payloads and
    negative zeros, integers, bools and empty axes."""
    cov = rng.normal(size=(70, 8, 4, 4))
    cov[3, 2, 0, 1] = np.nan
    cov[4, 1, 1, 0] = -0.0
    cov.view(np.uint64)[5, 0, 0, 0] = 0x7FF8_0000_0000_0ABC  # a NaN with a payload
    block = rng.normal(size=(70, 28))
    return [
        cov[..., :2, :2],
        cov[..., 2:4],
        cov[..., 1:3, 2:4],
        cov[:, ::2, :, :3],
        block[:, 6:10],
        block[:, 10:14],
        block[::-1, 3:5],
        rng.normal(size=(70, 6, 3))[:, ::2],
        np.broadcast_to(np.array([True, False, True]), (70, 3)),
        np.broadcast_to(rng.normal(size=3), (70, 3)),
        rng.integers(-9, 9, size=(70, 8, 4))[..., 1:3],
        rng.normal(size=(70, 4))[:, ::2],
        rng.normal(size=(70, 8, 4))[..., :0],
        rng.normal(size=(4, 70)).T,
    ]


def test_copy_rows_copies_the_bytes_of_any_layout() -> None:
    for src in _strided_sources(np.random.default_rng(6)):
        dst = np.full(src.shape, 7, dtype=src.dtype)
        recording.copy_rows(dst, src)
        expected = np.empty_like(dst)
        expected[...] = src
        assert dst.tobytes() == expected.tobytes(), (src.shape, src.strides)


def test_wide_strided_channels_are_recorded_byte_for_byte() -> None:
    """A strided channel of at least BUFFER_MIN_WORLDS worlds, copied row by row into its
    preallocated array, gives what np.stack of its ticks gives."""
    rng = np.random.default_rng(7)
    ticks = [{f"c{i}": a for i, a in enumerate(_strided_sources(rng))} for _ in range(4)]
    rec = Recorder(4)
    for k, channels in enumerate(ticks):
        rec.add_all(0.02 * k, None, channels)
    assert set(rec._buffers) == set(ticks[0])
    out = rec.finish(np.zeros(70, bool), np.zeros(70, int), {})
    assert_stacked(out.channels, ticks)
