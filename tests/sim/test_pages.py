"""mecanav.sim.pages: arrays whose pages are made ahead hold exactly what is written, the
thread ends when closed or idle, and the recorder's channels are the same with or without."""

from __future__ import annotations

import os
import pickle
import time

import numpy as np
import pytest

from mecanav.sim import pages
from mecanav.sim.pages import AHEAD_MIN_BYTES, AHEAD_TICKS, PagesAhead
from mecanav.sim.recording import Recorder

available = pages._populate_call() is not None
needs_populate = pytest.mark.skipif(not available, reason="no MADV_POPULATE_WRITE here")


def _owner(a: np.ndarray) -> object:
    """What holds an array's memory: the first base that is not an array (None: itself)."""
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a.base


def _rows(n_ticks: int, n_worlds: int) -> np.ndarray:
    """Distinct values for every (tick, world, entry)."""
    return np.arange(n_ticks * n_worlds * 6, dtype=np.float64).reshape(n_ticks, n_worlds, 6)


@needs_populate
@pytest.mark.parametrize("background", [True, False])
def test_large_array_has_its_own_mapping_and_holds_what_is_written(background: bool) -> None:
    ahead = PagesAhead(background)
    n_worlds = AHEAD_MIN_BYTES // (8 * 6 * 40) + 1  # (40 ticks of it reach the threshold)
    a = ahead.empty((100, n_worlds, 6), np.float64)
    assert a.shape == (100, n_worlds, 6) and a.flags.c_contiguous and a.flags.writeable
    assert _owner(a) is not None  # (a mapping of its own)
    expected = _rows(100, n_worlds)
    for k in range(100):
        ahead.reached(k)
        a[k] = expected[k]
        if k % 7 == 0:
            time.sleep(0.001)  # (let the thread make pages while the writes go on)
        if not background:
            assert ahead._thread is None
    ahead.close()
    assert ahead._thread is None
    np.testing.assert_array_equal(a, expected)
    back = pickle.loads(pickle.dumps(a[:50]))
    np.testing.assert_array_equal(back, expected[:50])


@needs_populate
@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork here")
def test_a_forked_childs_writes_are_its_own() -> None:
    """The mapping is private, as np.empty's memory: what a forked child writes stays in the
    child."""
    ahead = PagesAhead(background=False)
    a = ahead.empty((40, AHEAD_MIN_BYTES // 48 + 1, 6), np.float64)
    a[:] = 1.0
    pid = os.fork()
    if pid == 0:  # the child: write, then leave at once (no test teardown in the child)
        a[:] = 2.0
        os._exit(0 if (a == 2.0).all() else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert (a == 1.0).all()
    ahead.close()


def test_small_array_is_plain_np_empty() -> None:
    ahead = PagesAhead()
    a = ahead.empty((10, 2, 6), np.float64)
    assert _owner(a) is None
    ahead.reached(1)
    assert ahead._thread is None  # (nothing to make ahead: no thread)
    ahead.close()


def test_without_the_call_arrays_are_plain(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pages, "_CALL", [None])
    ahead = PagesAhead()
    a = ahead.empty((40, AHEAD_MIN_BYTES // 48 + 1, 6), np.float64)
    assert _owner(a) is None
    ahead.reached(1)
    assert ahead._thread is None
    ahead.close()


@needs_populate
def test_thread_ends_when_nothing_is_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pages, "IDLE_S", 0.05)
    ahead = PagesAhead()
    a = ahead.empty((64, AHEAD_MIN_BYTES // 48 + 1, 6), np.float64)
    ahead.reached(1)
    thread = ahead._thread
    assert thread is not None
    thread.join(timeout=5.0)
    assert not thread.is_alive()
    a[40] = 1.0  # (pages not made ahead are made on first write, as always)
    ahead.reached(AHEAD_TICKS * 2)  # (asked again: a new thread)
    assert ahead._thread is not thread and ahead._thread.is_alive()
    ahead.close()
    assert ahead._thread is None and (a[40] == 1.0).all()


@pytest.mark.parametrize("n_worlds", [3, 2048])
def test_recorder_channels_equal_np_stack(n_worlds: int) -> None:
    """A channel large enough to be made ahead (2,048 worlds over 400 ticks) and a small one
    are recorded as ``np.stack`` of their ticks."""
    rng = np.random.default_rng(11)
    rec = Recorder(400, ())
    ticks = []
    for k in range(150):
        tick = {"state": rng.normal(size=(n_worlds, 6)), "mode": np.full(n_worlds, k % 3)}
        ticks.append(tick)
        rec.add_all(0.02 * k, None, tick)
    out = rec.finish(np.zeros(n_worlds, bool), np.full(n_worlds, 149), {})
    for name in ("state", "mode"):
        expected = np.stack([t[name] for t in ticks])
        assert out.channels[name].dtype == expected.dtype
        np.testing.assert_array_equal(out.channels[name], expected)
    assert rec._pages._thread is None


@needs_populate
@pytest.mark.parametrize("threads", [1, 2])
def test_recorder_makes_pages_on_a_thread_only_with_one_kernel_thread(threads: int) -> None:
    """With the kernels on two threads the pages are made in the writer's thread."""
    from mecanav.threads import set_kernel_threads

    set_kernel_threads(threads)
    try:
        rec = Recorder(400, ())
        tick = {"state": np.ones((2048, 6))}
        rec.add_all(0.0, None, tick)
        rec.add_all(0.02, None, tick)
        assert (rec._pages._thread is not None) == (threads == 1)
        out = rec.finish(np.zeros(2048, bool), np.full(2048, 1), {})
    finally:
        set_kernel_threads(None)
    assert out.channels["state"].shape == (2, 2048, 6) and (out.channels["state"] == 1).all()
