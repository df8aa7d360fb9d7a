"""The fused actuation (control law, wheel monitor, RK4 in one kernel) against the three
stages run one after another, bit for bit, tick by tick."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.control.actuation import fuse
from mecanav.control.backstepping import BacksteppingGains
from mecanav.control.reallocation import MonitorState, ReallocationOptions, WheelMonitor
from mecanav.control.registry import BacksteppingController
from mecanav.model import dynamics
from mecanav.model.params import RobotParams
from mecanav.types import Reference

N, PERIOD, DT, SUBSTEPS = 6, 0.02, 0.01, 2


def _references(ticks: int) -> list[Reference]:
    """A seeded reference per tick: poses near the origin, moving and accelerating."""
    rng = np.random.default_rng(3)
    size = (N, 3)
    return [
        Reference(
            rng.uniform(-0.2, 0.2, size), rng.uniform(-0.3, 0.3, size), rng.uniform(-0.5, 0.5, size)
        )
        for _ in range(ticks)
    ]


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _states_equal(a: MonitorState, b: MonitorState) -> None:
    for f in dataclasses.fields(MonitorState):
        assert _same(getattr(a, f.name), getattr(b, f.name)), f.name


def _stages(params: RobotParams, monitor: WheelMonitor | None, ticks: int, dead_from: int):
    """(torques, monitor states, states) of the three stages one after another; wheel
    (world % 4) delivers nothing from tick ``dead_from`` on (its torque scaled by 0)."""
    ctrl = BacksteppingController(BacksteppingGains(), params)
    state = np.zeros((N, 6))
    state[:, 2] = np.linspace(-1.0, 1.0, N)
    ms = monitor.init(N) if monitor is not None else None
    factor, out = np.ones((N, 4)), []
    for k, ref in enumerate(_references(ticks)):
        tau = ctrl.torque(state, ref)
        if monitor is not None:
            ms, tau = monitor.step(ms, state, tau, k * PERIOD)
        out.append((tau, ms, state))
        if k == dead_from:
            factor[np.arange(N), np.arange(N) % 4] = 0.0
        state = dynamics.advance(state, tau * factor, DT, SUBSTEPS, params)
    return out


def _fused(params: RobotParams, monitor: WheelMonitor | None, ticks: int, dead_from: int):
    """The same through :class:`mecanav.control.actuation.Actuation` (the caller integrating
    the ticks it hands back without a next state, as the simulator does)."""
    ctrl = BacksteppingController(BacksteppingGains(), params)
    act = fuse(ctrl, monitor, params, DT, SUBSTEPS)
    assert act is not None
    state = np.zeros((N, 6))
    state[:, 2] = np.linspace(-1.0, 1.0, N)
    ms = monitor.init(N) if monitor is not None else None
    factor, out, handed = np.ones((N, 4)), [], 0
    for k, ref in enumerate(_references(ticks)):
        ms, tau, nxt, finite = act.step(ms, state, ref, k * PERIOD)
        out.append((tau, ms, state))
        if k == dead_from:
            factor[np.arange(N), np.arange(N) % 4] = 0.0
        if k < dead_from and nxt is not None:  # the fused RK4 is the plain one
            assert finite
            assert _same(nxt, dynamics.advance(state, tau, DT, SUBSTEPS, params))
            handed += 1
        state = dynamics.advance(state, tau * factor, DT, SUBSTEPS, params)
    assert handed > dead_from // 2
    return out


@pytest.mark.parametrize("offset", [False, True])
@pytest.mark.parametrize("with_monitor", [True, False])
def test_fused_actuation_equals_the_stages(
    params: RobotParams, offset: bool, with_monitor: bool
) -> None:
    if offset:
        params = dataclasses.replace(params, com_offset_x_m=0.02, com_offset_y_m=-0.01)
    monitor = WheelMonitor(ReallocationOptions(), params, PERIOD) if with_monitor else None
    ref, fused = _stages(params, monitor, 60, 20), _fused(params, monitor, 60, 20)
    for (ta, ma, sa), (tb, mb, sb) in zip(ref, fused, strict=True):
        assert _same(sa, sb) and _same(ta, tb)
        if with_monitor:
            _states_equal(ma, mb)
    if with_monitor:  # the dead wheels were found and the torques reallocated away from them
        eta = fused[-1][1].effectiveness
        assert np.all(eta[np.arange(N), np.arange(N) % 4] == 0.0)
        assert np.all(fused[-1][0][np.arange(N), np.arange(N) % 4] == 0.0)


def test_the_held_state_ticks_as_the_pure_step(params: RobotParams) -> None:
    monitor = WheelMonitor(ReallocationOptions(), params, PERIOD)
    ctrl = BacksteppingController(BacksteppingGains(), params)
    pure, held = fuse(ctrl, monitor, params, DT, 2), fuse(ctrl, monitor, params, DT, 2)
    ms, state = monitor.init(N), np.zeros((N, 6))
    held.hold(ms, N)
    assert _same(held.effectiveness, ms.effectiveness)
    _states_equal(held.monitor_state(), ms)
    for k, ref in enumerate(_references(30)):
        ms, tau, nxt, finite = pure.step(ms, state, ref, k * PERIOD)
        tau_h, nxt_h, finite_h = held.tick(state, ref, k * PERIOD)
        assert _same(tau, tau_h) and _same(nxt, nxt_h) and finite == finite_h
        assert _same(held.effectiveness, ms.effectiveness)
        _states_equal(held.monitor_state(), ms)
        state = nxt


def test_the_held_ticks_write_two_sets_of_arrays_in_turn(params: RobotParams) -> None:
    monitor = WheelMonitor(ReallocationOptions(), params, PERIOD)
    ctrl = BacksteppingController(BacksteppingGains(), params)
    held, pure = fuse(ctrl, monitor, params, DT, 2), fuse(ctrl, monitor, params, DT, 2)
    ms, state = monitor.init(N), np.zeros((N, 6))
    held.hold(ms, N)
    states, taus = [], []
    for k, ref in enumerate(_references(8)):
        tau, nxt, _ = held.tick(state, ref, k * PERIOD)
        ms, tau_p, nxt_p, _ = pure.step(ms, state, ref, k * PERIOD)
        assert _same(tau, tau_p) and _same(nxt, nxt_p)
        if states:  # the last tick's arrays still hold what it wrote
            assert _same(states[-1][0], states[-1][1]) and _same(taus[-1][0], taus[-1][1])
        states.append((nxt, nxt.copy()))
        taus.append((tau, tau.copy()))
        state = nxt
    assert all(taus[k][0].base is taus[k + 2][0].base for k in range(6))
    assert all(_same(a, b) for a, b in states)  # the robot states are new every tick
    held.hold(pure.monitor_state(), N)  # a state from elsewhere: new arrays
    tau, nxt, _ = held.tick(state, _references(9)[-1], 8 * PERIOD)
    assert tau.base is not taus[-2][0].base and tau.base is not taus[-1][0].base
    assert _same(taus[-1][0], taus[-1][1])


def test_a_monitor_state_from_elsewhere_is_read_as_it_is(params: RobotParams) -> None:
    monitor = WheelMonitor(ReallocationOptions(), params, PERIOD)
    act = fuse(BacksteppingController(BacksteppingGains(), params), monitor, params, DT, 2)
    ref = _references(1)[0]
    state = np.zeros((N, 6))
    ms, _, nxt, _ = act.step(monitor.init(N), state, ref, 0.0)
    other = dataclasses.replace(ms, s_dd=ms.s_dd + 0.5, samples=ms.samples + 2)
    got, tau, _, _ = act.step(other, nxt, ref, PERIOD)
    want, want_tau = monitor.step(other, nxt, tau.copy(), PERIOD)
    _states_equal(got, want)
    assert _same(tau, want_tau)
    kept = {f.name: np.copy(getattr(other, f.name)) for f in dataclasses.fields(other)}
    act.step(other, nxt, ref, PERIOD)
    for name, value in kept.items():  # the kernel never writes the state it reads
        assert _same(getattr(other, name), value)


def test_a_state_that_stops_being_finite_is_reported(params: RobotParams) -> None:
    act = fuse(BacksteppingController(BacksteppingGains(), params), None, params, DT, 2)
    state = np.zeros((N, 6))
    state[2, 3] = np.inf
    with np.errstate(all="ignore"):
        _, _, nxt, finite = act.step(None, state, _references(1)[0], 0.0)
    assert not finite and not np.isfinite(nxt[2]).all()
    _, _, _, finite = act.step(None, np.zeros((N, 6)), _references(1)[0], 0.0)
    assert finite


def test_only_compiled_stages_are_fused(params: RobotParams) -> None:
    numpy_law = BacksteppingController(BacksteppingGains(), params, compiled=False)
    law = BacksteppingController(BacksteppingGains(), params)
    numpy_monitor = WheelMonitor(ReallocationOptions(), params, PERIOD, compiled=False)
    assert fuse(numpy_law, None, params, DT, 2) is None
    assert fuse(law, numpy_monitor, params, DT, 2) is None
    assert fuse(object(), None, params, DT, 2) is None
    assert fuse(law, None, params, DT, 2) is not None


def _kernel_inputs(n: int, seed: int) -> tuple:
    """Arguments of ``act_kernel`` for n seeded worlds, the monitor observing (its block of
    the previous tick near the states now, full effectiveness, some evidence counted)."""
    from mecanav.control import actuation_compiled as kc
    from mecanav.control.compiled import controller_constants
    from mecanav.model import compiled as dyn

    params = RobotParams()
    period, decay, b2, mass, opts = WheelMonitor(ReallocationOptions(), params, PERIOD).fused()
    c = kc.constant_block(
        controller_constants(BacksteppingGains(), params), period, decay, b2, mass, opts,
        dyn.constants(params), DT,
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    state = rng.uniform(-0.3, 0.3, (n, 6))
    pose, vel, acc = (rng.uniform(-0.3, 0.3, (n, 3)) for _ in range(3))
    old = np.zeros((n, kc.W))
    old[:, kc.STATE : kc.TAU] = state + rng.normal(0.0, 0.01, (n, 6))
    old[:, kc.TAU : kc.ETA] = rng.uniform(-0.5, 0.5, (n, 4))
    old[:, kc.ETA : kc.GG] = 1.0
    old[:, kc.GG : kc.DET] = rng.uniform(0.0, 1.0, (n, kc.DET - kc.GG))
    old[:, kc.DET : kc.W] = np.nan
    samples = rng.integers(0, 40, n).astype(np.int64)
    return state, pose, vel, acc, old, samples, True, True, 0.5, c, SUBSTEPS


def _kernel_run(args: tuple, n_spans: int | None) -> tuple:
    """(status, block, samples, next states) of act_kernel (None) or act_kernel_threads."""
    from mecanav.control import actuation_compiled as kc

    n = args[0].shape[0]
    outs = (np.full((n, kc.W), -1.0), np.full(n, -1, np.int64), np.full((n, 6), -1.0))
    kernel = kc.act_kernel if n_spans is None else kc.act_kernel_threads
    status = kernel(*args, *outs) if n_spans is None else kernel(*args, *outs, n_spans)
    return (status, *outs)


@pytest.mark.parametrize("case", ["ok", "reallocate", "not finite"])
def test_the_threaded_kernel_is_the_serial_one_bit_for_bit(case: str) -> None:
    args = _kernel_inputs(67, 11)
    if case == "reallocate":  # one world's wheel believed degraded: no world is integrated
        args[4][40, 11] = 0.5
    elif case == "not finite":
        args[0][50, 3] = np.inf
    serial = _kernel_run(args, None)
    assert serial[0] == {"ok": 0, "reallocate": 1, "not finite": 2}[case]
    for n_spans in (1, 2, 3, 5):
        threaded = _kernel_run(args, n_spans)
        assert threaded[0] == serial[0]
        for a, b in zip(serial[1:], threaded[1:], strict=True):
            assert _same(a, b)


def test_the_threaded_kernel_world_is_independent_of_the_batch() -> None:
    args = _kernel_inputs(67, 12)
    whole = _kernel_run(args, 2)
    for lo, hi in ((0, 9), (30, 67), (20, 21)):
        part = tuple(a[lo:hi].copy() if isinstance(a, np.ndarray) and a.ndim else a
                     for a in args[:6]) + args[6:]  # fmt: skip
        alone = _kernel_run(part, 2)
        assert alone[0] == whole[0]
        for a, b in zip(whole[1:], alone[1:], strict=True):
            assert _same(a[lo:hi], b)


def test_a_large_batch_on_two_threads_ticks_as_the_serial_one(
    params: RobotParams, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mecanav.control import actuation_compiled as kc
    from mecanav.threads import SHORT_MIN_WORLDS, set_kernel_threads

    n = SHORT_MIN_WORLDS
    monitor = WheelMonitor(ReallocationOptions(), params, PERIOD)
    ctrl = BacksteppingController(BacksteppingGains(), params)
    rng = np.random.default_rng(4)
    refs = [Reference(*(rng.uniform(-0.3, 0.3, (n, 3)) for _ in range(3))) for _ in range(4)]
    calls = []
    threaded = kc.act_kernel_threads
    monkeypatch.setattr(kc, "act_kernel_threads", lambda *a: calls.append(a[-1]) or threaded(*a))
    out = []
    try:
        for threads in (2, 1):
            set_kernel_threads(threads)
            act = fuse(ctrl, monitor, params, DT, SUBSTEPS)
            act.hold(monitor.init(n), n)
            state, ticks = np.full((n, 6), 0.1), []
            for k, ref in enumerate(refs):
                tau, nxt, finite = act.tick(state, ref, k * PERIOD, reuse=False)
                ticks.append((tau.copy(), nxt.copy(), finite))
                state = nxt
            out.append(ticks)
    finally:
        set_kernel_threads(None)
    assert calls == [2] * len(refs)
    for (ta, na, fa), (tb, nb, fb) in zip(*out, strict=True):
        assert _same(ta, tb) and _same(na, nb) and fa == fb
