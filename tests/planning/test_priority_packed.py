"""The compiled priority planner's packed tick (priority_packed.plan_packed, its state in two
blocks) gives plan_batch's states and outputs bit for bit."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from mecanav.planning.avoidance.base import make_planner
from mecanav.planning.avoidance.checks import check_problem
from mecanav.planning.avoidance.priority_compiled import PACKED_MAX_WORLDS, CompiledTick


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _run(method: str, n: int, packed: bool, perturb: bool = False) -> list[tuple]:
    """(state, output) of every tick of the check problem, through the packed tick or not;
    with ``perturb`` every fifth state is rebuilt with a changed offset (a state that is not
    the last tick's blocks)."""
    problem = check_problem(n_worlds=n, n_ticks=40, seed=4)
    planner = make_planner(method, {"kernel": "numba"}, problem.context)
    planner._compiled.packed = packed
    state, out = planner.init(n), []
    for i, inp in enumerate(problem.inputs):
        if perturb and i % 5 == 4:
            state = dataclasses.replace(state, offset_m=state.offset_m + 0.01)
        state, o = planner.plan(state, inp)
        out.append((state, o))
    return out


@pytest.mark.parametrize("method", ["priority", "priority_predictive"])
@pytest.mark.parametrize("perturb", [False, True])
def test_the_packed_tick_equals_plan_batch(method: str, perturb: bool) -> None:
    plain = _run(method, 7, packed=False, perturb=perturb)
    packed = _run(method, 7, packed=True, perturb=perturb)
    engaged = 0
    for (sa, oa), (sb, ob) in zip(plain, packed, strict=True):
        for f in dataclasses.fields(sa):
            assert _same(getattr(sa, f.name), getattr(sb, f.name)), f.name
        for name in ("pose", "velocity", "acceleration"):
            assert _same(getattr(oa.reference, name), getattr(ob.reference, name)), name
        assert _same(oa.path_dir, ob.path_dir) and _same(oa.mode, ob.mode)
        assert _same(oa.progress_s, ob.progress_s)
        engaged += int(np.count_nonzero(sa.mode))
    assert engaged > 0  # the worlds do avoid


def test_the_packed_tick_is_the_default_below_its_batch_size() -> None:
    assert CompiledTick.packed
    for n, packed in ((PACKED_MAX_WORLDS - 1, True), (PACKED_MAX_WORLDS, False)):
        problem = check_problem(n_worlds=n, n_ticks=2, seed=4)
        planner = make_planner("priority_predictive", {"kernel": "numba"}, problem.context)
        planner.plan(planner.init(n), problem.inputs[0])
        assert (planner._compiled._last is not None) == packed


def test_the_packed_tick_told_to_reuse_writes_two_sets_of_arrays_in_turn() -> None:
    problem = check_problem(n_worlds=3, n_ticks=8, seed=4)
    planner = make_planner("priority_predictive", {"kernel": "numba"}, problem.context)
    states = [planner.init(3)]
    for inp in problem.inputs[:6]:
        states.append(planner.plan(states[-1], dataclasses.replace(inp, reuse=True))[0])
    blocks = [s.progress_s.base for s in states[1:]]
    assert blocks[0] is not blocks[1] and blocks[1] is not blocks[2]
    assert all(blocks[k] is blocks[k + 2] for k in range(4))
    kept = copy.deepcopy(states[-1])
    # a state other than the last one returned: new arrays, the last state left as it was
    fork, _ = planner.plan(states[-2], dataclasses.replace(problem.inputs[6], reuse=True))
    assert fork.progress_s.base is not blocks[-1] and fork.progress_s.base is not blocks[-2]
    for f in dataclasses.fields(kept):
        assert _same(getattr(kept, f.name), getattr(states[-1], f.name)), f.name


def test_the_packed_tick_told_to_reuse_hands_out_each_sets_state_and_output_again() -> None:
    problem = check_problem(n_worlds=3, n_ticks=12, seed=4)
    reusing = make_planner("priority_predictive", {"kernel": "numba"}, problem.context)
    plain = make_planner("priority_predictive", {"kernel": "numba"}, problem.context)
    s, p, got = reusing.init(3), plain.init(3), []
    for inp in problem.inputs:
        s, o = reusing.plan(s, dataclasses.replace(inp, reuse=True))
        p, q = plain.plan(p, inp)
        for f in dataclasses.fields(p):  # this tick's state and output, as without reuse
            assert _same(getattr(s, f.name), getattr(p, f.name)), f.name
        for name in ("pose", "velocity", "acceleration"):
            assert _same(getattr(o.reference, name), getattr(q.reference, name)), name
        assert _same(o.mode, q.mode) and _same(o.progress_s, q.progress_s)
        assert _same(o.path_dir, q.path_dir)
        assert o.mode is s.mode and q.mode is not p.mode  # (without reuse the output's own)
        got.append((s, o))
    states, outs = [g[0] for g in got], [g[1] for g in got]
    assert states[0] is not states[1]
    assert all(states[k] is states[k + 2] for k in range(len(states) - 2))
    # the first output continues from the initial state, the third from the other set's
    assert outs[0] is not outs[2]
    assert all(outs[k] is outs[k + 2] for k in range(1, len(outs) - 2))
