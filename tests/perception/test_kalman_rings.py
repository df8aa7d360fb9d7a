"""The compiled tracker's moving-fit ring buffers written in place (``compiled.rings``): the
same fits as copying them at every update, and every state's records unchanged for as long as
anything refers to them."""

from __future__ import annotations

import pytest

from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.checks import _arrays
from mecanav.perception.kalman import compiled
from mecanav.perception.kalman.compiled import rings
from mecanav.sensing.sonar import SonarArray, SonarConfig

from .test_kalman_compiled import _inputs

N, TICKS = rings.RING_MIN_WORLDS + 4, 160


def _tracker():
    return make_tracker(PerceptionConfig(method="kalman"), SonarArray(SonarConfig()))


def _snapshot(state) -> dict[str, bytes]:
    """Every array of a state (its size fits' too), as bytes, by path."""
    return {w: a.tobytes() for w, a in _arrays(state, "")}


def check_kept_states(expected: list[dict[str, bytes]], n: int, keep_every: int) -> None:
    """A run of ``n`` worlds whose states are held on to (every ``keep_every``-th) has
    ``expected``'s bits at every tick, and the held states still have theirs at the end."""
    tracker = _tracker()
    state, kept = tracker.init(n), []
    for k, inp in enumerate(_inputs(n, TICKS, SonarConfig(), seed=3)):
        state = tracker.update(state, inp)
        assert _snapshot(state) == expected[k], f"tick {k}"
        if k % keep_every == 0:
            kept.append((k, state))
    for k, old in kept:
        assert _snapshot(old) == expected[k], f"kept tick {k}"


def patched_run(monkeypatch, target: object, name: str, value: object, n: int) -> list[dict]:
    """Every tick's state (as :func:`_snapshot`) of a run of ``n`` worlds with
    ``target.name`` set to ``value`` for the run."""
    with monkeypatch.context() as m:
        m.setattr(target, name, value)
        tracker = _tracker()
        state, out = tracker.init(n), []
        for inp in _inputs(n, TICKS, SonarConfig(), seed=3):
            state = tracker.update(state, inp)
            out.append(_snapshot(state))
    return out


def _copied_run(monkeypatch) -> list[dict[str, bytes]]:
    """The fits of every tick with the ring buffers copied at every update (the old way)."""
    return patched_run(monkeypatch, compiled, "RING_MIN_WORLDS", 10**9, N)


def test_in_place_rings_give_the_copied_fits(monkeypatch) -> None:
    expected = _copied_run(monkeypatch)
    synced = []
    copy = rings.copy_logged

    def counted(*args):
        synced.append(1)
        return copy(*args)

    monkeypatch.setattr(rings, "copy_logged", counted)
    tracker, echoes = _tracker(), 0
    state = tracker.init(N)
    for k, inp in enumerate(_inputs(N, TICKS, SonarConfig(), seed=3)):
        state = tracker.update(state, inp)
        assert _snapshot(state) == expected[k], f"tick {k}"
        mo = state.extent.motion
        assert not mo.records.flags.writeable
        echoes = int(mo.count.sum())
    store = tracker._kernel_data[2].rings
    assert any(state.extent.motion.records.base is b for b in store._bufs)
    assert echoes > 100  # the buffers took many echoes
    assert len(synced) > 20  # most updates reused a buffer, copying only the changed entries


@pytest.mark.parametrize("keep_every", [1, 3])
def test_states_kept_keep_their_records(monkeypatch, keep_every: int) -> None:
    """States held on to (all of them, or every third) still hold what they held when made,
    and the run goes on as it would without them."""
    expected = _copied_run(monkeypatch)
    check_kept_states(expected, N, keep_every)


def test_updates_from_an_older_state_branch_without_changing_it(monkeypatch) -> None:
    """Two updates from one state give the same fits and leave that state as it was; so does
    an update from a state older than the newest one."""
    inputs = list(_inputs(N, TICKS, SonarConfig(), seed=3))
    expected = _copied_run(monkeypatch)
    tracker = _tracker()
    state = tracker.init(N)
    for inp in inputs[:100]:
        state = tracker.update(state, inp)
    before = _snapshot(state)
    a = tracker.update(state, inputs[100])
    b = tracker.update(state, inputs[100])
    assert _snapshot(a) == _snapshot(b) == expected[100]
    c = tracker.update(a, inputs[101])
    assert _snapshot(c) == expected[101]
    assert _snapshot(state) == before and _snapshot(a) == expected[100]
    d = tracker.update(b, inputs[101])  # b is older than c, the newest
    assert _snapshot(d) == expected[101] and _snapshot(c) == expected[101]
    assert _snapshot(b) == expected[100]


@pytest.mark.parametrize("n_spans", [2, 3])
def test_fits_on_threads_equal_the_serial_fits(monkeypatch, n_spans: int) -> None:
    """The update's and the size fits' kernels on threads (the worlds cut into spans): the
    serial state, bit for bit, at every tick."""
    expected = _copied_run(monkeypatch)
    monkeypatch.setattr(compiled, "spans", lambda n: n_spans)
    tracker = _tracker()
    state = tracker.init(N)
    for k, inp in enumerate(_inputs(N, TICKS, SonarConfig(), seed=3)):
        state = tracker.update(state, inp)
        assert _snapshot(state) == expected[k], f"tick {k}"
