"""mecanav.sim.recording: the recorder's stacking equals ``np.stack`` of the recorded ticks."""

from __future__ import annotations

import numpy as np
import pytest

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


@pytest.mark.parametrize("n_ticks", [1, 7, 300])
def test_finish_equals_np_stack(n_ticks: int) -> None:
    ticks = _ticks(np.random.default_rng(3), n_ticks)
    rec = Recorder()
    for k, channels in enumerate(ticks):
        rec.add(0.02 * k, **channels)
    out = rec.finish(np.zeros(2, bool), np.zeros(2, int), {})
    for name in ticks[0]:
        expected = np.stack([t[name] for t in ticks])
        got = out.channels[name]
        assert got.dtype == expected.dtype and got.shape == expected.shape
        assert got.tobytes() == expected.tobytes()
        assert got.flags.writeable and got.flags.c_contiguous
    assert np.array_equal(out.t, 0.02 * np.arange(n_ticks))


def test_finish_rejects_unequal_shapes() -> None:
    rec = Recorder()
    rec.add(0.0, x=np.zeros((1, 3)))
    rec.add(0.02, x=np.zeros((1, 4)))
    with pytest.raises(ValueError):
        rec.finish(np.zeros(1, bool), np.zeros(1, int), {})
