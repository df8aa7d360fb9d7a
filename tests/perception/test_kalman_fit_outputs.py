"""The size fit's kernel writing into kept output arrays (``compiled.outputs.FreeSets``), its
echo placing that passes over slots out of reach, and the solve's kept weights: the same bits
as new arrays, the full loop and ``exp`` give, and every state's arrays unchanged for as long
as anything refers to them."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.perception.checks import _arrays
from mecanav.perception.kalman import compiled as kc
from mecanav.perception.kalman.compiled import extent as ke
from mecanav.perception.kalman.compiled.motion import (
    QUEUE,
    queue_scratch,
    queue_slot,
    solve_queued,
)
from mecanav.perception.kalman.compiled.outputs import FreeSets
from mecanav.sensing.sonar import SonarConfig

from .test_kalman_compiled import _inputs
from .test_kalman_motion_lanes import N_REC, POINTS, _outputs, slots, solved_alone
from .test_kalman_rings import _snapshot, _tracker, check_kept_states, patched_run

N, TICKS = 24, 160


def _fresh_run(monkeypatch, n: int = N) -> list[dict[str, bytes]]:
    """Every tick's state with the fits written into new arrays at every update."""
    return patched_run(monkeypatch, FreeSets, "take", lambda self, key, new: new(), n)


def test_kept_outputs_give_the_fits_of_new_ones(monkeypatch) -> None:
    """The run with its fits written into kept arrays (sets another update wrote, whose
    empty slots are not written again) has every state's bits of the run with new arrays,
    and most updates reused a set."""
    expected = _fresh_run(monkeypatch)
    taken, reused = [], []
    take = FreeSets.take

    def counted(self, key, new):
        made = []
        out = take(self, key, lambda: made.append(1) or new())
        (taken if made else reused).append(1)
        return out

    monkeypatch.setattr(FreeSets, "take", counted)
    tracker, state = _tracker(), None
    state = tracker.init(N)
    for k, inp in enumerate(_inputs(N, TICKS, SonarConfig(), seed=3)):
        state = tracker.update(state, inp)
        assert _snapshot(state) == expected[k], f"tick {k}"
        assert not state.extent.sums.flags.writeable
    assert len(reused) > 20 and len(reused) > 4 * len(taken)


@pytest.mark.parametrize("keep_every", [1, 2])
def test_states_kept_keep_their_fits(monkeypatch, keep_every: int) -> None:
    """States held on to (all, or every other one) still hold what they held when made: a
    set is written again only once no state refers to it."""
    expected = _fresh_run(monkeypatch)
    check_kept_states(expected, N, keep_every)


def _calls(monkeypatch, n: int) -> list[tuple]:
    """The fits kernel's inputs of every update of a run of n worlds (copies)."""
    calls = []
    into = kc.extent_update_into

    def kept(*args):
        calls.append(tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args[:-2]))
        calls[-1] = (*calls[-1][:19], tuple(a.copy() for a in args[19]), *calls[-1][20:])
        return into(*args)

    monkeypatch.setattr(kc, "extent_update_into", kept)
    tracker = _tracker()
    state = tracker.init(n)
    for inp in _inputs(n, TICKS, SonarConfig(), seed=3):
        state = tracker.update(state, inp)
    return calls


def _bits(out) -> list[bytes]:
    fits, m_out = out
    return [a.tobytes() for a in (*fits, *m_out)]


def test_threaded_spans_into_kept_arrays_give_the_serial_bits(monkeypatch) -> None:
    """Two spans writing into a set another update wrote give the serial kernel's bits into
    new arrays, call after call."""
    calls = _calls(monkeypatch, N)
    assert len(calls) > 20
    sets = [ke.fit_outputs(N, 8, 12) for _ in range(2)]
    for k, args in enumerate(calls):
        want = ke.extent_update(*args[:-2], args[-2].copy(), args[-1].copy())
        fits, m_out = sets[k % 2]
        rec = args[-2].copy()
        ke.extent_update_threads_into(*args[:-2], rec, args[-1].copy(), fits, m_out, 2)
        assert _bits((fits, m_out)) == _bits((want[0], want[1][1:])), f"call {k}"
        assert rec.tobytes() == want[1][0].tobytes()


def test_a_world_fits_the_same_in_any_batch(monkeypatch) -> None:
    """A world's rows of every update equal whether its batch has N worlds or the first
    N // 2 of them (the same inputs), into kept arrays."""
    full = _fresh_run(monkeypatch, N)
    tracker = _tracker()
    half = N // 2
    state = tracker.init(half)
    for k, inp in enumerate(_inputs(N, TICKS, SonarConfig(), seed=3)):
        state = tracker.update(state, _first(inp, half))
        if state.extent is None:
            continue
        for path, a in _arrays(state.extent, ".extent"):
            want = np.frombuffer(full[k][path], dtype=a.dtype).reshape((N, *a.shape[1:]))
            assert want[:half].tobytes() == a.tobytes(), (k, path)


def _first(inp, n: int):
    """A tracker input's first n worlds."""
    from dataclasses import replace

    rd, w = inp.readings, inp.world
    invalid = None if rd.invalid is None else rd.invalid[:n]
    readings = replace(rd, ranges_m=rd.ranges_m[:n], fired=np.asarray(rd.fired)[:n],
                       invalid=invalid)  # fmt: skip
    world = replace(w, centres_m=w.centres_m[:n], velocities_m_s=w.velocities_m_s[:n],
                    radii_m=w.radii_m[:n], active=w.active[:n])  # fmt: skip
    return replace(inp, readings=readings, world=world, pose=inp.pose[:n],
                   pose_est=inp.pose_est[:n], path_dir=inp.path_dir[:n])  # fmt: skip


def test_kept_weights_give_the_bits_of_exp() -> None:
    """Slots whose records share their times (the weights then found again, and hashed
    ages colliding) solve side by side to ``solve_slot``'s bits."""
    rng = np.random.default_rng(17)
    n = QUEUE + 9
    rec, start, prior = slots(rng, n)
    times = np.concatenate([-0.02 * np.arange(20), -1.0 / 4096.0 * np.arange(1, 13)])
    for i in range(n):
        held = ~np.isnan(rec[i, 0, :, 0])  # (the records of an echo)
        rec[i, 0, held, 0] = rng.choice(times, int(held.sum()))
    p, scratch, want, res = solved_alone(rec, start, prior)
    out = _outputs(n)
    q, par, lanes = queue_scratch(POINTS, N_REC, QUEUE), np.empty(5), np.empty(QUEUE)
    for i in range(n):
        if queue_slot(q, i, 0, 0.0, start[i], prior[i], 1.0, 0.0) == QUEUE:
            solve_queued(q, rec, p, scratch, par, res, lanes, out)
    solve_queued(q, rec, p, scratch, par, res, lanes, out)
    got = np.column_stack([out[4][:, 0, 0], out[4][:, 0, 1], out[5][:, 0, 0], out[5][:, 0, 1],
                           out[6][:, 0]])  # fmt: skip
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    assert np.isfinite(want).all()
